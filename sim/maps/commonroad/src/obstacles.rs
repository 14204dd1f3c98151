//! The dynamic obstacles of a CommonRoad file as a recording: per vehicle and time step of the
//! scenario's own step (`timeStepSize`) its position, orientation, speed, acceleration where
//! the file has it, its length, width and type ([`Recording`], what `rulesim audit` reads), and
//! the same resampled onto the INTERACTION track format's 10 Hz frames ([`Recording::tracks`],
//! what `rulesim scenarios build` reads, which takes every second frame: the world's 0.2 s
//! step).
//!
//! Resampling: where the scenario's step is a whole multiple n of 0.1 s (the fixtures: 0.1 s,
//! n = 1; `DEU_A9-3_1_T-1`: 0.2 s, n = 2) every state is the frame `n · time step` as it is,
//! nothing interpolated; otherwise (0.04 s, for one) the frames are the 0.1 s instants between
//! a vehicle's first and last state, each interpolated linearly between the two states around
//! it (the orientation along the shorter way round). A state's velocity is the vehicle's speed
//! along its orientation (`vx = v cos ψ`, `vy = v sin ψ`); a state without one gets the speed
//! of its positions (the distance to the next state over the step, the last one the previous).

use std::collections::BTreeMap;

use rulesim_world::generation::{FRAME_MS, Track, TrackPoint};
use rulesim_world::mechanics::wrap_angle;

use crate::read::CommonRoad;

/// Obstacle types that are vehicles (commonroad-io's `ObstacleType`): they become tracks.
pub const VEHICLE_TYPES: [&str; 7] = [
    "car",
    "truck",
    "bus",
    "motorcycle",
    "priorityVehicle",
    "taxi",
    "unknown",
];

/// One state of a recorded vehicle, at the scenario's own step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleState {
    /// Time step (the scenario's step; time = step · dt).
    pub step: i64,
    /// Position of the shape's centre (m).
    pub x: f64,
    /// Position (m).
    pub y: f64,
    /// Orientation (rad, as the file has it).
    pub orientation: f64,
    /// Speed along the orientation (m/s): the file's, else from the positions.
    pub velocity: f64,
    /// Whether `velocity` is the file's (false: from the positions).
    pub velocity_recorded: bool,
    /// Acceleration (m/s²), where the file has it.
    pub acceleration: Option<f64>,
}

/// A recorded vehicle.
#[derive(Debug, Clone, PartialEq)]
pub struct Vehicle {
    /// The obstacle's id.
    pub id: i64,
    /// Its type (`car`, `truck`, ...).
    pub kind: String,
    /// Length (m).
    pub length: f64,
    /// Width (m).
    pub width: f64,
    /// Its states in increasing time steps.
    pub states: Vec<VehicleState>,
}

/// The recorded vehicles of a scenario at its own step.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// The scenario's step (s).
    pub dt: f64,
    /// The vehicles, in file order.
    pub vehicles: Vec<Vehicle>,
    /// Obstacles that are not recorded vehicles, by reason (`static obstacle`, `type
    /// pedestrian`).
    pub skipped: BTreeMap<String, u32>,
    /// Notes (shapes that are not one rectangle, ids that do not fit a track id).
    pub notes: Vec<String>,
}

impl Recording {
    /// The recording of a parsed file's dynamic vehicle obstacles.
    pub fn of(cr: &CommonRoad) -> Recording {
        let mut rec = Recording {
            dt: cr.dt,
            vehicles: Vec::new(),
            skipped: BTreeMap::new(),
            notes: Vec::new(),
        };
        for o in &cr.obstacles {
            let why = if !o.dynamic {
                Some("static obstacle".to_string())
            } else if !VEHICLE_TYPES.contains(&o.kind.as_str()) {
                Some(format!("type {}", o.kind))
            } else {
                None
            };
            if let Some(why) = why {
                *rec.skipped.entry(why).or_insert(0) += 1;
                continue;
            }
            if !o.shape.exact {
                rec.notes.push(format!(
                    "{}: its shape is not one rectangle around its position; its length and width are its bounding box's ({:.2} m x {:.2} m)",
                    o.what, o.shape.length, o.shape.width
                ));
            }
            let n = o.states.len();
            let states = (0..n)
                .map(|k| {
                    let s = o.states[k];
                    let (velocity, recorded) = match s.velocity {
                        Some(v) => (v, true),
                        None if n > 1 => {
                            let (a, b) = if k + 1 < n {
                                (o.states[k], o.states[k + 1])
                            } else {
                                (o.states[k - 1], o.states[k])
                            };
                            let t = (b.step - a.step) as f64 * cr.dt;
                            ((b.x - a.x).hypot(b.y - a.y) / t, false)
                        }
                        None => (0.0, false),
                    };
                    VehicleState {
                        step: s.step,
                        x: s.x,
                        y: s.y,
                        orientation: s.orientation,
                        velocity,
                        velocity_recorded: recorded,
                        acceleration: s.acceleration,
                    }
                })
                .collect();
            rec.vehicles.push(Vehicle {
                id: o.id,
                kind: o.kind.clone(),
                length: o.shape.length,
                width: o.shape.width,
                states,
            });
        }
        rec
    }

    /// How many 10 Hz frames one time step is, when it is a whole number of them.
    pub fn frames_per_step(&self) -> Option<u64> {
        let n = self.dt * 1000.0 / FRAME_MS as f64;
        let r = n.round();
        ((n - r).abs() < 1e-9 && r >= 1.0).then_some(r as u64)
    }

    /// The vehicles as INTERACTION tracks at 10 Hz frames (frame 0: time step 0), resampled as
    /// the module says; vehicles whose id is no track id (1 to 2³²−1) or that have no state at
    /// a time ≥ 0 are left out, with a note.
    pub fn tracks(&self) -> (Vec<Track>, Vec<String>) {
        let mut notes = Vec::new();
        let mut tracks = Vec::new();
        for v in &self.vehicles {
            let Some(id) = u32::try_from(v.id).ok().filter(|&i| i > 0) else {
                notes.push(format!(
                    "obstacle {}: its id is no track id (1 to 4294967295): left out",
                    v.id
                ));
                continue;
            };
            let point = |frame: u64, s: &VehicleState| TrackPoint {
                frame,
                x: s.x,
                y: s.y,
                vx: s.velocity * s.orientation.cos(),
                vy: s.velocity * s.orientation.sin(),
                psi: wrap_angle(s.orientation),
            };
            let points: Vec<TrackPoint> = match self.frames_per_step() {
                Some(n) => v
                    .states
                    .iter()
                    .filter(|s| s.step >= 0)
                    .map(|s| point(s.step as u64 * n, s))
                    .collect(),
                None => {
                    let frame_s = FRAME_MS as f64 / 1000.0;
                    let (Some(first), Some(last)) = (v.states.first(), v.states.last()) else {
                        continue;
                    };
                    let t0 = (first.step as f64 * self.dt).max(0.0);
                    let t1 = last.step as f64 * self.dt;
                    let f0 = (t0 / frame_s - 1e-9).ceil().max(0.0) as u64;
                    let f1 = (t1 / frame_s + 1e-9).floor();
                    let mut out = Vec::new();
                    let mut k = 0;
                    let mut f = f0;
                    while (f as f64) <= f1 {
                        let t = f as f64 * frame_s;
                        while k + 2 < v.states.len() && (v.states[k + 1].step as f64) * self.dt < t
                        {
                            k += 1;
                        }
                        let (a, b) = (v.states[k], v.states[(k + 1).min(v.states.len() - 1)]);
                        let (ta, tb) = (a.step as f64 * self.dt, b.step as f64 * self.dt);
                        let u = if tb > ta {
                            ((t - ta) / (tb - ta)).clamp(0.0, 1.0)
                        } else {
                            0.0
                        };
                        let lerp = |p: f64, q: f64| p + (q - p) * u;
                        let s = VehicleState {
                            step: a.step,
                            x: lerp(a.x, b.x),
                            y: lerp(a.y, b.y),
                            orientation: a.orientation
                                + wrap_angle(b.orientation - a.orientation) * u,
                            velocity: lerp(a.velocity, b.velocity),
                            velocity_recorded: a.velocity_recorded,
                            acceleration: None,
                        };
                        out.push(point(f, &s));
                        f += 1;
                    }
                    out
                }
            };
            if points.is_empty() {
                notes.push(format!(
                    "obstacle {}: no state at a time >= 0: left out",
                    v.id
                ));
                continue;
            }
            tracks.push(Track {
                id,
                length: v.length,
                width: v.width,
                points,
            });
        }
        tracks.sort_by_key(|t| t.id);
        (tracks, notes)
    }
}
