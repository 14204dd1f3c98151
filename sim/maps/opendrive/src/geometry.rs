//! The reference line of a road: the point and heading at any s of its plan view, for lines,
//! arcs, spirals (clothoids, integrated numerically), `poly3` (s mapped to u by arc length)
//! and `paramPoly3` (p = s from the geometry's start, or that over its length for
//! `pRange="normalized"`). Deterministic: fixed quadrature, no tables shared between calls.

use rulesim_world::map::Vec2;

use crate::xodr::{Geometry, Kind, Road};

/// A point of the reference line with its heading (rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Where.
    pub p: Vec2,
    /// Heading of the reference line there.
    pub hdg: f64,
}

impl Pose {
    /// The point `t` to the left of the reference line (right for negative `t`).
    pub fn lateral(&self, t: f64) -> Vec2 {
        self.p + Vec2::new(-self.hdg.sin(), self.hdg.cos()) * t
    }
}

/// 5-point Gauss-Legendre nodes on [-1, 1] and their weights.
const GL_X: [f64; 5] = [
    -0.906_179_845_938_664,
    -0.538_469_310_105_683_1,
    0.0,
    0.538_469_310_105_683_1,
    0.906_179_845_938_664,
];
const GL_W: [f64; 5] = [
    0.236_926_885_056_189_1,
    0.478_628_670_499_366_5,
    0.568_888_888_888_888_9,
    0.478_628_670_499_366_5,
    0.236_926_885_056_189_1,
];

/// The integral of `f` over [0, x] by composite 5-point Gauss-Legendre, in panels no longer
/// than `panel` (exact to rounding for the smooth integrands here).
fn integrate<T: std::ops::Add<Output = T> + std::ops::Mul<f64, Output = T> + Copy>(
    f: impl Fn(f64) -> T,
    x: f64,
    panel: f64,
    zero: T,
) -> T {
    // at most ten thousand panels, whatever the inputs
    let n = (x.abs() / panel).ceil().clamp(1.0, 1e4) as usize;
    let h = x / n as f64;
    let mut acc = zero;
    for k in 0..n {
        let mid = (k as f64 + 0.5) * h;
        for (xi, wi) in GL_X.iter().zip(GL_W) {
            acc = acc + f(mid + xi * h / 2.0) * (wi * h / 2.0);
        }
    }
    acc
}

fn cubic(c: [f64; 4], p: f64) -> f64 {
    c[0] + p * (c[1] + p * (c[2] + p * c[3]))
}

fn cubic_d(c: [f64; 4], p: f64) -> f64 {
    c[1] + p * (2.0 * c[2] + p * 3.0 * c[3])
}

/// The point `(u, v)` and heading change at `ds` from the geometry's start, in its local frame
/// (origin at its start, u along its start heading).
pub fn local(g: &Geometry, ds: f64) -> (Vec2, f64) {
    match g.kind {
        Kind::Line => (Vec2::new(ds, 0.0), 0.0),
        Kind::Arc { curvature: k } => {
            if k.abs() < 1e-12 {
                (Vec2::new(ds, 0.0), 0.0)
            } else {
                let th = k * ds;
                (Vec2::new(th.sin() / k, (1.0 - th.cos()) / k), th)
            }
        }
        Kind::Spiral { start, end } => {
            let c = (end - start) / g.length;
            let theta = |t: f64| start * t + c * t * t / 2.0;
            // panels short enough that the heading turns by at most 0.25 rad in one
            let kmax = start.abs().max((start + c * ds).abs());
            let panel = if kmax > 0.0 {
                (0.25 / kmax).min(1.0)
            } else {
                1.0
            };
            let p = integrate(
                |t| Vec2::new(theta(t).cos(), theta(t).sin()),
                ds,
                panel,
                Vec2::zeros(),
            );
            (p, theta(ds))
        }
        Kind::Poly3 { a, b, c, d } => {
            let co = [a, b, c, d];
            let speed = |u: f64| cubic_d(co, u).hypot(1.0);
            // u where the arc length from u = 0 is ds (Newton's method from u = ds)
            let mut u = ds;
            for _ in 0..60 {
                let len = integrate(speed, u, 0.5, 0.0);
                let step = (len - ds) / speed(u);
                u -= step;
                if step.abs() < 1e-12 {
                    break;
                }
            }
            (Vec2::new(u, cubic(co, u)), cubic_d(co, u).atan())
        }
        Kind::ParamPoly3 { u, v, normalized } => {
            let p = if normalized { ds / g.length } else { ds };
            let du = cubic_d(u, p);
            let dv = cubic_d(v, p);
            (Vec2::new(cubic(u, p), cubic(v, p)), dv.atan2(du))
        }
    }
}

/// The reference line of `road` at `s`.
pub fn pose_at(road: &Road, s: f64) -> Pose {
    let i = road
        .geometries
        .partition_point(|g| g.s <= s + 1e-9)
        .saturating_sub(1);
    let g = &road.geometries[i];
    let (q, dh) = local(g, s - g.s);
    let (sin, cos) = g.hdg.sin_cos();
    Pose {
        p: Vec2::new(g.x + cos * q.x - sin * q.y, g.y + sin * q.x + cos * q.y),
        hdg: g.hdg + dh,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rulesim_mapkit::Pos;

    fn geom(kind: Kind, length: f64) -> Geometry {
        Geometry {
            s: 0.0,
            x: 0.0,
            y: 0.0,
            hdg: 0.0,
            length,
            kind,
            at: Pos::default(),
        }
    }

    #[test]
    fn a_spiral_from_zero_curvature_is_the_clothoid_of_fresnel_integrals() {
        // the clothoid with curvature t/A² has x = A√π C(t/(A√π)), y = A√π S(t/(A√π));
        // for A√π = 1 and t = 1: C(1) = 0.7798934003768228, S(1) = 0.4382591473903548
        let a2 = 1.0 / std::f64::consts::PI;
        let g = geom(
            Kind::Spiral {
                start: 0.0,
                end: 1.0 / a2,
            },
            1.0,
        );
        let (p, th) = local(&g, 1.0);
        assert!((p.x - 0.779_893_400_376_822_8).abs() < 1e-12, "{p:?}");
        assert!((p.y - 0.438_259_147_390_354_8).abs() < 1e-12, "{p:?}");
        assert!((th - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn a_spiral_of_constant_curvature_is_an_arc() {
        let arc = geom(Kind::Arc { curvature: 0.05 }, 40.0);
        let sp = geom(
            Kind::Spiral {
                start: 0.05,
                end: 0.05,
            },
            40.0,
        );
        for ds in [0.0, 3.3, 17.0, 40.0] {
            let (a, ta) = local(&arc, ds);
            let (b, tb) = local(&sp, ds);
            assert!((a - b).norm() < 1e-10 && (ta - tb).abs() < 1e-12, "{ds}");
        }
    }

    #[test]
    fn poly3_and_param_poly3_follow_arc_length() {
        // a straight poly3 at 45 degrees: arc length √2 per unit of u
        let g = geom(
            Kind::Poly3 {
                a: 0.0,
                b: 1.0,
                c: 0.0,
                d: 0.0,
            },
            10.0,
        );
        let (p, th) = local(&g, 2.0_f64.sqrt() * 3.0);
        assert!((p - Vec2::new(3.0, 3.0)).norm() < 1e-10, "{p:?}");
        assert!((th - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
        // a parabola: the arc length to u is what the quadrature integrates
        let g = geom(
            Kind::Poly3 {
                a: 0.0,
                b: 0.0,
                c: 0.1,
                d: 0.0,
            },
            10.0,
        );
        let (p, _) = local(&g, 5.0);
        // arc length of y = 0.1 x² from 0 to x: (x√(1+0.04x²))/2 + asinh(0.2x)/0.4
        let len = |x: f64| x * (1.0 + 0.04 * x * x).sqrt() / 2.0 + (0.2 * x).asinh() / 0.4;
        assert!((len(p.x) - 5.0).abs() < 1e-9, "{p:?}");
        assert!((p.y - 0.1 * p.x * p.x).abs() < 1e-12);
        // paramPoly3: p runs over [0, length] or [0, 1]
        let u = [0.0, 1.0, 0.0, 0.0];
        let v = [0.0, 0.0, 0.0, 0.01];
        let arc = geom(
            Kind::ParamPoly3 {
                u,
                v,
                normalized: false,
            },
            10.0,
        );
        let (p, th) = local(&arc, 10.0);
        assert!((p - Vec2::new(10.0, 10.0)).norm() < 1e-12);
        assert!((th - 3.0f64.atan()).abs() < 1e-12);
        let uu = [0.0, 10.0, 0.0, 0.0];
        let vv = [0.0, 0.0, 0.0, 10.0];
        let norm = geom(
            Kind::ParamPoly3 {
                u: uu,
                v: vv,
                normalized: true,
            },
            10.0,
        );
        let (q, _) = local(&norm, 5.0);
        assert!((q - Vec2::new(5.0, 1.25)).norm() < 1e-12, "{q:?}");
    }

    #[test]
    fn arcs_end_where_the_next_geometry_of_the_fixture_starts() {
        // geometry 2 of the bundled map's road 0 ends where geometry 3 starts
        let g = Geometry {
            s: 4.922_535_314_664_263,
            x: 1.001_329_739_658_769e3,
            y: 1.002_380_953_850_099_2e3,
            hdg: 3.063_066_712_692_360_3,
            length: 2.392_648_508_471_207,
            kind: Kind::Arc { curvature: 2e-3 },
            at: Pos::default(),
        };
        let road = Road {
            id: "0".into(),
            length: 10.0,
            predecessor: None,
            successor: None,
            geometries: vec![g],
            lane_offsets: vec![],
            sections: vec![],
            speed_mps: None,
            at: Pos::default(),
        };
        let end = pose_at(&road, g.s + g.length);
        assert!(
            (end.p - Vec2::new(9.989_440_243_060_377e2, 1.002_562_937_960_727_6e3)).norm() < 1e-9,
            "{:?}",
            end.p
        );
        assert!((end.hdg - 3.067_852_009_709_281_6).abs() < 1e-12);
    }
}
