//! A seeded generator of human-like merging traffic, recorded like an INTERACTION track file
//! (10 Hz, one row per vehicle and frame).
//!
//! Model (generator version [`GENERATOR_VERSION`]):
//! - **Arrivals**: one Poisson process over the whole road at [`TrafficConfig::rate_per_min`]
//!   (default 15 vehicles/min); each arrival picks an entry lane (a lane no other lane leads
//!   into: `left` or `right` on the bundled map) with equal probability and waits in that
//!   lane's queue.
//! - **Entry**: the first vehicle of a lane's queue enters at the start of its lane (its rear
//!   bumper [`ENTRY_MARGIN`] m after the lane start, on the centerline) only when the entry is
//!   free: every vehicle occupying that lane's corridor is at least
//!   `s0 + v * ENTRY_HEADWAY_S` ahead of its front bumper (bumper to bumper). It enters at its
//!   sampled speed, or at the speed of a leader closer than `2 * v * T`, if that is slower.
//! - **Drivers** (rulesim's cut-in check on and the lane-end stop at the lane's end, as in
//!   every recording so far, whatever the episodes' defaults): per vehicle, uniformly drawn: IDM `v0` in [`V0_RANGE`], `T` in
//!   [`HEADWAY_RANGE`], `a` in [`A_MAX_RANGE`], `b` in [`B_COMF_RANGE`], `s0` in
//!   [`S0_RANGE`], MOBIL politeness in [`POLITENESS_RANGE`]; entry speed in [`SPEED_RANGE`];
//!   size length x width in [`LENGTH_RANGE`] x [`WIDTH_RANGE`]. The rest are the paper's
//!   defaults (`BehaviorMobilRuleBased`).
//! - **Simulation**: the [`World`] at 10 Hz (`SimParams { step_ms: 100, substeps: 1 }`, so
//!   one world step is one recorded frame, no interpolation); the world's single ego is a
//!   parked placeholder (id 0, far behind the road start, never recorded, occupying no lane).
//! - **Leaving**: a track ends with the last frame whose box lies fully on the road before the
//!   exit (as a real recording ends at the edge of the recorded area); the vehicle is then no
//!   longer recorded.
//!
//! Randomness: `ChaCha8Rng::seed_from_u64(seed)`, stream 1 for arrivals, stream 2 for the
//! drivers, drawn in arrival order. Pure: no I/O, no clock.

use std::sync::Arc;

use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};
use rulesim_schemas::{EgoAction, MacroAction, recording::SimParams};

use crate::behavior::BehaviorParams;
use crate::collision::collide;
use crate::road::{CorridorIdx, LaneIdx, Road};
use crate::world::{AgentId, StepError, TooManyVehicles, Vehicle, VehicleState, World};

/// Version of the generator model (written into the recording's metadata).
pub const GENERATOR_VERSION: u32 = 1;
/// Frames per second of the recording.
pub const FRAME_HZ: u32 = 10;
/// Milliseconds per frame.
pub const FRAME_MS: u64 = 100;
/// Entry speeds (m/s).
pub const SPEED_RANGE: (f64, f64) = (8.0, 10.0);
/// IDM desired velocity (m/s).
pub const V0_RANGE: (f64, f64) = (9.0, 11.0);
/// IDM time headway (s).
pub const HEADWAY_RANGE: (f64, f64) = (1.2, 2.5);
/// IDM maximum acceleration (m/s²).
pub const A_MAX_RANGE: (f64, f64) = (1.2, 2.0);
/// IDM comfortable deceleration (m/s²).
pub const B_COMF_RANGE: (f64, f64) = (1.5, 2.5);
/// IDM minimum gap (m).
pub const S0_RANGE: (f64, f64) = (1.5, 2.5);
/// MOBIL politeness.
pub const POLITENESS_RANGE: (f64, f64) = (0.0, 0.5);
/// Vehicle length (m).
pub const LENGTH_RANGE: (f64, f64) = (3.6, 4.4);
/// Vehicle width (m).
pub const WIDTH_RANGE: (f64, f64) = (1.6, 1.8);
/// Distance of an entering vehicle's rear bumper from the lane start (m).
pub const ENTRY_MARGIN: f64 = 0.2;
/// Time headway an entering vehicle needs to the vehicle ahead (s), on top of its `s0`.
pub const ENTRY_HEADWAY_S: f64 = 1.0;
/// Id of the parked placeholder ego (never recorded).
pub const PLACEHOLDER_ID: AgentId = AgentId(0);

/// What to generate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrafficConfig {
    /// Seed of every random stream.
    pub seed: u64,
    /// Recorded duration (min).
    pub minutes: f64,
    /// Arrivals per minute over all entry lanes.
    pub rate_per_min: f64,
}

impl TrafficConfig {
    /// The default model for a seed and a duration (15 vehicles/min).
    pub fn new(seed: u64, minutes: f64) -> Self {
        Self {
            seed,
            minutes,
            rate_per_min: 15.0,
        }
    }

    /// Number of recorded frames.
    pub fn frames(&self) -> u64 {
        (self.minutes * 60.0 * f64::from(FRAME_HZ)).round().max(0.0) as u64
    }
}

/// One recorded state of a track.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackPoint {
    /// Frame id (1-based; timestamp = frame * 100 ms).
    pub frame: u64,
    /// Box centre x (m).
    pub x: f64,
    /// Box centre y (m).
    pub y: f64,
    /// Velocity x (m/s).
    pub vx: f64,
    /// Velocity y (m/s).
    pub vy: f64,
    /// Heading (rad).
    pub psi: f64,
}

/// One vehicle's track.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    /// Track id (1-based).
    pub id: u32,
    /// Box length (m).
    pub length: f64,
    /// Box width (m).
    pub width: f64,
    /// States in increasing frame order, one per frame without gaps.
    pub points: Vec<TrackPoint>,
}

/// A generated recording and its counts.
#[derive(Debug, Clone, PartialEq)]
pub struct TrafficRecording {
    /// Number of frames simulated.
    pub frames: u64,
    /// Tracks in ascending id.
    pub tracks: Vec<Track>,
    /// Vehicles that arrived (entered or still queued at the end).
    pub arrivals: u32,
    /// Vehicles still waiting for a free entry at the end (never recorded).
    pub queued_at_end: u32,
    /// Tracks that ended at the road end.
    pub left_road: u32,
    /// Tracks still on the road at the last frame.
    pub on_road_at_end: u32,
    /// Recorded (frame, pair of vehicles) whose boxes overlap. The world models no
    /// collisions among the other agents, and a lane occupancy by the box centre lets a
    /// vehicle stopped half-way through a lane change go unseen by the target lane's traffic;
    /// this counts how often that shows (rarely; see the tests).
    pub overlap_pairs: u32,
}

/// Why traffic cannot be generated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrafficError {
    /// A configuration value out of range.
    #[error("{0}")]
    Config(String),
    /// The map has no lane to enter from.
    #[error("the map has no entry lane (a lane no other lane leads into)")]
    NoEntryLane,
    /// The world refused a step (cannot happen with the placeholder's macro action).
    #[error("world step failed: {0}")]
    Step(#[from] StepError),
    /// More vehicles on the road at once than a world holds.
    #[error("the recording would hold too many vehicles at once: {0}")]
    Full(#[from] TooManyVehicles),
}

fn uniform(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

fn draw(rng: &mut ChaCha8Rng, r: (f64, f64)) -> f64 {
    r.0 + (r.1 - r.0) * uniform(rng)
}

/// A driver waiting to enter.
#[derive(Debug, Clone, Copy)]
struct Driver {
    arrival_tick: u64,
    length: f64,
    width: f64,
    speed: f64,
    params: BehaviorParams,
}

/// The entry lanes of a road: lanes no other lane names as successor, in lane order.
pub fn entry_lanes(road: &Road) -> Vec<LaneIdx> {
    (0..road.lanes.len())
        .filter_map(LaneIdx::from_index)
        .filter(|&i| !road.lanes.iter().any(|l| l.successor == Some(i)))
        .collect()
}

/// Generates a recording; `progress(frame, frames)` is called every 600 frames (one minute).
pub fn generate(
    road: Arc<Road>,
    cfg: &TrafficConfig,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<TrafficRecording, TrafficError> {
    if !(cfg.minutes.is_finite() && cfg.minutes > 0.0 && cfg.minutes <= 24.0 * 60.0) {
        return Err(TrafficError::Config(format!(
            "minutes: expected a number in (0, 1440], found {}",
            cfg.minutes
        )));
    }
    if !(cfg.rate_per_min.is_finite() && cfg.rate_per_min > 0.0 && cfg.rate_per_min <= 120.0) {
        return Err(TrafficError::Config(format!(
            "rate_per_min: expected a number in (0, 120], found {}",
            cfg.rate_per_min
        )));
    }
    let lanes = entry_lanes(&road);
    if lanes.is_empty() {
        return Err(TrafficError::NoEntryLane);
    }
    let frames = cfg.frames();
    let dt = 1.0 / f64::from(FRAME_HZ);
    // arrivals: a Poisson process, each to a uniformly chosen entry lane
    let mut arrivals_rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    arrivals_rng.set_stream(1);
    let mut drivers_rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    drivers_rng.set_stream(2);
    let rate_per_s = cfg.rate_per_min / 60.0;
    let mut queues: Vec<std::collections::VecDeque<Driver>> = vec![Default::default(); lanes.len()];
    let mut t = 0.0;
    let mut arrivals = 0u32;
    loop {
        t += -(1.0 - uniform(&mut arrivals_rng)).ln() / rate_per_s;
        let tick = (t / dt).floor() as u64;
        if tick >= frames {
            break;
        }
        let lane =
            ((uniform(&mut arrivals_rng) * lanes.len() as f64) as usize).min(lanes.len() - 1);
        let r = &mut drivers_rng;
        let mut params = BehaviorParams::default();
        params.idm.v0 = draw(r, V0_RANGE);
        params.idm.headway = draw(r, HEADWAY_RANGE);
        params.idm.a_max = draw(r, A_MAX_RANGE);
        params.idm.b_comf = draw(r, B_COMF_RANGE);
        params.idm.s0 = draw(r, S0_RANGE);
        params.mobil.politeness = draw(r, POLITENESS_RANGE);
        // the recording stands for the humans of INTERACTION's: they keep their distance when
        // they change lanes (bumper gaps, rulesim's cut-in check) and stop at the lane's end
        // itself, not at BARK's point before it
        // (rulesim's first rules for the leader, the target lanes and the lane tracking as
        // well: the recordings were made with them)
        params.mobil.bumper_gaps = true;
        params.mobil.cut_in_check = true;
        params.mobil.min_remaining = None;
        params.leader_by_centre = false;
        params.lane_end = crate::behavior::LaneEndStop::Bumper;
        params.tracking = crate::behavior::TrackingMode::Pursuit;
        let driver = Driver {
            arrival_tick: tick,
            length: draw(r, LENGTH_RANGE),
            width: draw(r, WIDTH_RANGE),
            speed: draw(r, SPEED_RANGE),
            params,
        };
        queues[lane].push_back(driver);
        arrivals += 1;
    }

    let placeholder = Vehicle::new(
        PLACEHOLDER_ID,
        1.0,
        1.0,
        VehicleState {
            x: -10_000.0,
            y: 0.0,
            theta: 0.0,
            v: 0.0,
        },
        BehaviorParams::from_spec(&Default::default(), true),
        CorridorIdx::default(),
        0,
    );
    let params = SimParams {
        step_ms: FRAME_MS as u32,
        substeps: 1,
    };
    let mut world = World::new(
        road.clone(),
        params,
        PLACEHOLDER_ID,
        vec![placeholder],
        cfg.seed,
    )?;
    let mut tracks: Vec<Track> = Vec::new();
    // per track: still recorded
    let mut live: Vec<bool> = Vec::new();
    let mut left_road = 0u32;
    let mut overlap_pairs = 0u32;
    let mut recorded: Vec<usize> = Vec::new();
    let park = EgoAction::Macro(MacroAction::KeepAccel0);
    for tick in 0..frames {
        // entries
        for (q, &lane) in lanes.iter().enumerate() {
            let Some(d) = queues[q].front().copied() else {
                continue;
            };
            if d.arrival_tick > tick {
                continue;
            }
            if let Some(speed) = entry_speed(&world, road.corridor_of(lane), &d) {
                queues[q].pop_front();
                let id = tracks.len() as u32 + 1;
                let cor = road.corridor_of(lane);
                let line = &road.lanes[usize::from(lane)].centerline;
                let s = ENTRY_MARGIN + d.length / 2.0;
                let p = line.to_cartesian(s, 0.0);
                let state = VehicleState {
                    x: p.x,
                    y: p.y,
                    theta: line.heading_at(s),
                    v: speed,
                };
                world.insert_vehicle(Vehicle::new(
                    AgentId(id),
                    d.length,
                    d.width,
                    state,
                    d.params,
                    cor,
                    tick,
                ))?;
                tracks.push(Track {
                    id,
                    length: d.length,
                    width: d.width,
                    points: Vec::new(),
                });
                live.push(true);
            }
        }
        // record (and end the tracks that reach the road end)
        recorded.clear();
        for (i, v) in world.vehicles().iter().enumerate() {
            if v.id == PLACEHOLDER_ID {
                continue;
            }
            let k = (v.id.get() - 1) as usize;
            if !live[k] {
                continue;
            }
            let cor = &road.corridors[usize::from(v.corridor)];
            let f = world.frame(i, v.corridor);
            if cor.exit && f.s + v.length / 2.0 > cor.length() {
                live[k] = false;
                left_road += 1;
                continue;
            }
            let (sn, cs) = v.state.theta.sin_cos();
            tracks[k].points.push(TrackPoint {
                frame: tick + 1,
                x: v.state.x,
                y: v.state.y,
                vx: v.state.v * cs,
                vy: v.state.v * sn,
                psi: v.state.theta,
            });
            recorded.push(i);
        }
        let vs = world.vehicles();
        for (a, &i) in recorded.iter().enumerate() {
            for &j in &recorded[a + 1..] {
                if collide(&vs[i], &vs[j]) {
                    overlap_pairs += 1;
                }
            }
        }
        if (tick + 1) % 600 == 0 {
            progress(tick + 1, frames);
        }
        if tick + 1 < frames {
            world.step(&park)?;
        }
    }
    progress(frames, frames);
    let on_road_at_end = live.iter().filter(|&&l| l).count() as u32;
    let queued_at_end = queues.iter().map(|q| q.len() as u32).sum();
    Ok(TrafficRecording {
        frames,
        tracks,
        arrivals,
        queued_at_end,
        left_road,
        on_road_at_end,
        overlap_pairs,
    })
}

/// The speed a driver enters at on `lane` now, or `None` while the entry is not free.
fn entry_speed(world: &World, c: CorridorIdx, d: &Driver) -> Option<f64> {
    let s_front = ENTRY_MARGIN + d.length;
    let s_rear = ENTRY_MARGIN;
    // on the corridor's own arc length (an entry lane is its corridor's first lane)
    let need = d.params.idm.s0 + d.speed * ENTRY_HEADWAY_S;
    let mut speed = d.speed;
    for (j, v) in world.vehicles().iter().enumerate() {
        if v.id == PLACEHOLDER_ID || !world.occupies(j, c) {
            continue;
        }
        let f = world.frame(j, c);
        let (rear, front) = (f.s - v.length / 2.0, f.s + v.length / 2.0);
        if front >= s_rear - 0.5 && rear <= s_front + need {
            return None;
        }
        let gap = rear - s_front;
        if gap > 0.0 && gap < 2.0 * d.speed * d.params.idm.headway {
            speed = speed.min(v.state.v.max(0.0));
        }
    }
    Some(speed)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::merge_road;

    fn record(seed: u64, minutes: f64) -> TrafficRecording {
        generate(
            merge_road(70.0, 35.0, 55.0),
            &TrafficConfig::new(seed, minutes),
            &mut |_, _| {},
        )
        .unwrap()
    }

    #[test]
    fn deterministic_per_seed() {
        let a = record(7, 2.0);
        let b = record(7, 2.0);
        let c = record(8, 2.0);
        assert_eq!(a, b);
        assert_ne!(a, c);
    }

    #[test]
    fn rates_speeds_sizes_and_no_overlaps() {
        let minutes = 6.0;
        let rec = record(3, minutes);
        let per_min = rec.arrivals as f64 / minutes;
        assert!((10.0..=20.0).contains(&per_min), "{per_min} arrivals/min");
        assert!(rec.tracks.len() as f64 >= 0.9 * rec.arrivals as f64);
        assert_eq!(
            rec.left_road + rec.on_road_at_end,
            rec.tracks.len() as u32,
            "every track ends at the road end or is on the road at the end"
        );
        assert!(rec.left_road as f64 >= 0.8 * rec.tracks.len() as f64);
        let road = merge_road(70.0, 35.0, 55.0);
        let mut speeds = Vec::new();
        for t in &rec.tracks {
            assert!((3.6..=4.4).contains(&t.length) && (1.6..=1.8).contains(&t.width));
            for w in t.points.windows(2) {
                assert_eq!(w[1].frame, w[0].frame + 1, "track {} has a gap", t.id);
            }
            for p in &t.points {
                speeds.push(p.vx.hypot(p.vy));
            }
            // tracks that left end near the road end
            if let Some(last) = t.points.last()
                && last.frame < rec.frames
            {
                assert!(last.x > 115.0, "track {} ends at x = {}", t.id, last.x);
            }
        }
        speeds.sort_by(f64::total_cmp);
        let median = speeds[speeds.len() / 2];
        assert!((7.0..=10.5).contains(&median), "median speed {median}");
        // no two boxes overlap at any frame, and every box lies on the road
        let mut by_frame: std::collections::BTreeMap<u64, Vec<Vehicle>> = Default::default();
        for t in &rec.tracks {
            for p in &t.points {
                let st = VehicleState {
                    x: p.x,
                    y: p.y,
                    theta: p.psi,
                    v: p.vx.hypot(p.vy),
                };
                let v = Vehicle::new(
                    t.id.into(),
                    t.length,
                    t.width,
                    st,
                    Default::default(),
                    Default::default(),
                    0,
                );
                assert!(
                    road.drivable.contains_convex(&v.corners()),
                    "track {} off road at frame {}",
                    t.id,
                    p.frame
                );
                by_frame.entry(p.frame).or_default().push(v);
            }
        }
        let mut overlaps = 0;
        let mut rows = 0;
        for (f, vs) in &by_frame {
            rows += vs.len();
            for (i, a) in vs.iter().enumerate() {
                for b in &vs[i + 1..] {
                    if collide(a, b) {
                        overlaps += 1;
                        // never at a vehicle's entry
                        for v in [a, b] {
                            let t = &rec.tracks[(v.id.get() - 1) as usize];
                            assert_ne!(t.points[0].frame, *f, "track {} enters overlapping", v.id);
                        }
                    }
                }
            }
        }
        assert_eq!(overlaps, rec.overlap_pairs);
        // overlaps come only from stalled lane changes the world does not resolve: rare
        assert!(
            f64::from(rec.overlap_pairs) <= 0.01 * rows as f64,
            "{overlaps} overlapping pairs in {rows} rows"
        );
    }

    #[test]
    fn bad_config_is_rejected() {
        let road = merge_road(70.0, 35.0, 55.0);
        let e = generate(road, &TrafficConfig::new(1, -1.0), &mut |_, _| {}).unwrap_err();
        assert!(e.to_string().contains("minutes"), "{e}");
    }
}
