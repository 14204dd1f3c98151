//! Replay: re-simulates a recording without any planner (the recorded actions drive the ego)
//! and checks every tick's digest, the violation timeline, the outcome and the final digest.
//! Next to the runner because it is the runner's episode run backwards from its recording:
//! the same loading, the same parameters, the same evaluators.

use std::path::Path;
use std::sync::Arc;

use rulesim_schemas::recording::{Recording, RecordingError};
use rulesim_schemas::result::digest_hex;
use rulesim_schemas::{FormatError, Outcome, ScenarioFile, SourceText, ViolationEvent};
use rulesim_world::episode::EpisodeError;
use rulesim_world::observation::RoadMismatch;
use rulesim_world::{Episode, RuleBook, RuleSetError};

use crate::load::{BuildError, LoadError, load_texts};

/// What a successful replay found.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ReplayReport {
    /// The recording file.
    pub recording: String,
    /// The scenario's name.
    pub scenario: String,
    /// The episode seed.
    pub seed: u64,
    /// Recorded ticks.
    pub ticks: u64,
    /// The recorded outcome (`None`: the recording has no end frame).
    pub outcome: Option<String>,
    /// The recording was cut short (a crash while recording).
    pub truncated: bool,
    /// The digest after the last tick.
    pub final_digest: String,
    /// Violations re-found by the LTL evaluators (all equal to the recorded ones).
    pub violations: usize,
    /// The violation timeline itself (equal to the recorded one; not printed).
    #[serde(skip)]
    pub events: Vec<ViolationEvent>,
}

/// Why a recording did not replay.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The file cannot be read.
    #[error("cannot read {path}: {cause}")]
    Read {
        /// The file.
        path: String,
        /// The I/O error.
        cause: std::io::Error,
    },
    /// The file is not a recording.
    #[error("{path} is not a readable recording: {cause}")]
    Decode {
        /// The file.
        path: String,
        /// Why.
        cause: RecordingError,
    },
    /// The recorded scenario text does not parse.
    #[error(transparent)]
    Scenario(#[from] FormatError),
    /// The recorded map does not load.
    #[error(transparent)]
    Load(#[from] LoadError),
    /// The recorded scenario does not build.
    #[error(transparent)]
    Build(#[from] BuildError),
    /// The recorded rule set is not valid.
    #[error(transparent)]
    Rules(#[from] RuleSetError),
    /// The recorded rule set does not fit the recorded map.
    #[error(transparent)]
    RulesMismatch(#[from] RoadMismatch),
    /// The ticks are not in order.
    #[error("recording is out of order: expected tick {expected}, found tick {found}")]
    OutOfOrder {
        /// The next tick of the re-simulation.
        expected: u64,
        /// The tick in the recording.
        found: u64,
    },
    /// The world refused a recorded action.
    #[error("replay failed at tick {tick}: the recorded action {action} was refused: {cause}")]
    Refused {
        /// The tick.
        tick: u64,
        /// The action.
        action: String,
        /// Why.
        cause: EpisodeError,
    },
    /// The re-simulation differs from the recording.
    #[error("replay diverged {0}")]
    Diverged(String),
}

/// Replays a recording file.
pub fn replay(path: &Path) -> Result<ReplayReport, ReplayError> {
    replay_observed(path, |_| {})
}

/// Replays a recording file like [`replay`], showing the re-simulated episode to `on_state`
/// at its initial state and after every step (each state digest-checked before it is shown).
pub fn replay_observed(
    path: &Path,
    mut on_state: impl FnMut(&Episode),
) -> Result<ReplayReport, ReplayError> {
    let shown = path.display().to_string();
    let bytes = rulesim_schemas::input::read_bytes(path, rulesim_schemas::input::MAX_DATA_BYTES)
        .map_err(|cause| ReplayError::Read {
            path: shown.clone(),
            cause,
        })?;
    let rec = Recording::decode(&bytes).map_err(|cause| ReplayError::Decode {
        path: shown.clone(),
        cause,
    })?;
    let h = &rec.header;
    let scenario_src = SourceText::new(
        format!("{} (in {shown})", h.scenario_path),
        h.scenario_text.clone(),
    );
    let map_src = SourceText::new(format!("{} (in {shown})", h.map_path), h.map_text.clone());
    let scenario = ScenarioFile::parse(&scenario_src)?;
    let loaded = load_texts(scenario_src, map_src, scenario)?;
    let mut episode = loaded.episode(h.seed, h.params)?;
    if let Some(r) = &h.rules {
        let src = SourceText::new(format!("{} (in {shown})", r.path), r.text.clone());
        let book = RuleBook::load(&src)?;
        episode = episode.with_rules(Arc::new(book))?;
    }
    let initial = episode.world().digest();
    if initial != h.initial_digest {
        return Err(ReplayError::Diverged(format!(
            "at tick 0 (initial state): recorded digest {}, re-simulated {}",
            digest_hex(h.initial_digest),
            digest_hex(initial)
        )));
    }
    on_state(&episode);
    for t in &rec.ticks {
        if t.tick != episode.world().tick() {
            return Err(ReplayError::OutOfOrder {
                expected: episode.world().tick(),
                found: t.tick,
            });
        }
        let report = episode
            .step(&t.action)
            .map_err(|cause| ReplayError::Refused {
                tick: t.tick,
                action: t.action.to_string(),
                cause,
            })?;
        if report.digest != t.digest {
            return Err(ReplayError::Diverged(format!(
                "at tick {} (action {}): recorded digest {}, re-simulated {}",
                t.tick,
                t.action,
                digest_hex(t.digest),
                digest_hex(report.digest)
            )));
        }
        on_state(&episode);
    }
    let final_digest = episode.world().digest();
    if let Some(end) = &rec.end
        && end.outcome == Outcome::Aborted
    {
        // the abort came from outside the world; end the re-simulation the same way so the
        // evaluators make their final transits
        episode.abort(end.reason.clone().unwrap_or_default());
    }
    let replayed_violations = episode.ltl().map(|l| l.events()).unwrap_or_default();
    if let Some(i) = (0..replayed_violations.len().max(rec.violations.len()))
        .find(|&i| replayed_violations.get(i) != rec.violations.get(i))
    {
        let show = |e: Option<&ViolationEvent>| match e {
            Some(e) => format!(
                "{} at tick {} (agents {:?}{})",
                e.rule,
                e.tick,
                e.agents,
                if e.at_end { ", final transit" } else { "" }
            ),
            None => "nothing".to_string(),
        };
        return Err(ReplayError::Diverged(format!(
            "in rule violation {}: recorded {}, re-evaluated {}",
            i + 1,
            show(rec.violations.get(i)),
            show(replayed_violations.get(i))
        )));
    }
    if let Some(end) = &rec.end {
        if end.final_digest != final_digest {
            return Err(ReplayError::Diverged(format!(
                "at the end: recorded final digest {}, re-simulated {}",
                digest_hex(end.final_digest),
                digest_hex(final_digest)
            )));
        }
        let replayed = episode.outcome();
        // an aborted episode's outcome comes from outside the world (planner faults)
        if end.outcome != Outcome::Aborted && replayed != Some(end.outcome) {
            return Err(ReplayError::Diverged(format!(
                "at the end: recorded outcome {}, re-simulated {:?}",
                end.outcome, replayed
            )));
        }
    }
    Ok(ReplayReport {
        recording: shown,
        scenario: loaded.scenario.name.clone(),
        seed: h.seed,
        ticks: rec.ticks.len() as u64,
        outcome: rec.end.as_ref().map(|e| e.outcome.to_string()),
        truncated: rec.truncated,
        final_digest: digest_hex(final_digest),
        violations: rec.violations.len(),
        events: rec.violations,
    })
}
