//! The world: vehicles on the road, advanced in lock-step on integer ticks.
//!
//! One [`World::step`] is one world step (`SimParams::step_ms`, 0.2 s by default):
//! 1. every vehicle's control (acceleration, steering, tracked corridor) is computed in
//!    ascending id from the frozen state of the tick: the ego from its action, the others
//!    from their behavior (IDM, MOBIL, lane tracking);
//! 2. every vehicle is integrated with the kinematic single-track model: with BARK's Stanley
//!    tracking (the default) over ten explicit Euler sub-steps, the steering recomputed from the
//!    front axle at each; with pure pursuit or a raw control over `SimParams::substeps` equal
//!    sub-steps (steering held; midpoint heading per sub-step); the acceleration is held and the
//!    speed clamped at 0 in both;
//! 3. the tick advances; other vehicles whose rear bumper passed an exit leave; agents whose
//!    entry tick has come appear; the per-corridor Frenet frames are refreshed.
//!
//! Nothing here reads a clock, does I/O or iterates a hashed container.

use std::sync::Arc;

use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};
use rulesim_schemas::{EgoAction, MacroAction, recording::SimParams};

use crate::behavior::{
    BehaviorParams, IDM_ACCEL_BOUNDS, LaneEndStop, Lead, MobilInputs, STANLEY_LAT_ACC_MAX,
    STANLEY_MAX_STEER, STANLEY_SUBSTEPS, TrackingMode, TrackingParams, idm_accel, idm_accel_raw,
    lane_change_filter, mobil_decide,
};
use crate::digest::Digest;
use crate::geom::{Frenet, Polyline, Vec2, box_corners};
use crate::ids::Slot;
use crate::road::{CorridorIdx, LaneIdx, Road};

/// Wheelbase of every vehicle (m).
pub const WHEELBASE: f64 = 2.7;
/// A vehicle occupies a corridor when it overlaps the lane laterally by more than this (m).
pub const OCCUPY_OVERLAP: f64 = 0.3;
/// A lane change is complete when the lateral offset to the target reference line is below
/// this (m).
pub const LANE_CHANGE_DONE_D: f64 = 0.2;
/// The new follower's reaction time in the check that keeps a lane change from forcing a crash
/// ([`World::change_safe`], s): IDM brakes for a vehicle cutting in only once it overlaps the
/// lane, about half a second into the change.
pub const CUT_IN_REACTION_S: f64 = 0.5;
/// Bounds applied to a raw control's acceleration (m/s²).
pub const RAW_ACCEL_BOUNDS: (f64, f64) = (-10.0, 10.0);

/// Agent ids as in the scenario file.
pub use crate::ids::AgentId;

/// The nearest vehicle ahead and behind in a lane, each with its gap along the corridor.
type FrontRear = (Option<(usize, f64)>, Option<(usize, f64)>);

/// Pose and speed of a vehicle's box centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleState {
    /// x (m).
    pub x: f64,
    /// y (m).
    pub y: f64,
    /// Heading (rad), in (-π, π].
    pub theta: f64,
    /// Speed (m/s), >= 0.
    pub v: f64,
}

impl VehicleState {
    /// The position.
    pub fn pos(&self) -> Vec2 {
        Vec2::new(self.x, self.y)
    }
}

/// One vehicle.
#[derive(Debug, Clone)]
pub struct Vehicle {
    /// Agent id.
    pub id: AgentId,
    /// Box length (m).
    pub length: f64,
    /// Box width (m).
    pub width: f64,
    /// Current state.
    pub state: VehicleState,
    /// Behavior parameters (the ego's are used by its gap-keeping action).
    pub params: BehaviorParams,
    /// The corridor being tracked.
    pub corridor: CorridorIdx,
    /// A lane change is under way (MOBIL waits until it completes).
    pub changing: bool,
    /// The tick at which the agent appears.
    pub entry_tick: u64,
    /// The acceleration applied in the last step (m/s²).
    pub last_accel: f64,
    /// The steering angle applied in the last step (rad).
    pub last_steer: f64,
    /// Seeded noise stream (only when `params.accel_noise_std > 0`).
    rng: Option<ChaCha8Rng>,
}

impl Vehicle {
    /// A vehicle at a state, tracking a corridor.
    pub fn new(
        id: AgentId,
        length: f64,
        width: f64,
        state: VehicleState,
        params: BehaviorParams,
        corridor: CorridorIdx,
        entry_tick: u64,
    ) -> Self {
        Self {
            id,
            length,
            width,
            state,
            params,
            corridor,
            changing: false,
            entry_tick,
            last_accel: 0.0,
            last_steer: 0.0,
            rng: None,
        }
    }

    /// The box corners (counter-clockwise).
    pub fn corners(&self) -> [Vec2; 4] {
        box_corners(self.state.pos(), self.state.theta, self.length, self.width)
    }
}

/// A world with more vehicles (active and waiting to enter) than it has slots for.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{count} vehicles: a world holds at most {max}", max = Slot::CAPACITY)]
pub struct TooManyVehicles {
    /// How many were given.
    pub count: usize,
}

/// A control for one step: the acceleration is held, the steering held or tracked.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Control {
    accel: f64,
    steer: Steer,
}

/// How a step steers.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Steer {
    /// One angle held over the world's sub-steps (pure pursuit, raw controls).
    Held(f64),
    /// BARK's Stanley controller along the corridor's reference line, recomputed at each of
    /// [`STANLEY_SUBSTEPS`] Euler sub-steps.
    Stanley {
        /// The corridor tracked.
        corridor: CorridorIdx,
        /// The cross-track gain.
        gain: f64,
    },
}

/// Why a step could not be taken.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    /// A raw control with a non-finite value.
    #[error("invalid raw control: acceleration {accel} and steering {steer} must be finite")]
    InvalidRawControl {
        /// The acceleration given.
        accel: f64,
        /// The steering given.
        steer: f64,
    },
}

/// The world state.
#[derive(Debug, Clone)]
pub struct World {
    road: Arc<Road>,
    params: SimParams,
    tracking: TrackingParams,
    tick: u64,
    ego: AgentId,
    /// Active vehicles, ascending id.
    vehicles: Vec<Vehicle>,
    /// Not yet entered, ascending (entry_tick, id).
    pending: Vec<Vehicle>,
    /// Frenet coordinates of each active vehicle on each corridor: `frames[i * nc + c]`.
    frames: Vec<Frenet>,
    /// The ids of the vehicles `frames` was computed for, in its order.
    frame_ids: Vec<AgentId>,
    /// The frames before the last refresh and their ids: scratch for the next refresh's
    /// projection hints ([`Polyline::project_hint`], which do not change a result).
    hint_frames: Vec<Frenet>,
    hint_ids: Vec<AgentId>,
    /// Whether each active vehicle occupies each corridor, same layout as `frames`.
    occ: Vec<bool>,
    /// Whether each active vehicle's centre lies inside each corridor's lane (`|d|` at most
    /// half the width there: BARK's "in the lane" of the lane-change decision), same layout.
    centre_in: Vec<bool>,
    /// The lane each active vehicle is in (or nearest to), cached with `frames`.
    lanes: Vec<LaneIdx>,
    /// Per corridor, the vehicles occupying it sorted by (centre arc length, index):
    /// `sorted[sorted_starts[c]..sorted_starts[c + 1]]`, cached with `frames`.
    sorted: Vec<Slot>,
    sorted_starts: Vec<usize>,
    /// The corridor of the ego's lane before the last step (for the `lane_change` label).
    prev_ego_corridor: CorridorIdx,
    controls: Vec<Control>,
    targets: Vec<(CorridorIdx, bool)>,
    /// The step's Stanley-tracked vehicles (scratch, empty between steps).
    runs: Vec<StanleyRun>,
    exited: u32,
    /// Per exit corridor, the vehicle that left through it last (ascending corridor).
    gone: Vec<Exited>,
}

/// A vehicle that left the map through an exit, as the rules that keep exited agents see it
/// (`keep_exited_agents` in a rule set): beyond the exit, still ahead of whoever follows it.
/// Only the last vehicle per exit corridor is kept: a vehicle that left before it is behind
/// a newer one, never directly in front of anyone again.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Exited {
    /// Its agent id.
    pub id: AgentId,
    /// The exit corridor it left through.
    pub corridor: CorridorIdx,
    /// The tick at which it left.
    pub tick: u64,
}

impl World {
    /// A world at tick 0 from vehicles (the ego among them), seeding each noisy agent's stream
    /// from `seed` (stream = agent id).
    pub fn new(
        road: Arc<Road>,
        params: SimParams,
        ego: AgentId,
        mut vehicles: Vec<Vehicle>,
        seed: u64,
    ) -> Result<Self, TooManyVehicles> {
        if vehicles.len() > Slot::CAPACITY {
            return Err(TooManyVehicles {
                count: vehicles.len(),
            });
        }
        for v in &mut vehicles {
            if v.params.accel_noise_std > 0.0 && v.id != ego {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                rng.set_stream(u64::from(v.id));
                v.rng = Some(rng);
            }
        }
        let (mut active, mut pending): (Vec<_>, Vec<_>) = vehicles
            .into_iter()
            .partition(|v| v.entry_tick == 0 || v.id == ego);
        active.sort_by_key(|v| v.id);
        pending.sort_by_key(|v| (v.entry_tick, v.id));
        let mut w = Self {
            road,
            params,
            tracking: TrackingParams::default(),
            tick: 0,
            ego,
            vehicles: active,
            pending,
            frames: Vec::new(),
            frame_ids: Vec::new(),
            hint_frames: Vec::new(),
            hint_ids: Vec::new(),
            occ: Vec::new(),
            centre_in: Vec::new(),
            lanes: Vec::new(),
            sorted: Vec::new(),
            sorted_starts: Vec::new(),
            prev_ego_corridor: CorridorIdx::default(),
            controls: Vec::new(),
            targets: Vec::new(),
            runs: Vec::new(),
            exited: 0,
            gone: Vec::new(),
        };
        w.refresh_frames();
        w.prev_ego_corridor = w.ego_corridor();
        Ok(w)
    }

    /// Makes `self` a copy of `other`, reusing `self`'s buffers (no allocation once the
    /// buffers are large enough): the planner's way to copy predicted states.
    pub fn copy_from(&mut self, other: &World) {
        if !Arc::ptr_eq(&self.road, &other.road) {
            self.road = other.road.clone();
        }
        self.params = other.params;
        self.tracking = other.tracking;
        self.tick = other.tick;
        self.ego = other.ego;
        // room for every vehicle this state and its successors can hold (the active ones and
        // those still to enter; exits only shrink it): a buffer reused for the states of a
        // search grows once, not whenever a state with more vehicles lands in it
        let most = other.vehicles.len() + other.pending.len();
        let nc = other.road.corridors.len();
        reserve_total(&mut self.vehicles, most);
        reserve_total(&mut self.pending, other.pending.len());
        reserve_total(&mut self.frames, most * nc);
        reserve_total(&mut self.frame_ids, most);
        reserve_total(&mut self.hint_frames, most * nc);
        reserve_total(&mut self.hint_ids, most);
        reserve_total(&mut self.occ, most * nc);
        reserve_total(&mut self.centre_in, most * nc);
        reserve_total(&mut self.lanes, most);
        reserve_total(&mut self.sorted, most * nc);
        reserve_total(&mut self.sorted_starts, nc + 1);
        reserve_total(&mut self.controls, most);
        reserve_total(&mut self.targets, most);
        reserve_total(&mut self.runs, most);
        reserve_total(&mut self.gone, nc);
        self.vehicles.clone_from(&other.vehicles);
        self.pending.clone_from(&other.pending);
        self.frames.clone_from(&other.frames);
        self.frame_ids.clone_from(&other.frame_ids);
        self.occ.clone_from(&other.occ);
        self.centre_in.clone_from(&other.centre_in);
        self.lanes.clone_from(&other.lanes);
        self.sorted.clone_from(&other.sorted);
        self.sorted_starts.clone_from(&other.sorted_starts);
        self.prev_ego_corridor = other.prev_ego_corridor;
        self.exited = other.exited;
        self.gone.clone_from(&other.gone);
    }

    /// Removes every agent's acceleration noise (a planner's prediction model does not know
    /// the random draws of the real world).
    pub fn clear_noise(&mut self) {
        for v in self.vehicles.iter_mut().chain(self.pending.iter_mut()) {
            v.rng = None;
        }
    }

    /// Drops the vehicles that have not entered yet: a planner's prediction that, as BARK's
    /// (`BehaviorNotStarted` for every agent not valid yet), knows only the vehicles on the map.
    pub fn forget_pending(&mut self) {
        self.pending.clear();
    }

    /// The `k` other vehicles nearest to the ego (Euclidean distance of the centres, ties to
    /// the lower index), nearest first: BARK's `GetNearestAgents(ego, k + 1)` less the ego.
    pub fn nearest_others(&self, k: usize) -> Vec<usize> {
        let ei = self.ego_index();
        let e = self.vehicles[ei].state.pos();
        let mut others: Vec<(f64, usize)> = (0..self.vehicles.len())
            .filter(|&i| i != ei)
            .map(|i| ((self.vehicles[i].state.pos() - e).norm_squared(), i))
            .collect();
        others.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        others.into_iter().take(k).map(|(_, i)| i).collect()
    }

    /// Vehicle `i` forgets a lane change in progress and tracks the corridor of the lane its
    /// centre is in, as a fresh clone of its behaviour model would (BARK's prediction gives the
    /// nearest agents new instances of the default model: `BehaviorRulesMcts::Plan`).
    pub fn forget_lane_change(&mut self, i: usize) {
        let c = self.road.corridor_of(self.lanes[i]);
        let v = &mut self.vehicles[i];
        v.corridor = c;
        v.changing = false;
    }

    /// The road.
    pub fn road(&self) -> &Road {
        &self.road
    }

    /// The shared road handle.
    pub fn road_arc(&self) -> &Arc<Road> {
        &self.road
    }

    /// World parameters.
    pub fn params(&self) -> SimParams {
        self.params
    }

    /// The current tick.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// Simulated time at the current tick (s), computed from the tick (never accumulated).
    pub fn time(&self) -> f64 {
        self.tick as f64 * self.params.dt()
    }

    /// The ego's id.
    pub fn ego_id(&self) -> AgentId {
        self.ego
    }

    /// Active vehicles, ascending id.
    pub fn vehicles(&self) -> &[Vehicle] {
        &self.vehicles
    }

    /// Vehicles that have not entered yet.
    pub fn pending(&self) -> &[Vehicle] {
        &self.pending
    }

    /// How many other vehicles left at an exit so far.
    pub fn exited(&self) -> u32 {
        self.exited
    }

    /// The last vehicle that left through each exit corridor (ascending corridor).
    pub fn gone(&self) -> &[Exited] {
        &self.gone
    }

    /// Index of the ego in [`World::vehicles`].
    pub fn ego_index(&self) -> usize {
        self.index_of(self.ego)
            .unwrap_or_else(|| unreachable!("the ego is never removed from the world"))
    }

    /// The ego vehicle.
    pub fn ego(&self) -> &Vehicle {
        &self.vehicles[self.ego_index()]
    }

    /// Index of an active agent.
    pub fn index_of(&self, id: AgentId) -> Option<usize> {
        self.vehicles.binary_search_by_key(&id, |v| v.id).ok()
    }

    /// Frenet coordinates of active vehicle `i` on corridor `c`.
    pub fn frame(&self, i: usize, c: CorridorIdx) -> Frenet {
        self.frames[i * self.road.corridors.len() + usize::from(c)]
    }

    /// The lane vehicle `i` is in (or nearest to).
    pub fn lane_of(&self, i: usize) -> LaneIdx {
        self.lanes[i]
    }

    /// The corridor of the ego's lane before the last step (at tick 0: the current one).
    pub fn prev_ego_corridor(&self) -> CorridorIdx {
        self.prev_ego_corridor
    }

    fn refresh_frames(&mut self) {
        let nc = self.road.corridors.len();
        // the frames a moment ago are the projections' hints: the same vehicle is near the
        // same segment
        std::mem::swap(&mut self.frames, &mut self.hint_frames);
        std::mem::swap(&mut self.frame_ids, &mut self.hint_ids);
        self.frames.clear();
        self.frame_ids.clear();
        self.occ.clear();
        self.centre_in.clear();
        self.lanes.clear();
        let mut k = 0;
        for v in &self.vehicles {
            let first = self.frames.len();
            // both id lists ascend
            while k < self.hint_ids.len() && self.hint_ids[k] < v.id {
                k += 1;
            }
            let hints = (self.hint_ids.get(k) == Some(&v.id)
                && self.hint_frames.len() >= (k + 1) * nc)
                .then(|| &self.hint_frames[k * nc..(k + 1) * nc]);
            self.frame_ids.push(v.id);
            for (c, cor) in self.road.corridors.iter().enumerate() {
                let f = match hints {
                    Some(h) => cor.line.project_hint(v.state.pos(), h[c].seg),
                    None => cor.project(v.state.pos()),
                };
                let within = f.s >= -v.length / 2.0 && f.s <= cor.length() + v.length / 2.0;
                let width = cor.width_at_frame(f);
                let occupies = within && f.d.abs() < width / 2.0 + v.width / 2.0 - OCCUPY_OVERLAP;
                self.frames.push(f);
                self.occ.push(occupies);
                self.centre_in.push(f.d.abs() <= width / 2.0);
            }
            let lane = self
                .road
                .nearest_lane_with(v.state.pos(), &self.frames[first..]);
            self.lanes.push(lane);
        }
        debug_assert_eq!(self.frames.len(), self.vehicles.len() * nc);
        self.sorted.clear();
        self.sorted_starts.clear();
        for c in 0..nc {
            let start = self.sorted.len();
            self.sorted_starts.push(start);
            for (j, slot) in (0..self.vehicles.len()).zip(self.slots()) {
                if self.occ[j * nc + c] {
                    self.sorted.push(slot);
                }
            }
            let frames = &self.frames;
            self.sorted[start..].sort_unstable_by(|&a, &b| {
                let (sa, sb) = (frames[a.index() * nc + c].s, frames[b.index() * nc + c].s);
                sa.total_cmp(&sb).then(a.cmp(&b))
            });
        }
        self.sorted_starts.push(self.sorted.len());
    }

    /// The slots of the active vehicles, in order (every one fits: [`World::new`] caps the
    /// vehicle count at [`Slot::CAPACITY`]).
    fn slots(&self) -> impl Iterator<Item = Slot> + use<> {
        (0..self.vehicles.len()).filter_map(Slot::from_index)
    }

    /// The vehicles occupying corridor `c`, sorted by (centre arc length, index).
    fn sorted_on(&self, c: CorridorIdx) -> &[Slot] {
        let c = usize::from(c);
        &self.sorted[self.sorted_starts[c]..self.sorted_starts[c + 1]]
    }

    /// True if vehicle `j` occupies corridor `c` (overlaps its lane laterally by more than
    /// [`OCCUPY_OVERLAP`] within the corridor's extent).
    pub fn occupies(&self, j: usize, c: CorridorIdx) -> bool {
        self.occ[j * self.road.corridors.len() + usize::from(c)]
    }

    /// The nearest vehicle ahead of vehicle `i` on corridor `c` (by centre arc length, ties to
    /// the lower index), and the bumper-to-bumper gap.
    pub fn leader_on(&self, i: usize, c: CorridorIdx) -> Option<(usize, f64)> {
        self.leader_excluding(i, c, None)
    }

    /// The vehicle directly in front of vehicle `i` in corridor `c` as BARK's
    /// `GetAgentInFront` sees it (the `in_direct_front` and `sd_front` labels): the nearest
    /// vehicle whose centre lies ahead of `i`'s (by arc length, ties to the lower index) and
    /// within the lane (`|d|` at most half the lane width there), and the bumper-to-bumper gap
    /// (negative when the boxes overlap longitudinally). A vehicle straddling the lane line with
    /// its centre outside the lane is not in front, though IDM ([`World::leader_on`]) brakes
    /// for it.
    pub fn front_in_lane(&self, i: usize, c: CorridorIdx) -> Option<(usize, f64)> {
        let si = self.frame(i, c).s;
        let list = self.sorted_on(c);
        let above = list.partition_point(|&j| {
            let sj = self.frame(j.index(), c).s;
            sj < si || (sj == si && j.index() <= i)
        });
        let nc = self.road.corridors.len();
        // `centre_in` is cached with the frames: the same `|d| <= width / 2` test
        list[above..]
            .iter()
            .map(|&j| j.index())
            .find(|&j| j != i && self.centre_in[j * nc + usize::from(c)])
            .map(|j| {
                let gap = self.frame(j, c).s
                    - si
                    - (self.vehicles[i].length + self.vehicles[j].length) / 2.0;
                (j, gap)
            })
    }

    /// [`World::leader_on`] as if vehicle `exclude` were not there.
    fn leader_excluding(
        &self,
        i: usize,
        c: CorridorIdx,
        exclude: Option<usize>,
    ) -> Option<(usize, f64)> {
        // the smallest (s, index) above vehicle i's, among the occupants of c
        let si = self.frame(i, c).s;
        let list = self.sorted_on(c);
        let key = |j: Slot| (self.frame(j.index(), c).s, j.index());
        let above = list.partition_point(|&j| {
            let (sj, j) = key(j);
            sj < si || (sj == si && j <= i)
        });
        let best = list[above..]
            .iter()
            .map(|&j| key(j))
            .find(|&(_, j)| j != i && Some(j) != exclude)
            .map(|(sj, j)| (j, sj));
        best.map(|(j, sj)| {
            (
                j,
                sj - si - (self.vehicles[i].length + self.vehicles[j].length) / 2.0,
            )
        })
    }

    /// The nearest vehicle behind vehicle `i` on corridor `c`, and the gap.
    pub fn follower_on(&self, i: usize, c: CorridorIdx) -> Option<(usize, f64)> {
        // the largest arc length below vehicle i's (ties: the lowest index), among the
        // occupants of c
        let si = self.frame(i, c).s;
        let list = self.sorted_on(c);
        let key = |j: Slot| (self.frame(j.index(), c).s, j.index());
        let below = list.partition_point(|&j| {
            let (sj, j) = key(j);
            sj < si || (sj == si && j < i)
        });
        let best = below.checked_sub(1).map(|last| {
            let (s_max, _) = key(list[last]);
            // walk back over equal arc lengths to the lowest index
            let mut k = last;
            while k > 0 && key(list[k - 1]).0 == s_max {
                k -= 1;
            }
            let (sj, j) = key(list[k]);
            (j, sj)
        });
        best.map(|(j, sj)| {
            let gap = si - sj - (self.vehicles[i].length + self.vehicles[j].length) / 2.0;
            (j, gap)
        })
    }

    /// What vehicle `i` sees ahead on corridor `c`: the leader or the lane end, whichever is
    /// nearer. The leader is the vehicle's own rule's: BARK's [`World::front_in_lane`] (the
    /// default) or any occupant ([`World::leader_on`]).
    fn lead_on(&self, i: usize, c: CorridorIdx) -> Option<Lead> {
        let end = self.lane_end_lead(i, c);
        let leader = if self.vehicles[i].params.leader_by_centre {
            self.front_in_lane(i, c)
        } else {
            self.leader_on(i, c)
        };
        let veh = leader.map(|(j, gap)| Lead {
            gap,
            v: self.vehicles[j].state.v,
        });
        Lead::nearer(veh, end)
    }

    /// IDM acceleration of vehicle `i` on corridor `c` with an explicit lead.
    fn idm_with(&self, i: usize, lead: Option<Lead>) -> f64 {
        let v = &self.vehicles[i];
        idm_accel(&v.params.idm, v.state.v, lead)
    }

    /// Remaining length before corridor `c`'s lane end for vehicle `i` (infinite at an exit).
    fn remaining(&self, i: usize, c: CorridorIdx) -> f64 {
        let cor = &self.road.corridors[usize::from(c)];
        cor.lane_end()
            .map_or(f64::INFINITY, |e| e - self.frame(i, c).s)
    }

    /// True while a lane change of vehicle `i` into corridor `tc` can be carried out without
    /// forcing a crash: the new follower (bumper gap `g`, closing speed `Δv >= 0`) can stop
    /// behind it reacting after [`CUT_IN_REACTION_S`] and braking at IDM's hardest
    /// (`g >= Δv T + Δv² / (2 · 5 m/s²)`). (The new leader needs no
    /// check: the vehicle brakes for it itself.) BARK has no such check; rulesim makes it
    /// before starting a change and, while the vehicle is still in its old lane, aborts one
    /// that no longer passes it (docs/FIDELITY.md).
    /// Always true for a vehicle whose `cut_in_check` is off (BARK's decision alone).
    pub fn change_safe(&self, i: usize, tc: CorridorIdx) -> bool {
        let veh = &self.vehicles[i];
        if !veh.params.mobil.cut_in_check {
            return true;
        }
        self.follower_on(i, tc).is_none_or(|(f, gap)| {
            let dv = (self.vehicles[f].state.v - veh.state.v).max(0.0);
            gap >= dv * CUT_IN_REACTION_S + dv * dv / (2.0 * -IDM_ACCEL_BOUNDS.0)
        })
    }

    /// True if vehicle `i` can stop before the end of corridor `c`'s lane braking at IDM's
    /// hardest (always at an exit).
    fn can_stop_before_lane_end(&self, i: usize, c: CorridorIdx) -> bool {
        let v = self.vehicles[i].state.v;
        self.bumper_lane_end(i, c)
            .is_none_or(|gap| gap >= v * v / (2.0 * -IDM_ACCEL_BOUNDS.0))
    }

    /// The vehicles directly in front of and behind vehicle `i` in corridor `c` as BARK's
    /// `GetAgentFrontRear` finds them for lane-change decisions: centres inside the lane
    /// (`|d|` at most half its width), nearest by arc length ahead / behind, each with its
    /// distance along the corridor: bumper to bumper with `bumper_gaps`, else centre to centre.
    fn front_rear_centres(&self, i: usize, c: CorridorIdx) -> FrontRear {
        let bumpers = self.vehicles[i].params.mobil.bumper_gaps;
        let measure = |j: usize, d: f64| {
            if bumpers {
                d - (self.vehicles[i].length + self.vehicles[j].length) / 2.0
            } else {
                d
            }
        };
        let si = self.frame(i, c).s;
        let list = self.sorted_on(c);
        let nc = self.road.corridors.len();
        // cached with the frames: the same test as `|d| <= width_at(s) / 2`
        let in_lane = |j: usize| j != i && self.centre_in[j * nc + usize::from(c)];
        let split = list.partition_point(|&j| self.frame(j.index(), c).s < si);
        let front = list[split..]
            .iter()
            .map(|&j| j.index())
            .find(|&j| in_lane(j) && self.frame(j, c).s > si)
            .map(|j| (j, measure(j, self.frame(j, c).s - si)));
        let rear = list[..split]
            .iter()
            .rev()
            .map(|&j| j.index())
            .find(|&j| in_lane(j))
            .map(|j| (j, measure(j, si - self.frame(j, c).s)));
        (front, rear)
    }

    /// True if corridor `c` is a lane-change candidate for vehicle `i` as BARK's
    /// `BehaviorLaneChangeRuleBased::ScanLaneCorridors` and `CheckIfLaneChangeBeneficial`
    /// filter them: it goes on for at least `min` m from the centre, and the vehicles whose
    /// centres are in it leave the filter's gaps ([`lane_change_filter`]).
    fn lane_candidate(&self, i: usize, c: CorridorIdx, min: f64) -> bool {
        let cor = &self.road.corridors[usize::from(c)];
        let until_end = cor.length() - self.frame(i, c).s;
        if until_end < min {
            return false;
        }
        let (front, rear) = self.front_rear_centres(i, c);
        let rear = rear.map(|(r, d)| Lead {
            gap: d,
            v: self.vehicles[r].state.v,
        });
        let front_gap = Some(front.map_or(until_end, |(_, d)| d.min(until_end)));
        let veh = &self.vehicles[i];
        lane_change_filter(&veh.params.mobil, rear, front_gap, veh.state.v)
    }

    /// MOBIL for vehicle `i`, as BARK's `BehaviorMobilRuleBased` decides (all accelerations
    /// with `i`'s own IDM parameters, unclamped, on the distances to the vehicles whose centres
    /// are in the lane; the lane-change filter of `BehaviorLaneChangeRuleBased` on the same
    /// distances, see [`mobil_decide`]): the corridor to change to, if any. Distances are
    /// centre to centre as in BARK by default, bumper to bumper with
    /// [`crate::behavior::MobilParams::bumper_gaps`]. Rulesim adds a physical check BARK does
    /// not make: a change is never started when the new follower could not stop behind the
    /// vehicle ([`World::change_safe`]).
    /// Neighbour lanes are those of the tracked corridor's lane at the vehicle's position. More
    /// additions of rulesim's: the lane's end (the usable end, measured from the front bumper)
    /// counts as a standing obstacle, and a lane that ends sooner than the own one, or is
    /// narrower than the vehicle where it is, is never a target.
    pub fn mobil(&self, i: usize) -> Option<CorridorIdx> {
        let veh = &self.vehicles[i];
        let p = &veh.params.idm;
        let v = veh.state.v;
        let own = veh.corridor;
        let own_cor = &self.road.corridors[usize::from(own)];
        let lane = &self.road.lanes[usize::from(own_cor.lane_at_s(self.frame(i, own).s))];
        // what i sees ahead in a corridor: the vehicle in front (centre distance) or the lane
        // end (from the front bumper), whichever is nearer
        let ahead = |c: CorridorIdx, front: Option<(usize, f64)>| {
            let end = self.lane_end_lead(i, c);
            let veh = front.map(|(j, d)| Lead {
                gap: d,
                v: self.vehicles[j].state.v,
            });
            Lead::nearer(veh, end)
        };
        // the own lane's acceleration only once a neighbour lane is a candidate (most vehicles,
        // e.g. every one past the merge, have none)
        let mut a_self_cache: Option<f64> = None;
        let own_remaining = self.remaining(i, own);
        let mut best: Option<(CorridorIdx, f64)> = None;
        for target_lane in [lane.left, lane.right].into_iter().flatten() {
            let tc = self.road.corridor_of(target_lane);
            if tc == own {
                continue;
            }
            let f = self.frame(i, tc);
            let cor = &self.road.corridors[usize::from(tc)];
            let targetable = match veh.params.mobil.min_remaining {
                // BARK's `MinRemainingLaneCorridorDistance`: the corridor goes on for long
                // enough from the centre
                Some(min) => cor.length() - f.s >= min,
                // rulesim's first rule: never into a lane that ends sooner than the own one
                None => self.remaining(i, tc) >= own_remaining,
            };
            if !targetable {
                continue;
            }
            if f.s < 0.0 || f.s > cor.length() || cor.width_at_frame(f) < veh.width {
                continue;
            }
            // rulesim's physical check (BARK has none): never start a change the new follower
            // could not stop for
            if !self.change_safe(i, tc) {
                continue;
            }
            let (front, rear) = self.front_rear_centres(i, tc);
            // BARK: the front distance includes the distance to the corridor's end
            let until_end = cor.length() - f.s;
            let front_gap = Some(front.map_or(until_end, |(_, d)| d.min(until_end)));
            let a_self = *a_self_cache.get_or_insert_with(|| {
                idm_accel_raw(p, v, ahead(own, self.front_rear_centres(i, own).0))
            });
            let a_self_new = idm_accel_raw(p, v, ahead(tc, front));
            let new_follower = rear.map(|(r, d)| {
                let vr = self.vehicles[r].state.v;
                let now = match front {
                    Some((j, df)) => idm_accel_raw(
                        p,
                        vr,
                        Some(Lead {
                            gap: df.min(until_end) + d,
                            v: self.vehicles[j].state.v,
                        }),
                    ),
                    None => idm_accel_raw(p, vr, None),
                };
                let after = idm_accel_raw(p, vr, Some(Lead { gap: d, v }));
                (now, after)
            });
            let rear = rear.map(|(r, d)| Lead {
                gap: d,
                v: self.vehicles[r].state.v,
            });
            let inputs = MobilInputs {
                a_self,
                a_self_new,
                new_follower,
                rear,
                front_gap,
                v_self: v,
            };
            if let Some(inc) = mobil_decide(&veh.params.mobil, &inputs)
                && best.is_none_or(|(_, b)| inc > b)
            {
                best = Some((tc, inc));
            }
        }
        best.map(|(c, _)| c)
    }

    /// The gap from vehicle `i`'s front bumper to the usable end of corridor `c`'s lane, if
    /// the corridor ends at a lane end.
    fn bumper_lane_end(&self, i: usize, c: CorridorIdx) -> Option<f64> {
        let cor = &self.road.corridors[usize::from(c)];
        let front = self.frame(i, c).s + self.vehicles[i].length / 2.0;
        cor.lane_end().map(|e| e - front)
    }

    /// Where vehicle `i`'s IDM stops for the end of corridor `c`'s lane, as a standing
    /// obstacle, if the corridor ends at a lane end (exits have none) and the vehicle's rule
    /// ([`LaneEndStop`]) sees it: BARK's point `stop_before` m before the corridor's end with the
    /// gap from the centre, once within `within` m (`BaseIDM::GetDistanceToLaneEnding`); or the
    /// usable end from the front bumper.
    fn lane_end_lead(&self, i: usize, c: CorridorIdx) -> Option<Lead> {
        let gap = match self.vehicles[i].params.lane_end {
            LaneEndStop::Bumper => self.bumper_lane_end(i, c)?,
            LaneEndStop::Bark {
                stop_before,
                within,
            } => {
                let cor = &self.road.corridors[usize::from(c)];
                cor.lane_end()?;
                let gap = cor.length() - self.frame(i, c).s - stop_before;
                if gap > within {
                    return None;
                }
                gap
            }
        };
        Some(Lead { gap, v: 0.0 })
    }

    /// The IDM acceleration vehicle `i` (with its own parameters) would apply on corridor `c`,
    /// to the nearer of the leader and the lane end.
    pub fn idm_accel_on(&self, i: usize, c: CorridorIdx) -> f64 {
        self.idm_with(i, self.lead_on(i, c))
    }

    /// The IDM acceleration of vehicle `i` changing from corridor `old` to `target`: BARK's
    /// (the default, [`crate::behavior::BehaviorParams::leader_by_centre`]) looks at the
    /// target lane only; rulesim's first rule also respects the leader in the lane being left
    /// (any occupant, ignoring that lane's end: the vehicle is leaving it).
    pub fn idm_accel_changing(&self, i: usize, target: CorridorIdx, old: CorridorIdx) -> f64 {
        let on_target = self.idm_accel_on(i, target);
        if self.vehicles[i].params.leader_by_centre || old == target {
            return on_target;
        }
        let lead = self.leader_on(i, old).map(|(j, gap)| Lead {
            gap,
            v: self.vehicles[j].state.v,
        });
        on_target.min(self.idm_with(i, lead))
    }

    /// Pure-pursuit steering of vehicle `i` towards corridor `c`'s reference line.
    pub fn pursuit(&self, i: usize, c: CorridorIdx) -> f64 {
        let v = &self.vehicles[i];
        let cor = &self.road.corridors[usize::from(c)];
        let f = self.frame(i, c);
        let ld = self.tracking.lookahead(v.state.v);
        let target = cor.line.to_cartesian_hint(f.s + ld, 0.0, f.seg);
        let to = target - v.state.pos();
        let alpha = wrap_angle(to.y.atan2(to.x) - v.state.theta);
        let dist = to.norm().max(1e-6);
        let steer = (2.0 * WHEELBASE * alpha.sin() / dist).atan();
        steer.clamp(-self.tracking.max_steer, self.tracking.max_steer)
    }

    /// How vehicle `i` steers towards corridor `c` this step, by its tracking mode.
    fn track(&self, i: usize, c: CorridorIdx) -> Steer {
        match self.vehicles[i].params.tracking {
            TrackingMode::Pursuit => Steer::Held(self.pursuit(i, c)),
            TrackingMode::Stanley { gain } => Steer::Stanley { corridor: c, gain },
        }
    }

    /// The steering vehicle `i` would apply now towards corridor `c`, by its tracking mode
    /// (Stanley: the first sub-step's), for planners that send raw controls.
    pub fn steering_now(&self, i: usize, c: CorridorIdx) -> f64 {
        match self.vehicles[i].params.tracking {
            TrackingMode::Pursuit => self.pursuit(i, c),
            TrackingMode::Stanley { gain } => {
                let line = &self.road.corridors[usize::from(c)].line;
                let hint = self.frame(i, c).seg;
                StanleyRun::new(i, c, self.vehicles[i].state, 0.0, gain, hint).steering(line)
            }
        }
    }

    /// The corridor the ego's current lane belongs to.
    pub fn ego_corridor(&self) -> CorridorIdx {
        self.road.corridor_of(self.lane_of(self.ego_index()))
    }

    fn ego_control(
        &self,
        i: usize,
        action: &EgoAction,
    ) -> Result<(Control, CorridorIdx), StepError> {
        let lane_idx = self.lane_of(i);
        // the corridor of the lane the ego's centre is in
        let current = self.road.corridor_of(lane_idx);
        // what keep-lane actions track: with BARK's macro actions the target of the last
        // change (the ego's `corridor`, set by every step), else the centre's lane
        let hold = self.vehicles[i].params.hold_lane_change;
        let target = if hold {
            self.vehicles[i].corridor
        } else {
            current
        };
        let keep = |accel: f64| {
            (
                Control {
                    accel,
                    steer: self.track(i, target),
                },
                target,
            )
        };
        Ok(match *action {
            EgoAction::Macro(m) => match m {
                MacroAction::KeepAccel0 => keep(0.0),
                MacroAction::KeepAccel1 => keep(1.0),
                MacroAction::KeepDecel2 => keep(-2.0),
                MacroAction::KeepDecel8 => keep(-8.0),
                MacroAction::ChangeLeft | MacroAction::ChangeRight => {
                    // the neighbour of the target's lane where the ego is (BARK:
                    // `adjacent_corridors` taken at the target corridor's nearest point)
                    let from = if hold {
                        let cor = &self.road.corridors[usize::from(target)];
                        cor.lane_at_s(self.frame(i, target).s)
                    } else {
                        lane_idx
                    };
                    let lane = &self.road.lanes[usize::from(from)];
                    let side = if m == MacroAction::ChangeLeft {
                        lane.left
                    } else {
                        lane.right
                    };
                    match side {
                        Some(l) => {
                            let c = self.road.corridor_of(l);
                            (
                                Control {
                                    accel: 0.0,
                                    steer: self.track(i, c),
                                },
                                c,
                            )
                        }
                        // no lane on that side: keep the lane at constant velocity
                        None => keep(0.0),
                    }
                }
                // gap keeping returns the target to the centre's lane (BARK's
                // `PrimitiveGapKeeping::SelectTargetCorridor`)
                MacroAction::GapKeeping => (
                    Control {
                        accel: self.idm_with(i, self.lead_on(i, current)),
                        steer: self.track(i, current),
                    },
                    current,
                ),
            },
            EgoAction::Raw { accel, steer } => {
                if !(accel.is_finite() && steer.is_finite()) {
                    return Err(StepError::InvalidRawControl { accel, steer });
                }
                (
                    Control {
                        accel: accel.clamp(RAW_ACCEL_BOUNDS.0, RAW_ACCEL_BOUNDS.1),
                        steer: Steer::Held(
                            steer.clamp(-self.tracking.max_steer, self.tracking.max_steer),
                        ),
                    },
                    current,
                )
            }
        })
    }

    fn other_control(&self, i: usize) -> (Control, CorridorIdx, bool) {
        let veh = &self.vehicles[i];
        let mut corridor = veh.corridor;
        let mut changing = veh.changing;
        if changing && self.frame(i, corridor).d.abs() < LANE_CHANGE_DONE_D {
            changing = false;
        }
        let in_lane = self.road.corridor_of(self.lane_of(i));
        if changing
            && in_lane != corridor
            && !self.change_safe(i, corridor)
            && self.can_stop_before_lane_end(i, in_lane)
        {
            // still in the old lane and going on would make the new follower run into it,
            // while staying can still stop before the old lane's end: abort the change
            corridor = in_lane;
            changing = false;
        }
        if changing
            && let Some(min) = veh.params.mobil.min_remaining
            && !self.lane_candidate(i, corridor, min)
            && !self.lane_candidate(i, in_lane, min)
        {
            // BARK: with no lane left that passes the lane-change filter, the vehicle tracks
            // the nearest corridor (`BehaviorLaneChangeRuleBased::Plan`), aborting the change
            corridor = in_lane;
            changing = false;
        }
        let from = corridor;
        if !changing && let Some(c) = self.mobil(i) {
            corridor = c;
            changing = true;
        }
        let accel = if changing {
            // the lane being left: the corridor just left, or the one of the lane the vehicle
            // is still in
            let old = if from != corridor { from } else { in_lane };
            self.idm_accel_changing(i, corridor, old)
        } else {
            self.idm_with(i, self.lead_on(i, corridor))
        };
        let steer = self.track(i, corridor);
        (Control { accel, steer }, corridor, changing)
    }

    /// Advances the world by one step with the ego's action.
    pub fn step(&mut self, action: &EgoAction) -> Result<(), StepError> {
        self.step_joint(action, &[])
    }

    /// Advances the world by one step with the ego's action and a macro action for each of
    /// some other agents (by id; an agent not in the world is ignored): those drive this step
    /// as the ego drives its macro actions (the same control, their own vehicle parameters)
    /// instead of by their behavior model; a multi-agent planner's joint action. With no
    /// others it is [`World::step`], bit for bit.
    pub fn step_joint(
        &mut self,
        action: &EgoAction,
        others: &[(AgentId, MacroAction)],
    ) -> Result<(), StepError> {
        let n = self.vehicles.len();
        let ego_i = self.ego_index();
        self.prev_ego_corridor = self.ego_corridor();
        self.controls.clear();
        self.targets.clear();
        for i in 0..n {
            if i == ego_i {
                let (c, cor) = self.ego_control(i, action)?;
                self.controls.push(c);
                self.targets.push((cor, false));
            } else if let Some(&(_, m)) = others.iter().find(|(id, _)| *id == self.vehicles[i].id) {
                let (c, cor) = self.ego_control(i, &EgoAction::Macro(m))?;
                self.controls.push(c);
                self.targets.push((cor, false));
            } else {
                let (c, cor, ch) = self.other_control(i);
                self.controls.push(c);
                self.targets.push((cor, ch));
            }
        }
        let dt = self.params.dt();
        let substeps = self.params.substeps.max(1);
        let nc = self.road.corridors.len();
        for i in 0..n {
            let mut ctl = self.controls[i];
            let (cor, ch) = self.targets[i];
            let v = &mut self.vehicles[i];
            if let Some(rng) = &mut v.rng {
                // uniform noise with the configured standard deviation
                let u = (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
                ctl.accel += (2.0 * u - 1.0) * 3f64.sqrt() * v.params.accel_noise_std;
            }
            v.corridor = cor;
            v.changing = ch;
            v.last_accel = ctl.accel;
            match ctl.steer {
                Steer::Held(steer) => {
                    integrate(&mut v.state, ctl.accel, steer, dt, substeps);
                    v.last_steer = steer;
                }
                Steer::Stanley { corridor, gain } => {
                    // the tick's projection of the vehicle's point starts the front axle's search
                    let hint = self.frames[i * nc + usize::from(corridor)].seg;
                    let run = StanleyRun::new(i, corridor, v.state, ctl.accel, gain, hint);
                    self.runs.push(run);
                }
            }
        }
        // BARK's tracking, a sub-step of every vehicle at a time
        let line = |r: &StanleyRun| &self.road.corridors[usize::from(r.corridor)].line;
        self.runs.retain_mut(|r| {
            if r.stands() {
                r.steer = r.steering(&self.road.corridors[usize::from(r.corridor)].line);
                self.vehicles[r.i].last_steer = r.steer;
            }
            !r.stands()
        });
        let h = dt / f64::from(STANLEY_SUBSTEPS);
        for _ in 0..STANLEY_SUBSTEPS {
            for r in &mut self.runs {
                r.sub_step(line(r), h);
            }
        }
        for r in &self.runs {
            let v = &mut self.vehicles[r.i];
            v.state = r.s;
            v.last_steer = r.steer;
        }
        self.runs.clear();
        self.tick += 1;
        self.refresh_frames();
        self.remove_exited();
        self.admit_pending();
        Ok(())
    }

    /// Adds a vehicle that enters now (between steps), keeping the active vehicles in
    /// ascending id; used by generators that decide entries from the current traffic. The id
    /// must not be in use. Refused when the world is full ([`Slot::CAPACITY`]).
    pub fn insert_vehicle(&mut self, mut v: Vehicle) -> Result<(), TooManyVehicles> {
        let count = self.vehicles.len() + self.pending.len() + 1;
        if count > Slot::CAPACITY {
            return Err(TooManyVehicles { count });
        }
        debug_assert!(
            self.index_of(v.id).is_none(),
            "agent {} already present",
            v.id
        );
        v.entry_tick = self.tick;
        let at = self.vehicles.partition_point(|x| x.id < v.id);
        self.vehicles.insert(at, v);
        self.refresh_frames();
        Ok(())
    }

    fn remove_exited(&mut self) {
        let nc = self.road.corridors.len();
        // `frames` is indexed by the position before any removal: keep that index apart
        let mut i = 0;
        let mut orig = 0;
        let mut removed = false;
        while i < self.vehicles.len() {
            let v = &self.vehicles[i];
            let c = v.corridor;
            let cor = &self.road.corridors[usize::from(c)];
            let f = self.frames[orig * nc + usize::from(c)];
            orig += 1;
            if v.id != self.ego && cor.exit && f.s - v.length / 2.0 > cor.length() {
                let gone = Exited {
                    id: v.id,
                    corridor: c,
                    tick: self.tick,
                };
                match self.gone.binary_search_by_key(&c, |g| g.corridor) {
                    Ok(k) => self.gone[k] = gone,
                    Err(k) => self.gone.insert(k, gone),
                }
                self.vehicles.remove(i);
                self.exited += 1;
                removed = true;
            } else {
                i += 1;
            }
        }
        if removed {
            self.refresh_frames();
        }
    }

    fn admit_pending(&mut self) {
        let mut admitted = false;
        while self
            .pending
            .first()
            .is_some_and(|p| p.entry_tick <= self.tick)
        {
            let v = self.pending.remove(0);
            let at = self.vehicles.partition_point(|x| x.id < v.id);
            self.vehicles.insert(at, v);
            admitted = true;
        }
        if admitted {
            self.refresh_frames();
        }
    }

    /// A digest of the state over `f64::to_bits`: tick, and per active vehicle (ascending id)
    /// its id, pose, speed, tracked corridor and lane-change flag, plus the pending count.
    pub fn digest(&self) -> u64 {
        let mut d = Digest::new();
        d.u64(self.tick);
        d.u64(self.vehicles.len() as u64);
        for v in &self.vehicles {
            d.u64(u64::from(v.id));
            d.f64(v.state.x);
            d.f64(v.state.y);
            d.f64(v.state.theta);
            d.f64(v.state.v);
            d.u64(u64::from(v.corridor) << 1 | u64::from(v.changing));
        }
        d.u64(self.pending.len() as u64);
        d.finish()
    }
}

/// Makes room in `v` for `n` elements in all (no allocation when it has it already).
fn reserve_total<T>(v: &mut Vec<T>, n: usize) {
    if v.capacity() < n {
        v.reserve(n - v.len());
    }
}

/// Below this squared speed ((m/s)², about 7.28 m/s) the lateral-acceleration bound
/// `atan2(a_lat · L, v²)` is above [`STANLEY_MAX_STEER`] (`atan2(10.8, 53) = 0.2010`), so the
/// bound is the steering limit without computing the arc tangent.
const STANLEY_FREE_V2: f64 = 53.0;

/// BARK's `CalculateSteeringAngle` (`single_track.hpp`) from the front axle's projection `f`
/// on `line`: `δ = θ_e + atan2(−k e, v)`, `θ_e` the tangent's heading less the vehicle's
/// `theta` (wrapped, BARK's `SignedAngleDiff`), `e` the signed lateral offset (left positive),
/// bounded by `min(δ_max, |atan2(a_lat · L, v²)|)`.
#[inline]
fn stanley_steer(line: &Polyline, f: Frenet, theta: f64, v: f64, gain: f64) -> f64 {
    let heading_err = wrap_angle(line.tangent_heading(&f) - theta);
    let delta = heading_err + (-gain * f.d).atan2(v);
    let v2 = v * v;
    let max = if v2 < STANLEY_FREE_V2 {
        STANLEY_MAX_STEER
    } else {
        STANLEY_MAX_STEER.min((STANLEY_LAT_ACC_MAX * WHEELBASE).atan2(v2))
    };
    delta.clamp(-max, max)
}

/// The largest angle (rad) [`small_sin_cos`] takes: its Taylor polynomials' remainders are
/// below 1e-20 there, far under an ulp of the result.
const SMALL_ANGLE: f64 = 0.25;
// the steering, bounded by the limit, is always in the Taylor polynomials' range
const _: () = assert!(STANLEY_MAX_STEER <= SMALL_ANGLE);

/// `(sin x, cos x)` for `|x| <=` [`SMALL_ANGLE`] by their Taylor polynomials (degree 13 and
/// 14, Horner in `x²`): plain arithmetic, the same bits on every platform, within a few ulps of
/// the platform's `sin_cos` (tested), at a fraction of its cost.
#[inline]
fn small_sin_cos(x: f64) -> (f64, f64) {
    debug_assert!(x.abs() <= SMALL_ANGLE, "{x}");
    // (-1)^k / (2k+1)! and (-1)^k / (2k)!
    const S: [f64; 6] = [
        -1.0 / 6.0,
        1.0 / 120.0,
        -1.0 / 5040.0,
        1.0 / 362_880.0,
        -1.0 / 39_916_800.0,
        1.0 / 6_227_020_800.0,
    ];
    const C: [f64; 7] = [
        -1.0 / 2.0,
        1.0 / 24.0,
        -1.0 / 720.0,
        1.0 / 40_320.0,
        -1.0 / 3_628_800.0,
        1.0 / 479_001_600.0,
        -1.0 / 87_178_291_200.0,
    ];
    let x2 = x * x;
    let ps = S[0] + x2 * (S[1] + x2 * (S[2] + x2 * (S[3] + x2 * (S[4] + x2 * S[5]))));
    let pc = C[0] + x2 * (C[1] + x2 * (C[2] + x2 * (C[3] + x2 * (C[4] + x2 * (C[5] + x2 * C[6])))));
    (x + x * x2 * ps, 1.0 + x2 * pc)
}

/// One vehicle's BARK lane tracking over a world step ([`World::step`] advances all of them a
/// sub-step at a time, so that the processor overlaps the vehicles' long dependency chains):
/// [`STANLEY_SUBSTEPS`] explicit Euler steps of the single-track model (`euler_int`), the
/// Stanley steering recomputed from the front axle at each, the acceleration held, the speed
/// clamped at 0.
///
/// The heading's sine and cosine are those of the step's start, turned by each sub-step's
/// small yaw increment ([`small_sin_cos`]; the platform's `sin_cos` for an increment above
/// [`SMALL_ANGLE`]), and `tan δ` is the quotient of the steering's (`|δ| <= 0.2`): one libm
/// call per sub-step (the cross-track `atan2`) instead of four, the same trajectory to
/// rounding (tested against the plain form).
#[derive(Debug, Clone, Copy)]
struct StanleyRun {
    /// The vehicle's index.
    i: usize,
    /// The corridor tracked.
    corridor: CorridorIdx,
    accel: f64,
    gain: f64,
    /// The front axle's last segment (a guess for the next projection).
    hint: usize,
    s: VehicleState,
    sn: f64,
    cs: f64,
    /// The last sub-step's steering.
    steer: f64,
}

impl StanleyRun {
    /// Starts vehicle `i` at `s`; `hint` is a guess of the front axle's segment.
    fn new(
        i: usize,
        corridor: CorridorIdx,
        s: VehicleState,
        accel: f64,
        gain: f64,
        hint: usize,
    ) -> Self {
        let (sn, cs) = s.theta.sin_cos();
        Self {
            i,
            corridor,
            accel,
            gain,
            hint,
            s,
            sn,
            cs,
            steer: 0.0,
        }
    }

    /// Standing and not starting: every sub-step leaves the state as it is (the position moves
    /// by 0 · h, the speed stays clamped at 0), so one sub-step's steering is every one's.
    fn stands(&self) -> bool {
        self.s.v == 0.0 && self.accel <= 0.0
    }

    fn front(&self) -> Vec2 {
        Vec2::new(
            self.s.x + WHEELBASE * self.cs,
            self.s.y + WHEELBASE * self.sn,
        )
    }

    /// The steering at the current state, from the front axle's projection on `line`.
    #[inline]
    fn steering(&mut self, line: &Polyline) -> f64 {
        let f = line.project_hint(self.front(), self.hint);
        self.hint = f.seg;
        stanley_steer(line, f, self.s.theta, self.s.v, self.gain)
    }

    /// One Euler sub-step of `h` seconds along `line`.
    #[inline]
    fn sub_step(&mut self, line: &Polyline, h: f64) {
        self.steer = self.steering(line);
        let (sd, cd) = small_sin_cos(self.steer);
        let s = &mut self.s;
        let turn = s.v * (sd / cd) / WHEELBASE * h;
        s.x += s.v * self.cs * h;
        s.y += s.v * self.sn * h;
        s.theta = wrap_angle(s.theta + turn);
        s.v = (s.v + self.accel * h).max(0.0);
        (self.sn, self.cs) = if turn.abs() <= SMALL_ANGLE {
            let (st, ct) = small_sin_cos(turn);
            (self.sn * ct + self.cs * st, self.cs * ct - self.sn * st)
        } else {
            s.theta.sin_cos()
        };
    }
}

/// [`StanleyRun`] of one vehicle over one world step of `dt` seconds; returns the last
/// sub-step's steering.
#[cfg(test)]
fn integrate_stanley(
    s: &mut VehicleState,
    accel: f64,
    line: &Polyline,
    gain: f64,
    hint: usize,
    dt: f64,
) -> f64 {
    let mut run = StanleyRun::new(0, CorridorIdx::default(), *s, accel, gain, hint);
    if run.stands() {
        return run.steering(line);
    }
    let h = dt / f64::from(STANLEY_SUBSTEPS);
    for _ in 0..STANLEY_SUBSTEPS {
        run.sub_step(line, h);
    }
    *s = run.s;
    run.steer
}

/// Integrates the kinematic single-track model over `n` sub-steps of a step of `dt` seconds,
/// acceleration and steering held.
fn integrate(s: &mut VehicleState, accel: f64, steer: f64, dt: f64, n: u32) {
    let h = dt / f64::from(n);
    let tan_d = steer.tan();
    for _ in 0..n {
        let v_next = (s.v + accel * h).max(0.0);
        let v_avg = 0.5 * (s.v + v_next);
        let yaw_rate = v_avg * tan_d / WHEELBASE;
        let theta_mid = s.theta + yaw_rate * h * 0.5;
        let (sn, cs) = theta_mid.sin_cos();
        s.x += v_avg * cs * h;
        s.y += v_avg * sn * h;
        s.theta = wrap_angle(s.theta + yaw_rate * h);
        s.v = v_next;
    }
}

/// Wraps an angle to (-π, π].
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::PI;
    if a > -PI && a <= PI {
        // `a % 2π` is `a` itself for |a| < 2π (fmod is exact): nothing to wrap
        return a;
    }
    let mut a = a % (2.0 * PI);
    if a > PI {
        a -= 2.0 * PI;
    } else if a <= -PI {
        a += 2.0 * PI;
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::dense_merge;
    use rulesim_schemas::MacroAction;

    /// The plain O(n) scans the sorted occupant lists replace.
    fn brute_leader(w: &World, i: usize, c: CorridorIdx, ex: Option<usize>) -> Option<usize> {
        let si = w.frame(i, c).s;
        let mut best: Option<(usize, f64)> = None;
        for j in 0..w.vehicles.len() {
            if j == i || Some(j) == ex || !w.occupies(j, c) {
                continue;
            }
            let sj = w.frame(j, c).s;
            if (sj > si || (sj == si && j > i)) && best.is_none_or(|(_, bs)| sj < bs) {
                best = Some((j, sj));
            }
        }
        best.map(|b| b.0)
    }

    fn brute_follower(w: &World, i: usize, c: CorridorIdx) -> Option<usize> {
        let si = w.frame(i, c).s;
        let mut best: Option<(usize, f64)> = None;
        for j in 0..w.vehicles.len() {
            if j == i || !w.occupies(j, c) {
                continue;
            }
            let sj = w.frame(j, c).s;
            if (sj < si || (sj == si && j < i)) && best.is_none_or(|(_, bs)| sj > bs) {
                best = Some((j, sj));
            }
        }
        best.map(|b| b.0)
    }

    #[test]
    fn a_world_refuses_more_vehicles_than_it_has_slots() {
        let e = dense_merge(1, 1);
        let w = e.world();
        let v = w.vehicles()[0].clone();
        let many: Vec<Vehicle> = (0..=Slot::CAPACITY as u32)
            .map(|k| {
                let mut v = v.clone();
                v.id = AgentId(k);
                v
            })
            .collect();
        let err = World::new(w.road.clone(), w.params(), AgentId(0), many, 1)
            .err()
            .map(|e| e.to_string());
        assert_eq!(
            err.as_deref(),
            Some("65536 vehicles: a world holds at most 65535")
        );
    }

    #[test]
    fn sorted_leaders_and_followers_equal_the_plain_scans() {
        let mut checked = 0;
        for (n, seed) in [(5, 1), (20, 2), (50, 3)] {
            let mut w = dense_merge(n, seed).world().clone();
            for t in 0..60 {
                let nc = w.road.corridors.len();
                for i in 0..w.vehicles.len() {
                    for c in (0..nc).filter_map(CorridorIdx::from_index) {
                        assert_eq!(w.leader_on(i, c).map(|l| l.0), brute_leader(&w, i, c, None));
                        assert_eq!(w.follower_on(i, c).map(|f| f.0), brute_follower(&w, i, c));
                        let ex = (i + 1) % w.vehicles.len();
                        assert_eq!(
                            w.leader_excluding(i, c, Some(ex)).map(|l| l.0),
                            brute_leader(&w, i, c, Some(ex))
                        );
                        checked += 1;
                    }
                }
                let a = MacroAction::ALL[t % MacroAction::ALL.len()];
                w.step(&EgoAction::Macro(a)).unwrap();
            }
        }
        assert!(checked > 5000);
    }

    #[test]
    fn ties_in_arc_length_go_by_index() {
        // two vehicles at the same arc length ahead of and behind a third
        let mut w = dense_merge(3, 1).world().clone();
        let s0 = w.vehicles[0].state;
        for v in &mut w.vehicles {
            v.state.y = s0.y;
            v.state.theta = s0.theta;
        }
        w.vehicles[1].state.x = s0.x + 10.0;
        w.vehicles[2].state.x = s0.x + 10.0;
        w.refresh_frames();
        let c = w.vehicles[0].corridor;
        assert_eq!(w.leader_on(0, c).map(|l| l.0), brute_leader(&w, 0, c, None));
        assert_eq!(w.leader_on(0, c).map(|l| l.0), Some(1));
        assert_eq!(w.leader_on(1, c).map(|l| l.0), Some(2));
        assert_eq!(w.follower_on(2, c).map(|f| f.0), brute_follower(&w, 2, c));
        assert_eq!(w.follower_on(2, c).map(|f| f.0), Some(1));
        w.vehicles[0].state.x = s0.x + 20.0;
        w.refresh_frames();
        assert_eq!(w.follower_on(0, c).map(|f| f.0), brute_follower(&w, 0, c));
        assert_eq!(w.follower_on(0, c).map(|f| f.0), Some(1));
    }

    #[test]
    fn only_vehicles_past_the_exit_leave() {
        // two vehicles on the exit corridor: the first (lower id) past the end, the second
        // far before it; only the first may leave
        let mut w = dense_merge(3, 1).world().clone();
        let c = w.vehicles[1].corridor;
        let len = w.road.corridors[usize::from(c)].length();
        let line = w.road.corridors[usize::from(c)].line.clone();
        for (k, s) in [(1, len + 2.9), (2, 20.0)] {
            let p = line.to_cartesian(s.min(len), 0.0);
            w.vehicles[k].state.x = p.x + (s - len).max(0.0);
            w.vehicles[k].state.y = p.y;
            w.vehicles[k].state.theta = line.heading_at(s.min(len));
            w.vehicles[k].corridor = c;
        }
        w.refresh_frames();
        let ids: Vec<AgentId> = w.vehicles.iter().map(|v| v.id).collect();
        w.step(&EgoAction::Macro(MacroAction::KeepAccel0)).unwrap();
        let after: Vec<AgentId> = w.vehicles.iter().map(|v| v.id).collect();
        assert_eq!(after, vec![ids[0], ids[2]]);
        assert_eq!(w.exited(), 1);
    }

    /// The wrap as written before its fast path (fmod first).
    fn wrap_by_fmod(a: f64) -> f64 {
        use std::f64::consts::PI;
        let mut a = a % (2.0 * PI);
        if a > PI {
            a -= 2.0 * PI;
        } else if a <= -PI {
            a += 2.0 * PI;
        }
        a
    }

    proptest::proptest! {
        #[test]
        fn wrap_angle_fast_path_changes_no_bit(
            a in proptest::prop_oneof![-20.0f64..20.0, -4.0f64..4.0,
                proptest::strategy::Just(std::f64::consts::PI),
                proptest::strategy::Just(-std::f64::consts::PI),
                proptest::strategy::Just(f64::NAN)],
        ) {
            proptest::prop_assert_eq!(wrap_angle(a).to_bits(), wrap_by_fmod(a).to_bits());
        }
    }

    #[test]
    fn copy_from_equals_clone() {
        let mut a = dense_merge(20, 4).world().clone();
        let mut b = dense_merge(5, 9).world().clone();
        for _ in 0..5 {
            a.step(&EgoAction::Macro(MacroAction::GapKeeping)).unwrap();
        }
        b.copy_from(&a);
        assert_eq!(a.digest(), b.digest());
        for _ in 0..20 {
            a.step(&EgoAction::Macro(MacroAction::KeepAccel1)).unwrap();
            b.step(&EgoAction::Macro(MacroAction::KeepAccel1)).unwrap();
            assert_eq!(a.digest(), b.digest());
        }
    }

    /// BARK's tracking written plainly (`euler_int` with the platform's `sin_cos` and `tan`
    /// at every sub-step, the full projection, the bound by `atan2`): the oracle of
    /// [`integrate_stanley`]'s shortcuts.
    fn plain_stanley(s: &mut VehicleState, accel: f64, line: &Polyline, gain: f64, dt: f64) {
        let h = dt / f64::from(STANLEY_SUBSTEPS);
        for _ in 0..STANLEY_SUBSTEPS {
            let (sn, cs) = s.theta.sin_cos();
            let f = line.project(Vec2::new(s.x + WHEELBASE * cs, s.y + WHEELBASE * sn));
            // BARK's `GetTangentAngleAtS`: the mean direction at a vertex, else the segment's
            let pts = line.points();
            let heading = |a: Vec2, b: Vec2| (b - a).y.atan2((b - a).x);
            let at = |k: usize| (f.s - line.cumulative()[k]).abs() <= 1e-9;
            let tangent = if f.seg > 0 && at(f.seg) {
                let (h0, h1) = (
                    heading(pts[f.seg - 1], pts[f.seg]),
                    heading(pts[f.seg], pts[f.seg + 1]),
                );
                (0.5 * (h0.sin() + h1.sin())).atan2(0.5 * (h0.cos() + h1.cos()))
            } else if f.seg + 2 < pts.len() && at(f.seg + 1) {
                let (h0, h1) = (
                    heading(pts[f.seg], pts[f.seg + 1]),
                    heading(pts[f.seg + 1], pts[f.seg + 2]),
                );
                (0.5 * (h0.sin() + h1.sin())).atan2(0.5 * (h0.cos() + h1.cos()))
            } else {
                heading(pts[f.seg], pts[f.seg + 1])
            };
            let err = wrap_angle(tangent - s.theta);
            let max =
                STANLEY_MAX_STEER.min((STANLEY_LAT_ACC_MAX * WHEELBASE).atan2(s.v * s.v).abs());
            let steer = (err + (-gain * f.d).atan2(s.v)).clamp(-max, max);
            let v = s.v;
            s.x += v * cs * h;
            s.y += v * sn * h;
            s.theta = wrap_angle(s.theta + v * steer.tan() / WHEELBASE * h);
            s.v = (v + accel * h).max(0.0);
        }
    }

    /// A bent lane of 12 segments (the projection's pruned path) and the states that track it.
    fn bent_line() -> Polyline {
        let pts = (0..=12)
            .map(|k| {
                let a = 0.08 * f64::from(k);
                Vec2::new(60.0 * a.sin(), 60.0 - 60.0 * a.cos())
                    + Vec2::new(2.0 * f64::from(k), 0.0)
            })
            .collect();
        Polyline::new(pts).unwrap()
    }

    proptest::proptest! {
        /// The Taylor sine and cosine are the platform's within 2 ulps on their range.
        #[test]
        fn small_sin_cos_is_the_platforms(x in -SMALL_ANGLE..=SMALL_ANGLE) {
            let (s, c) = small_sin_cos(x);
            let (ls, lc) = x.sin_cos();
            proptest::prop_assert!((s - ls).abs() <= 2.0 * f64::EPSILON * ls.abs().max(f64::MIN_POSITIVE), "sin {x}: {s} vs {ls}");
            proptest::prop_assert!((c - lc).abs() <= 2.0 * f64::EPSILON, "cos {x}: {c} vs {lc}");
        }

        /// Five seconds of Stanley tracking from any offset, heading error and speed: the fast
        /// sub-steps stay within a micrometre of the plain ones.
        #[test]
        fn fast_stanley_is_the_plain_one(
            along in 0.0f64..60.0, off in -3.0f64..3.0, dth in -0.3f64..0.3,
            v in 0.0f64..20.0, accel in -3.0f64..2.0, gain in 0.5f64..3.0,
        ) {
            let line = bent_line();
            let (p, dir) = line.point_at(along);
            let theta = dir.y.atan2(dir.x) + dth;
            let q = p + Vec2::new(-dir.y, dir.x) * off;
            let start = VehicleState { x: q.x, y: q.y, theta, v };
            let (mut a, mut b) = (start, start);
            for _ in 0..25 {
                let hint = line.project(a.pos()).seg;
                integrate_stanley(&mut a, accel, &line, gain, hint, 0.2);
                plain_stanley(&mut b, accel, &line, gain, 0.2);
            }
            proptest::prop_assert!((a.pos() - b.pos()).norm() < 1e-6, "{a:?} vs {b:?}");
            proptest::prop_assert!(wrap_angle(a.theta - b.theta).abs() < 1e-9);
            proptest::prop_assert!((a.v - b.v).abs() < 1e-9);
        }
    }

    /// Off the centre line by 1.5 m at 10 m/s, BARK's tracking brings the front axle back
    /// within 5 cm in 6 s without overshooting by more than 20 cm, the steering always within
    /// its bound.
    #[test]
    fn stanley_returns_to_the_centre_line() {
        let line = bent_line();
        let (p, dir) = line.point_at(5.0);
        let q = p + Vec2::new(-dir.y, dir.x) * 1.5;
        let mut s = VehicleState {
            x: q.x,
            y: q.y,
            theta: dir.y.atan2(dir.x),
            v: 10.0,
        };
        let front = |s: &VehicleState| {
            line.project(s.pos() + Vec2::new(s.theta.cos(), s.theta.sin()) * WHEELBASE)
                .d
        };
        let mut lowest = f64::INFINITY;
        for _ in 0..30 {
            let hint = line.project(s.pos()).seg;
            let steer =
                integrate_stanley(&mut s, 0.0, &line, crate::behavior::STANLEY_GAIN, hint, 0.2);
            let bound = STANLEY_MAX_STEER.min((STANLEY_LAT_ACC_MAX * WHEELBASE).atan2(100.0));
            assert!(steer.abs() <= bound + 1e-15, "{steer} beyond {bound}");
            lowest = lowest.min(front(&s));
        }
        assert!(front(&s).abs() < 0.05, "still {} m off", front(&s));
        assert!(lowest > -0.2, "overshot to {lowest} m");
    }

    /// A standing vehicle that is not starting keeps its state bit for bit.
    #[test]
    fn a_standing_vehicle_stays_put() {
        let line = bent_line();
        let q = line.to_cartesian(10.0, 0.7);
        let start = VehicleState {
            x: q.x,
            y: q.y,
            theta: 0.1,
            v: 0.0,
        };
        let mut s = start;
        let steer = integrate_stanley(&mut s, -2.0, &line, 1.0, 0, 0.2);
        assert_eq!(s, start);
        assert!(steer < 0.0, "left of the line: steers right, got {steer}");
    }
}
