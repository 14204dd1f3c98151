//! The planner of the lock-step loop seen from the world ([`RemotePlanner`]), and the world's
//! snapshot as sent to it ([`snapshot_of`]).

use std::time::{Duration, Instant};

use rulesim_schemas::wire::{
    self, Action, AgentState, FLAG_CHANGING, MAX_AGENTS, Snapshot, WIRE_SCHEMA_VERSION, WaitMode,
};
use rulesim_world::episode::PlanError;
use rulesim_world::{Planner, World};

use super::SimServer;

/// The planner of the lock-step loop, seen from the world: sends a [`Snapshot`] and waits for
/// the [`Action`] with a timeout, validating episode id, tick and action.
pub(super) struct RemotePlanner<'a> {
    server: &'a mut SimServer,
    name: String,
    episode_id: u64,
    seed: u64,
    timeout: Duration,
    min_gap: f64,
    /// Violations per rule so far (rule set order), for the snapshots.
    pub(super) violations: Vec<u32>,
    /// The search iterations the planner reported with its last action (0: none).
    iterations: u32,
}

/// Fills one agent's wire state.
fn agent_state(w: &World, i: usize) -> AgentState {
    let v = &w.vehicles()[i];
    let f = w.frame(i, v.corridor);
    AgentState {
        id: v.id.get(),
        lane: u32::from(w.lane_of(i)),
        corridor: u32::from(v.corridor),
        flags: if v.changing { FLAG_CHANGING } else { 0 },
        x: v.state.x,
        y: v.state.y,
        theta: v.state.theta,
        v: v.state.v,
        accel: v.last_accel,
        steer: v.last_steer,
        length: v.length,
        width: v.width,
        s: f.s,
        d: f.d,
    }
}

/// The snapshot of a world at its current tick as the server sends it (`schemas/WIRE.md`,
/// `Snapshot`): the ego, the nearest [`MAX_AGENTS`] others in ascending id (ties in distance
/// go to the lower id), `episode_id` and `planner_seed` as given, and `min_gap` as the
/// evaluator status `min_front_gap_m` (NaN: none yet). The rule violation counts are left at
/// zero (the server fills them from its evaluators).
pub fn snapshot_of(w: &World, episode_id: u64, planner_seed: u64, min_gap: f64) -> Snapshot {
    let ei = w.ego_index();
    let ego = agent_state(w, ei);
    let mut idx: Vec<(f64, u32, usize)> = w
        .vehicles()
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != ei)
        .map(|(i, v)| {
            let dx = v.state.x - ego.x;
            let dy = v.state.y - ego.y;
            (dx * dx + dy * dy, v.id.get(), i)
        })
        .collect();
    let total = idx.len();
    if idx.len() > MAX_AGENTS {
        idx.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        idx.truncate(MAX_AGENTS);
    }
    idx.sort_by_key(|e| e.1);
    let mut s = Snapshot {
        schema_version: WIRE_SCHEMA_VERSION,
        n_others: idx.len() as u32,
        episode_id,
        tick: w.tick(),
        planner_seed,
        sim_time_s: w.time(),
        min_front_gap_m: min_gap,
        others_exited: w.exited(),
        n_others_total: total as u32,
        ego,
        ..Snapshot::default()
    };
    for (k, (_, _, i)) in idx.iter().enumerate() {
        s.others[k] = agent_state(w, *i);
    }
    s
}

impl Planner for RemotePlanner<'_> {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn decide(
        &mut self,
        world: &World,
        seed: u64,
    ) -> Result<rulesim_schemas::EgoAction, PlanError> {
        let tick = world.tick();
        debug_assert_eq!(seed, rulesim_world::episode::planner_seed(self.seed, tick));
        if let Some((_, gap)) = world.leader_on(world.ego_index(), world.ego_corridor()) {
            self.min_gap = if self.min_gap.is_nan() {
                gap
            } else {
                self.min_gap.min(gap)
            };
        }
        let mut snap = snapshot_of(world, self.episode_id, seed, self.min_gap);
        let n = self.violations.len().min(wire::MAX_RULES);
        snap.n_rules = n as u32;
        snap.violations[..n].copy_from_slice(&self.violations[..n]);
        self.exchange(snap)
    }

    fn iterations_per_decision(&self) -> Option<u32> {
        (self.iterations > 0).then_some(self.iterations)
    }

    fn observe(&mut self, e: &rulesim_world::Episode) {
        if let Some(l) = e.ltl() {
            self.violations.clear();
            self.violations.extend(l.tallies().iter().map(|t| t.count));
        }
    }
}

impl<'a> RemotePlanner<'a> {
    /// The planner `name` (as it acknowledged the header) of an episode.
    pub(super) fn new(
        server: &'a mut SimServer,
        name: String,
        episode_id: u64,
        seed: u64,
        timeout: Duration,
    ) -> Self {
        Self {
            server,
            name,
            episode_id,
            seed,
            timeout,
            min_gap: f64::NAN,
            violations: Vec::new(),
            iterations: 0,
        }
    }

    /// Sends one snapshot and waits for its action (timeout, liveness, validation).
    pub(super) fn exchange(
        &mut self,
        snap: Snapshot,
    ) -> Result<rulesim_schemas::EgoAction, PlanError> {
        let tick = snap.tick;
        let srv = &mut *self.server;
        let send_error = |e: &dyn std::fmt::Debug| {
            PlanError(rulesim_ipc::services::send_error("snapshot", &e).to_string())
        };
        let pending = srv
            .ports
            .step
            .loan_uninit()
            .map_err(|e| send_error(&e))?
            .write_payload(snap)
            .send()
            .map_err(|e| send_error(&e))?;
        let event = srv.opts.wait_mode == WaitMode::Event;
        if event {
            let _ = srv.ports.snapshot_notifier.notify();
        }
        let start = Instant::now();
        let mut next_check = Duration::from_millis(20);
        loop {
            match pending.receive() {
                Ok(Some(resp)) => {
                    let a: Action = *resp.payload();
                    if a.episode_id != self.episode_id {
                        return Err(PlanError(format!(
                            "planner answered for episode {} in episode {}",
                            a.episode_id, self.episode_id
                        )));
                    }
                    if a.tick != tick {
                        return Err(PlanError(format!(
                            "planner answered for tick {} at tick {tick}",
                            a.tick
                        )));
                    }
                    self.iterations = a.iterations;
                    return a.to_ego().map_err(|e| PlanError(e.to_string()));
                }
                Ok(None) => {}
                Err(e) => {
                    return Err(PlanError(
                        rulesim_ipc::services::receive_error("action", &e).to_string(),
                    ));
                }
            }
            let waited = start.elapsed();
            if waited >= self.timeout {
                return Err(PlanError(format!(
                    "planner timed out after {} ms at tick {tick}",
                    self.timeout.as_millis()
                )));
            }
            if waited >= next_check {
                next_check = waited + Duration::from_millis(20);
                srv.ports.cleanup();
                if !pending.is_connected() || !srv.ports.planner_attached() {
                    // an answer may have landed between the receive above and this check
                    if let Ok(Some(resp)) = pending.receive() {
                        let a: Action = *resp.payload();
                        if a.episode_id == self.episode_id && a.tick == tick {
                            return a.to_ego().map_err(|e| PlanError(e.to_string()));
                        }
                    }
                    return Err(PlanError("planner process vanished".into()));
                }
                if srv.poll_control_busy(self.episode_id, tick) {
                    return Err(PlanError("server shutting down".into()));
                }
            }
            if event {
                let _ = srv
                    .ports
                    .action_listener
                    .timed_wait(|_| {}, Duration::from_millis(5));
            } else {
                std::thread::yield_now();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rulesim_world::generation::dense_merge;

    #[test]
    fn snapshots_carry_the_world_and_the_nearest_others_in_id_order() {
        let ep = dense_merge(10, 7);
        let w = ep.world();
        let s = snapshot_of(w, 4, 99, f64::NAN);
        assert_eq!((s.episode_id, s.tick, s.planner_seed), (4, 0, 99));
        assert_eq!(s.schema_version, WIRE_SCHEMA_VERSION);
        assert_eq!(s.ego.id, w.ego_id().get());
        assert_eq!(s.n_others as usize, w.vehicles().len() - 1);
        assert_eq!(s.n_others_total, s.n_others);
        let ids: Vec<u32> = s.others().iter().map(|a| a.id).collect();
        assert!(ids.windows(2).all(|p| p[0] < p[1]), "{ids:?}");
        assert!(!ids.contains(&s.ego.id));
        assert_eq!((s.n_rules, s.violations), (0, [0; wire::MAX_RULES]));

        // more agents than fit: the nearest ones are kept
        let big = dense_merge(MAX_AGENTS + 8, 7);
        let w = big.world();
        let s = snapshot_of(w, 1, 0, 3.0);
        assert_eq!(s.n_others as usize, MAX_AGENTS);
        assert_eq!(s.n_others_total as usize, w.vehicles().len() - 1);
        let dist = |a: &AgentState| (a.x - s.ego.x).hypot(a.y - s.ego.y);
        let farthest_kept = s.others().iter().map(dist).fold(0.0, f64::max);
        let kept: Vec<u32> = s.others().iter().map(|a| a.id).collect();
        for (i, v) in w.vehicles().iter().enumerate() {
            if v.id.get() != s.ego.id && !kept.contains(&v.id.get()) {
                assert!(dist(&agent_state(w, i)) >= farthest_kept);
            }
        }
    }
}
