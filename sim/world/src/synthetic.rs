//! Generated worlds for benchmarks and tests: the bundled merge geometry stretched to any
//! length, and dense merges with a given number of vehicles.

use std::sync::Arc;

use rulesim_schemas::map::MapFile;
use rulesim_schemas::recording::SimParams;
use rulesim_schemas::{BehaviorSpec, SourceText};

use crate::behavior::BehaviorParams;
use crate::episode::{Episode, EpisodeLimits};
use crate::geom::Polygon;
use crate::road::{LaneIdx, Road};
use crate::world::{AgentId, Vehicle, VehicleState, World};

/// Map text of the merge geometry of `scenarios/maps/merging_mt.toml` with other lengths: two
/// lanes for `two_lane` m (the right one keeps 3.15 m until `two_lane - taper`, then tapers to
/// zero), then one lane for `downstream` m.
pub fn merge_map_text(two_lane: f64, taper: f64, downstream: f64) -> String {
    let t0 = two_lane - taper;
    let end = two_lane + downstream;
    format!(
        r#"format = "rulesim-map"
version = 1
name = "merge_{two_lane}_{taper}_{downstream}"
speed_limit_mps = 13.89
drivable_area = [[0.0, 1.4], [{end}, 1.4], [{end}, -1.4], [{two_lane}, -1.4], [{t0}, -4.55], [0.0, -4.55]]
merge_point = [{two_lane}, 0.0]
[[lanes]]
id = "left"
centerline = [[0.0, 0.0], [{two_lane}, 0.0]]
widths = [2.8, 2.8]
right = "right"
successors = ["down"]
[[lanes]]
id = "right"
centerline = [[0.0, -2.975], [{t0}, -2.975], [{two_lane}, -1.4]]
widths = [3.15, 3.15, 0.0]
left = "left"
[[lanes]]
id = "down"
centerline = [[{two_lane}, 0.0], [{end}, 0.0]]
widths = [2.8, 2.8]
exit = true
"#
    )
}

/// The road of [`merge_map_text`].
pub fn merge_road(two_lane: f64, taper: f64, downstream: f64) -> Arc<Road> {
    let src = SourceText::new("generated", merge_map_text(two_lane, taper, downstream));
    let map = MapFile::parse(&src).unwrap_or_else(|e| unreachable!("generated map is valid: {e}"));
    Arc::new(Road::from_map(&map).unwrap_or_else(|e| unreachable!("generated map is valid: {e}")))
}

/// The most vehicles of a [`dense_merge`] (a world holds at most `Slot::CAPACITY`).
pub const MAX_DENSE: usize = 10_000;

/// Centre-to-centre spacing of the vehicles of [`dense_merge`] (m).
pub const DENSE_PITCH: f64 = 11.0;

/// A dense merge with `n` vehicles (1 <= n <= [`MAX_DENSE`]; other counts are clamped) at
/// [`DENSE_PITCH`] on both lanes, 8-10 m/s, on a merge road stretched so that all fit; the ego
/// (id 0) is the first right-lane vehicle.
pub fn dense_merge(n: usize, seed: u64) -> Episode {
    dense_merge_with(n, seed, &BehaviorSpec::default())
}

/// [`dense_merge`] with every vehicle's behavior overrides `spec` (e.g. another lane tracking,
/// for the benches' comparison).
pub fn dense_merge_with(n: usize, seed: u64, spec: &BehaviorSpec) -> Episode {
    match dense_merge_on_with(n, seed, spec, |a, b, c| {
        Ok::<_, std::convert::Infallible>(merge_road(a, b, c))
    }) {
        Ok(e) => e,
        Err(never) => match never {},
    }
}

/// [`dense_merge`] on another road of the same topology: `road_of(two_lane, taper,
/// downstream)` returns the stretched merge in some other shape (lanes `left`, `right`, `down`;
/// e.g. the bent Lanelet2 form of the bundled map). Vehicles are placed by arc length on their
/// corridors and the goal spans the last 20 m of the continuing corridor.
pub fn dense_merge_on<E>(
    n: usize,
    seed: u64,
    road_of: impl FnOnce(f64, f64, f64) -> Result<Arc<Road>, E>,
) -> Result<Episode, E> {
    dense_merge_on_with(n, seed, &BehaviorSpec::default(), road_of)
}

/// [`dense_merge_on`] with every vehicle's behavior overrides `spec`.
pub fn dense_merge_on_with<E>(
    n: usize,
    seed: u64,
    spec: &BehaviorSpec,
    road_of: impl FnOnce(f64, f64, f64) -> Result<Arc<Road>, E>,
) -> Result<Episode, E> {
    let n = n.clamp(1, MAX_DENSE);
    let right_n = n.div_ceil(3);
    let left_n = n - right_n;
    let pitch = DENSE_PITCH;
    let two_lane = (right_n as f64 * pitch + 45.0).max(70.0);
    let downstream = 55.0_f64.max(left_n as f64 * pitch - two_lane + 20.0);
    let road = road_of(two_lane, 35.0, downstream)?;
    let left = road.lane_by_id("left").unwrap_or_default();
    let right = road.lane_by_id("right").unwrap_or_default();
    let mut vehicles = Vec::with_capacity(n);
    let mut id = 0;
    let mut add = |lane: LaneIdx, s: f64, v: f64, vehicles: &mut Vec<Vehicle>| {
        let c = road.corridor_of(lane);
        let line = &road.corridors[usize::from(c)].line;
        let p = line.to_cartesian(s, 0.0);
        let state = VehicleState {
            x: p.x,
            y: p.y,
            theta: line.heading_at(s),
            v,
        };
        let params = BehaviorParams::from_spec(spec, id == 0);
        vehicles.push(Vehicle::new(AgentId(id), 4.2, 1.8, state, params, c, 0));
        id += 1;
    };
    for k in 0..right_n {
        let s = 5.0 + (right_n - 1 - k) as f64 * pitch;
        add(right, s, 8.0 + (k % 3) as f64, &mut vehicles);
    }
    for k in 0..left_n {
        let s = 8.0 + k as f64 * pitch;
        add(left, s, 8.0 + ((k + 1) % 3) as f64, &mut vehicles);
    }
    let main = &road.corridors[usize::from(road.corridor_of(left))].line;
    let end = main.length();
    let goal = Polygon::new(vec![
        main.to_cartesian(end - 20.0, -6.0),
        main.to_cartesian(end + 1.0, -6.0),
        main.to_cartesian(end + 1.0, 6.0),
        main.to_cartesian(end - 20.0, 6.0),
    ])
    .unwrap_or_else(|e| unreachable!("square goal: {e}"));
    let world = World::new(road, SimParams::default(), AgentId(0), vehicles, seed)
        .unwrap_or_else(|e| unreachable!("at most MAX_DENSE vehicles: {e}"));
    Ok(Episode::new(
        world,
        goal,
        EpisodeLimits { max_ticks: 150 },
        seed,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collision::collide;

    #[test]
    fn stretched_map_equals_the_bundled_one_at_default_size() {
        let a = merge_road(70.0, 35.0, 55.0);
        let b = crate::road::tests::merge_road();
        assert_eq!(a.drivable, b.drivable);
        for (x, y) in a.corridors.iter().zip(&b.corridors) {
            assert_eq!(x.line, y.line);
            assert_eq!(x.widths, y.widths);
        }
    }

    #[test]
    fn dense_merges_start_collision_free() {
        for n in [1, 5, 20, 50] {
            let e = dense_merge(n, 1);
            let vs = e.world().vehicles();
            assert_eq!(vs.len(), n);
            for (i, a) in vs.iter().enumerate() {
                for b in &vs[i + 1..] {
                    assert!(!collide(a, b), "n={n}: {} and {} overlap", a.id, b.id);
                }
                assert!(e.world().road().drivable.contains_convex(&a.corners()));
            }
        }
    }
}
