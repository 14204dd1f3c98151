//! The episode runner shared by the server and `rulesim run --in-process`: builds an episode,
//! drives it with a [`Planner`] to its end, writes the recording frame by frame and returns the
//! [`EpisodeResult`].

use std::path::Path;

use rulesim_schemas::recording::{EndRecord, Frame, RecordingHeader, SimParams, TickRecord};
use rulesim_schemas::result::digest_hex;
use rulesim_schemas::{EpisodeResult, Outcome};
use rulesim_world::{Episode, Planner, World};

use crate::load::{BuildError, Loaded};
use crate::record::{RecordError, RecordingWriter};

/// Why an episode could not be run (planner faults are not errors: they abort the episode).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The scenario does not build on its map.
    #[error(transparent)]
    Build(#[from] BuildError),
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

/// Runs one episode, writing the recording frame by frame when asked.
pub fn run_episode(
    loaded: &Loaded,
    seed: u64,
    planner: &mut dyn Planner,
    record: Option<&Path>,
    mut trace: Option<&mut String>,
) -> Result<EpisodeResult, RunError> {
    let params = SimParams::default();
    let mut episode = loaded.episode(seed, params)?;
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
            }))?;
            Some(w)
        }
        None => None,
    };
    if let Some(csv) = trace.as_deref_mut() {
        trace_rows(episode.world(), csv);
    }
    let mut write_error = None;
    episode.run(planner, &mut |tick, action, report, world| {
        if let Some(csv) = trace.as_deref_mut() {
            trace_rows(world, csv);
        }
        if let (Some(w), None) = (writer.as_mut(), write_error.as_ref())
            && let Err(e) = w.write(&Frame::Tick(TickRecord {
                tick,
                action: *action,
                digest: report.digest,
            }))
        {
            write_error = Some(e);
        }
    });
    if let Some(e) = write_error {
        return Err(RunError::RecordingLost(e));
    }
    let result = result_of(loaded, &episode, &planner.name(), record);
    if let Some(mut w) = writer {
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
        ego: w.ego_id(),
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
