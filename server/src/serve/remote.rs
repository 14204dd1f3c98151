//! The planner of the lock-step loop seen from the world ([`RemotePlanner`]); the snapshot it
//! sends is the world's wire view (`rulesim_world::episode::snapshot_of`).

use std::time::{Duration, Instant};

use rulesim_schemas::wire::{self, Action, SessionAck, Snapshot, WaitMode};
use rulesim_world::episode::{CANCELLED, PlanError, snapshot_of};
use rulesim_world::{Policy, World};

use super::SimServer;
use super::control::Busy;

/// The planner of the lock-step loop, seen from the world: sends a [`Snapshot`] and waits for
/// the [`Action`] with a timeout, validating episode id, tick and action.
pub(super) struct RemotePlanner<'a> {
    server: &'a mut SimServer,
    name: String,
    /// The search iterations per decision the planner acknowledged the header with.
    search_iterations: Option<u32>,
    episode_id: u64,
    seed: u64,
    timeout: Duration,
    min_gap: f64,
    /// Violations per rule so far (rule set order), for the snapshots.
    pub(super) violations: Vec<u32>,
    /// When control requests were last served (status, cancel, shutdown).
    last_poll: Instant,
    /// The final state, once a step ended the episode (for the episode end message).
    pub(super) final_snapshot: Option<Snapshot>,
}

/// How often a running episode serves control requests, also when every step is fast.
const CONTROL_POLL: Duration = Duration::from_millis(20);

impl Policy for RemotePlanner<'_> {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn decide(
        &mut self,
        world: &World,
        seed: u64,
    ) -> Result<rulesim_schemas::EgoAction, PlanError> {
        debug_assert_eq!(
            seed,
            rulesim_world::episode::planner_seed(self.seed, world.tick())
        );
        let snap = self.snapshot(world);
        self.exchange(snap)
    }

    fn iterations_per_decision(&self) -> Option<u32> {
        self.search_iterations
    }

    fn observe(&mut self, e: &rulesim_world::Episode) {
        if let Some(l) = e.ltl() {
            self.violations.clear();
            self.violations.extend(l.tallies().iter().map(|t| t.count));
        }
        if e.outcome().is_some() {
            let mut last = self.snapshot(e.world());
            last.status = wire::STATUS_ENDED;
            self.final_snapshot = Some(last);
        }
    }
}

impl<'a> RemotePlanner<'a> {
    /// The planner of an episode, as its acknowledgement of the header describes it (its name
    /// and search budget).
    pub(super) fn new(
        server: &'a mut SimServer,
        ack: SessionAck,
        episode_id: u64,
        seed: u64,
        timeout: Duration,
    ) -> Self {
        Self {
            server,
            name: ack.planner,
            search_iterations: ack.search_iterations,
            episode_id,
            seed,
            timeout,
            min_gap: f64::NAN,
            violations: Vec::new(),
            last_poll: Instant::now(),
            final_snapshot: None,
        }
    }

    /// The snapshot of `world` as the planner sees it (the evaluator status and the violation
    /// counts of the server's evaluators filled in).
    fn snapshot(&mut self, world: &World) -> Snapshot {
        if let Some((_, gap)) = world.leader_on(world.ego_index(), world.ego_corridor()) {
            self.min_gap = if self.min_gap.is_nan() {
                gap
            } else {
                self.min_gap.min(gap)
            };
        }
        let seed = rulesim_world::episode::planner_seed(self.seed, world.tick());
        let mut snap = snapshot_of(world, self.episode_id, seed, self.min_gap);
        let n = self.violations.len().min(wire::MAX_RULES);
        snap.n_rules = n as u32;
        snap.violations[..n].copy_from_slice(&self.violations[..n]);
        snap
    }

    /// Serves the control requests that arrived, at most every [`CONTROL_POLL`]; an error if
    /// the episode must end (shutdown, cancel).
    fn poll_control(&mut self, tick: u64) -> Result<(), PlanError> {
        if self.last_poll.elapsed() < CONTROL_POLL {
            return Ok(());
        }
        self.last_poll = Instant::now();
        match self.server.poll_control_busy(self.episode_id, tick) {
            Busy::Continue => Ok(()),
            Busy::Shutdown => Err(PlanError("server shutting down".into())),
            Busy::Cancel => Err(PlanError(CANCELLED.into())),
        }
    }

    /// Sends one snapshot and waits for its action (timeout, liveness, validation).
    pub(super) fn exchange(
        &mut self,
        snap: Snapshot,
    ) -> Result<rulesim_schemas::EgoAction, PlanError> {
        let tick = snap.tick;
        self.poll_control(tick)?;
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
                match srv.poll_control_busy(self.episode_id, tick) {
                    Busy::Continue => {}
                    Busy::Shutdown => return Err(PlanError("server shutting down".into())),
                    Busy::Cancel => return Err(PlanError(CANCELLED.into())),
                }
            }
            if event && waited >= srv.opts.event_spin {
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
