//! Vehicle-vs-vehicle collision and distance with parry2d (f64).
//!
//! This is the one boundary between the world's `nalgebra` vectors and parry2d's glam types:
//! nothing else in the crate touches parry types. Boxes are parry `Cuboid`s placed by a pose
//! (centre and heading); an axis-aligned bounding-box test runs first.

use parry2d_f64::math::{Pose, Vector};
use parry2d_f64::query;
use parry2d_f64::shape::Cuboid;

use crate::world::Vehicle;

fn pose(v: &Vehicle) -> Pose {
    Pose::new(Vector::new(v.state.x, v.state.y), v.state.theta)
}

fn cuboid(v: &Vehicle) -> Cuboid {
    Cuboid::new(Vector::new(v.length / 2.0, v.width / 2.0))
}

/// Conservative radius of a vehicle's box around its centre.
fn radius(v: &Vehicle) -> f64 {
    0.5 * (v.length * v.length + v.width * v.width).sqrt()
}

/// True if the two vehicles' boxes intersect (touching counts).
pub fn collide(a: &Vehicle, b: &Vehicle) -> bool {
    let dx = a.state.x - b.state.x;
    let dy = a.state.y - b.state.y;
    let d2 = dx * dx + dy * dy;
    // a looser bound without square roots first: half of length + width is at least the half
    // diagonal (the margin covers rounding), so past it the test below says false as well
    let loose = 0.5 * (a.length + a.width + b.length + b.width) * (1.0 + 1e-9);
    if d2 > loose * loose {
        return false;
    }
    let r = radius(a) + radius(b);
    if d2 > r * r {
        return false;
    }
    let pos12 = pose(a).inv_mul(&pose(b));
    query::details::intersection_test_cuboid_cuboid(&pos12, &cuboid(a), &cuboid(b))
}

/// The distance between the two boxes when it is below `limit`; otherwise a lower bound of it
/// that is at least `limit` (the centre distance minus both half diagonals), without the
/// narrow-phase query.
pub fn distance_within(a: &Vehicle, b: &Vehicle, limit: f64) -> f64 {
    let dx = a.state.x - b.state.x;
    let dy = a.state.y - b.state.y;
    let bound = (dx * dx + dy * dy).sqrt() - radius(a) - radius(b);
    if bound >= limit {
        bound
    } else {
        distance(a, b)
    }
}

/// Distance between the two vehicles' boxes (0 when touching or overlapping): parry's
/// cuboid-cuboid distance, called directly (what `query::distance` dispatches two cuboids to,
/// without the dispatcher's shape queries).
pub fn distance(a: &Vehicle, b: &Vehicle) -> f64 {
    let pos12 = pose(a).inv_mul(&pose(b));
    query::details::distance_cuboid_cuboid(&pos12, &cuboid(a), &cuboid(b))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::behavior::BehaviorParams;
    use crate::world::VehicleState;
    use proptest::prelude::*;

    fn veh(id: u32, x: f64, y: f64, theta: f64) -> Vehicle {
        Vehicle::new(
            id.into(),
            4.0,
            1.8,
            VehicleState {
                x,
                y,
                theta,
                v: 0.0,
            },
            BehaviorParams::default(),
            Default::default(),
            0,
        )
    }

    #[test]
    fn boxes_touch_overlap_and_separate() {
        let a = veh(1, 0.0, 0.0, 0.0);
        assert!(collide(&a, &veh(2, 3.9, 0.0, 0.0)));
        assert!(!collide(&a, &veh(2, 4.1, 0.0, 0.0)));
        assert!(!collide(&a, &veh(2, 0.0, 1.9, 0.0)));
        // rotated by 90°: half length 2 along y now
        assert!(collide(&a, &veh(2, 0.0, 2.8, std::f64::consts::FRAC_PI_2)));
        assert!(!collide(&a, &veh(2, 0.0, 3.0, std::f64::consts::FRAC_PI_2)));
        assert!((distance(&a, &veh(2, 6.0, 0.0, 0.0)) - 2.0).abs() < 1e-9);
        assert_eq!(distance(&a, &veh(2, 1.0, 0.0, 0.0)), 0.0);
    }

    proptest! {
        #[test]
        fn the_bounded_distance_gives_the_same_near_verdicts(x in -20.0f64..20.0, y in -10.0f64..10.0,
            t1 in -3.2f64..3.2, t2 in -3.2f64..3.2, limit in 0.0f64..12.0) {
            let a = veh(1, 0.0, 0.0, t1);
            let b = veh(2, x, y, t2);
            let exact = distance(&a, &b);
            let bounded = distance_within(&a, &b, limit);
            prop_assert_eq!(bounded < limit, exact < limit);
            prop_assert!(bounded <= exact + 1e-9);
            if exact < limit {
                prop_assert_eq!(bounded, exact);
            }
        }

        #[test]
        fn the_square_root_free_first_test_changes_no_verdict(x in -12.0f64..12.0, y in -6.0f64..6.0,
            t1 in -3.2f64..3.2, t2 in -3.2f64..3.2, l in 0.5f64..8.0, w in 0.0f64..3.0) {
            let a = veh(1, 0.0, 0.0, t1);
            let mut b = veh(2, x, y, t2);
            b.length = l;
            b.width = w;
            // the test as it was before the looser bound went first
            let r = radius(&a) + radius(&b);
            let plain = x * x + y * y <= r * r && {
                let pos12 = pose(&a).inv_mul(&pose(&b));
                query::details::intersection_test_cuboid_cuboid(&pos12, &cuboid(&a), &cuboid(&b))
            };
            prop_assert_eq!(collide(&a, &b), plain);
        }

        #[test]
        fn the_direct_distance_is_the_dispatched_query(x in -20.0f64..20.0, y in -10.0f64..10.0,
            t1 in -3.2f64..3.2, t2 in -3.2f64..3.2, l in 0.5f64..8.0, w in 0.1f64..3.0) {
            let a = veh(1, 0.0, 0.0, t1);
            let mut b = veh(2, x, y, t2);
            b.length = l;
            b.width = w;
            let dispatched = query::distance(&pose(&a), &cuboid(&a), &pose(&b), &cuboid(&b))
                .unwrap()
                .distance;
            prop_assert_eq!(distance(&a, &b).to_bits(), dispatched.to_bits());
        }

        #[test]
        fn collision_is_symmetric(x in -8.0f64..8.0, y in -4.0f64..4.0, t1 in -3.2f64..3.2, t2 in -3.2f64..3.2) {
            let a = veh(1, 0.0, 0.0, t1);
            let b = veh(2, x, y, t2);
            prop_assert_eq!(collide(&a, &b), collide(&b, &a));
            let (dab, dba) = (distance(&a, &b), distance(&b, &a));
            prop_assert!((dab - dba).abs() < 1e-9);
            prop_assert_eq!(collide(&a, &b), dab <= 1e-9);
        }
    }
}
