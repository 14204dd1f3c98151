//! `rulesim replay`: re-simulates a recording without any planner and checks every digest.

use std::path::Path;

use anyhow::{Context, Result, bail};
use rulesim_schemas::recording::Recording;
use rulesim_schemas::result::digest_hex;
use rulesim_schemas::{ScenarioFile, SourceText};
use rulesim_server::load_texts;

use crate::out;

/// What a successful replay found.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ReplayReport {
    pub recording: String,
    pub scenario: String,
    pub seed: u64,
    pub ticks: u64,
    pub outcome: Option<String>,
    pub truncated: bool,
    pub final_digest: String,
    /// Violations re-found by the LTL evaluators (all equal to the recorded ones).
    pub violations: usize,
    /// The violation timeline itself (equal to the recorded one; not printed).
    #[serde(skip)]
    pub events: Vec<rulesim_schemas::ViolationEvent>,
}

pub fn command(path: &Path, json: bool, render: Option<&Path>, frame: Option<u64>) -> Result<()> {
    let _span = tracing::info_span!("replay", path = %path.display()).entered();
    let report = match render {
        Some(out) => crate::render::render_recording_at(path, out, frame)?,
        None => replay(path)?,
    };
    if json {
        out(&serde_json::to_string(&report)?)?;
    } else {
        out(&format!(
            "{}: {} ticks and {} rule violations reproduced{}{}, final digest {}",
            report.recording,
            report.ticks,
            report.violations,
            report
                .outcome
                .as_deref()
                .map(|o| format!(", outcome {o}"))
                .unwrap_or_default(),
            if report.truncated {
                " (recording truncated)"
            } else {
                ""
            },
            report.final_digest
        ))?;
        if let Some(file) = render {
            out(&format!("rendered to {}", file.display()))?;
        }
    }
    Ok(())
}

/// Replays a recording file.
pub fn replay(path: &Path) -> Result<ReplayReport> {
    replay_observed(path, |_| {})
}

/// Replays a recording file like [`replay`], showing the re-simulated episode to `on_state`
/// at its initial state and after every step (each state digest-checked before it is shown).
pub fn replay_observed(
    path: &Path,
    mut on_state: impl FnMut(&rulesim_world::Episode),
) -> Result<ReplayReport> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    let rec = Recording::decode(&bytes)
        .with_context(|| format!("{} is not a readable recording", path.display()))?;
    let h = &rec.header;
    let scenario_src = SourceText::new(
        format!("{} (in {})", h.scenario_path, path.display()),
        h.scenario_text.clone(),
    );
    let map_src = SourceText::new(
        format!("{} (in {})", h.map_path, path.display()),
        h.map_text.clone(),
    );
    let scenario = ScenarioFile::parse(&scenario_src)?;
    let loaded = load_texts(scenario_src, map_src, scenario)?;
    let mut episode = loaded.episode(h.seed, h.params)?;
    if let Some(r) = &h.rules {
        let src = SourceText::new(
            format!("{} (in {})", r.path, path.display()),
            r.text.clone(),
        );
        let book = rulesim_world::RuleBook::load(&src)?;
        episode = episode.with_rules(std::sync::Arc::new(book))?;
    }
    let initial = episode.world().digest();
    if initial != h.initial_digest {
        bail!(
            "replay diverged at tick 0 (initial state): recorded digest {}, re-simulated {}",
            digest_hex(h.initial_digest),
            digest_hex(initial)
        );
    }
    on_state(&episode);
    for t in &rec.ticks {
        if t.tick != episode.world().tick() {
            bail!(
                "recording is out of order: expected tick {}, found tick {}",
                episode.world().tick(),
                t.tick
            );
        }
        let report = episode.step(&t.action).with_context(|| {
            format!(
                "replay failed at tick {}: the recorded action {} was refused",
                t.tick, t.action
            )
        })?;
        if report.digest != t.digest {
            bail!(
                "replay diverged at tick {} (action {}): recorded digest {}, re-simulated {}",
                t.tick,
                t.action,
                digest_hex(t.digest),
                digest_hex(report.digest)
            );
        }
        on_state(&episode);
    }
    let final_digest = episode.world().digest();
    if let Some(end) = &rec.end
        && end.outcome == rulesim_schemas::Outcome::Aborted
    {
        // the abort came from outside the world; end the re-simulation the same way so the
        // evaluators make their final transits
        episode.abort(end.reason.clone().unwrap_or_default());
    }
    let replayed_violations = episode.ltl().map(|l| l.events()).unwrap_or_default();
    if let Some(i) = (0..replayed_violations.len().max(rec.violations.len()))
        .find(|&i| replayed_violations.get(i) != rec.violations.get(i))
    {
        let show = |e: Option<&rulesim_schemas::ViolationEvent>| match e {
            Some(e) => format!(
                "{} at tick {} (agents {:?}{})",
                e.rule,
                e.tick,
                e.agents,
                if e.at_end { ", final transit" } else { "" }
            ),
            None => "nothing".to_string(),
        };
        bail!(
            "replay diverged in rule violation {}: recorded {}, re-evaluated {}",
            i + 1,
            show(rec.violations.get(i)),
            show(replayed_violations.get(i))
        );
    }
    if let Some(end) = &rec.end {
        if end.final_digest != final_digest {
            bail!(
                "replay diverged at the end: recorded final digest {}, re-simulated {}",
                digest_hex(end.final_digest),
                digest_hex(final_digest)
            );
        }
        let replayed = episode.outcome();
        // an aborted episode's outcome comes from outside the world (planner faults)
        if end.outcome != rulesim_schemas::Outcome::Aborted && replayed != Some(end.outcome) {
            bail!(
                "replay diverged at the end: recorded outcome {}, re-simulated {:?}",
                end.outcome,
                replayed
            );
        }
    }
    Ok(ReplayReport {
        recording: path.display().to_string(),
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
