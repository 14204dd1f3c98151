//! The episode runner shared by the server and `rulesim run --in-process`: builds a
//! [`Prepared`] episode (with the LTL evaluators of its rule set), drives it with a
//! [`Planner`] to its end, writes the recording frame by frame (each tick's violations after
//! its tick frame) and returns the [`EpisodeResult`] with violations and planning-time
//! statistics (wall time around each decision: this crate may read the clock, the world and
//! the planners may not), the search rate among them (the only place it is computed).

// the planning-time statistics are this module's job (the one clock of the engine)
#![allow(clippy::disallowed_types, clippy::disallowed_methods)]
use std::path::Path;
use std::time::Instant;

use rulesim_schemas::recording::{EndRecord, Frame, RecordingHeader, RulesSource, TickRecord};
use rulesim_schemas::result::digest_hex;
use rulesim_schemas::{EgoAction, EpisodeResult, Outcome};
use rulesim_world::episode::PlanError;
use rulesim_world::observation::RoadMismatch;
use rulesim_world::{Episode, Policy, World};

use crate::load::{BuildError, Loaded};
use crate::prepare::Prepared;
use crate::record::{RecordError, RecordingWriter};

/// Why an episode could not be run (planner faults are not errors: they abort the episode).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The scenario does not build on its map.
    #[error(transparent)]
    Build(#[from] BuildError),
    /// The rule set reads a label the map cannot provide.
    #[error("rule set {rules} cannot be used on {scenario}: {source}")]
    Rules {
        /// The rule set's name (path).
        rules: String,
        /// The scenario's path.
        scenario: String,
        /// What is missing.
        source: RoadMismatch,
    },
    /// The recording could not be created or finished.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// A tick frame could not be written.
    #[error("the recording could not be written; the episode result is not reported: {0}")]
    RecordingLost(RecordError),
    /// The end frame could not be written or the file not be synced.
    #[error("closing the recording: {0}")]
    Closing(RecordError),
}

/// Measures the wall time of every decision of the planner it wraps.
struct Timed<'a> {
    inner: &'a mut dyn Policy,
    ms: Vec<f64>,
}

impl Policy for Timed<'_> {
    fn name(&self) -> String {
        self.inner.name()
    }
    fn decide(&mut self, w: &World, seed: u64) -> Result<EgoAction, PlanError> {
        let t0 = Instant::now();
        let r = self.inner.decide(w, seed);
        self.ms.push(t0.elapsed().as_secs_f64() * 1e3);
        r
    }
    fn iterations_per_decision(&self) -> Option<u32> {
        self.inner.iterations_per_decision()
    }
    fn observe(&mut self, e: &Episode) {
        self.inner.observe(e);
    }
}

/// Runs one episode, writing the recording frame by frame when asked and, with `trace`, every
/// vehicle's state at every tick as CSV rows ([`TRACE_HEADER`]).
pub fn run_episode(
    prepared: &Prepared,
    planner: &mut dyn Policy,
    record: Option<&Path>,
    mut trace: Option<&mut String>,
) -> Result<EpisodeResult, RunError> {
    let Prepared {
        loaded,
        seed,
        params,
        rules,
        ..
    } = prepared;
    let (seed, params, rules) = (*seed, *params, rules.as_ref());
    let mut episode = loaded.episode(seed, params)?;
    if let Some(book) = rules {
        episode = episode
            .with_rules(book.clone())
            .map_err(|source| RunError::Rules {
                rules: book.source().name.clone(),
                scenario: loaded.scenario_src.name.clone(),
                source,
            })?;
    }
    let mut writer = match record {
        Some(path) => {
            let mut w = RecordingWriter::create(path)?;
            w.write(&Frame::Header(RecordingHeader {
                tool_version: env!("CARGO_PKG_VERSION").to_string(),
                scenario_path: loaded.scenario_src.name.clone(),
                scenario_text: loaded.scenario_src.text.clone(),
                map_path: loaded.map_src.name.clone(),
                map_text: loaded.map_src.text.clone(),
                seed,
                params,
                planner: planner.name(),
                initial_digest: episode.world().digest(),
                rules: rules.map(|b| RulesSource {
                    path: b.source().name.clone(),
                    text: b.source().text.clone(),
                }),
            }))?;
            Some(w)
        }
        None => None,
    };
    if let Some(csv) = trace.as_deref_mut() {
        trace_rows(episode.world(), csv);
    }
    let mut write_error = None;
    // violations of the initial state (tick 0) come right after the header
    let mut written = episode.ltl().map_or(0, |l| l.events().len());
    if let (Some(w), Some(l)) = (writer.as_mut(), episode.ltl())
        && written > 0
    {
        w.write(&Frame::Violations(l.events().to_vec()))
            .map_err(RunError::RecordingLost)?;
    }
    let mut timed = Timed {
        inner: planner,
        ms: Vec::new(),
    };
    episode.run(&mut timed, &mut |tick, action, report, ep| {
        written += report.violations;
        if let Some(csv) = trace.as_deref_mut() {
            trace_rows(ep.world(), csv);
        }
        if let (Some(w), None) = (writer.as_mut(), write_error.as_ref()) {
            let mut res = w.write(&Frame::Tick(TickRecord {
                tick,
                action: *action,
                digest: report.digest,
            }));
            // this step's violations follow its tick frame
            if let (Ok(()), Some(l)) = (&res, ep.ltl())
                && report.violations > 0
            {
                let ev = l.events();
                res = w.write(&Frame::Violations(
                    ev[ev.len() - report.violations..].to_vec(),
                ));
            }
            if let Err(e) = res {
                write_error = Some(e);
            }
        }
    });
    if let Some(e) = write_error {
        return Err(RunError::RecordingLost(e));
    }
    let mut result = result_of(loaded, &episode, &timed.name(), record);
    if !timed.ms.is_empty() {
        let total: f64 = timed.ms.iter().sum();
        let mean = total / timed.ms.len() as f64;
        result.planning_ms_mean = Some(mean);
        result.planning_ms_max = Some(timed.ms.iter().copied().fold(0.0, f64::max));
        result.iterations_per_s = search_rate(timed.iterations_per_decision(), mean);
    }
    if let Some(mut w) = writer {
        // final transits of an episode that ended outside a step (an abort)
        if let Some(l) = episode.ltl()
            && l.events().len() > written
        {
            w.write(&Frame::Violations(l.events()[written..].to_vec()))
                .map_err(RunError::Closing)?;
        }
        w.write(&Frame::End(EndRecord {
            outcome: result.outcome,
            reason: result.reason.clone(),
            steps: result.steps,
            final_digest: episode.world().digest(),
        }))
        .map_err(RunError::Closing)?;
        w.finish().map_err(RunError::Closing)?;
    }
    Ok(result)
}

/// Search iterations per second of planning time: the budget behind each decision over the
/// mean decision time (`None` for a planner that does not search). The one place the rate is
/// computed, in process and on a server alike: over the wire the budget is the one the planner
/// acknowledged the header with, the time the server's wait for each action.
fn search_rate(iterations: Option<u32>, mean_ms: f64) -> Option<f64> {
    iterations
        .filter(|_| mean_ms > 0.0)
        .map(|n| f64::from(n) / (mean_ms / 1e3))
}

/// The result of a finished episode.
pub fn result_of(
    loaded: &Loaded,
    e: &Episode,
    planner: &str,
    record: Option<&Path>,
) -> EpisodeResult {
    let w = e.world();
    let outcome = e.outcome().unwrap_or(Outcome::Aborted);
    EpisodeResult {
        scenario: loaded.scenario.name.clone(),
        ego: w.ego_id().get(),
        seed: e.seed(),
        planner: planner.to_string(),
        outcome,
        reason: e.reason().map(str::to_string),
        steps: w.tick(),
        sim_time_s: w.time(),
        collided: outcome == Outcome::Collision,
        reached_goal: outcome == Outcome::Goal,
        final_digest: digest_hex(w.digest()),
        recording: record.map(|p| p.display().to_string()),
        evaluators: e.evaluators().clone(),
        rule_set: e.ltl().map(|l| l.book().name().to_string()),
        violations: e
            .ltl()
            .map(|l| {
                l.named_tallies()
                    .map(|(n, t)| (n.to_string(), t.count))
                    .collect()
            })
            .unwrap_or_default(),
        violation_first_tick: e
            .ltl()
            .map(|l| {
                l.named_tallies()
                    .map(|(n, t)| (n.to_string(), t.first_tick))
                    .collect()
            })
            .unwrap_or_default(),
        violation_events: e.ltl().map(|l| l.events().to_vec()).unwrap_or_default(),
        planning_ms_mean: None,
        planning_ms_max: None,
        iterations_per_s: None,
    }
}

/// CSV header of `--trace-csv`.
pub const TRACE_HEADER: &str = "tick,id,ego,x,y,theta,v,accel,steer,corridor,changing\n";

/// Appends every active vehicle's state as CSV rows.
pub fn trace_rows(w: &World, csv: &mut String) {
    use std::fmt::Write as _;
    for v in w.vehicles() {
        let _ = writeln!(
            csv,
            "{},{},{},{:.4},{:.4},{:.5},{:.4},{:.4},{:.5},{},{}",
            w.tick(),
            v.id,
            u8::from(v.id == w.ego_id()),
            v.state.x,
            v.state.y,
            v.state.theta,
            v.state.v,
            v.last_accel,
            v.last_steer,
            v.corridor,
            u8::from(v.changing)
        );
    }
}
