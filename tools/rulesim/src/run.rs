//! `rulesim run`: one episode in-process, optionally recorded.

use std::path::Path;

use anyhow::{Context, Result};
use rulesim_schemas::recording::{EndRecord, Frame, RecordingHeader, SimParams, TickRecord};
use rulesim_schemas::result::digest_hex;
use rulesim_schemas::{EpisodeResult, Outcome};
use rulesim_world::episode::{ConstantPlanner, IdmPlanner, MobilPlanner};
use rulesim_world::{Episode, Planner, World};

use crate::load::{Loaded, load_scenario};
use crate::record::RecordingWriter;
use crate::{PlannerKind, out};

/// Builds an in-process planner.
pub fn planner(kind: PlannerKind) -> Box<dyn Planner> {
    match kind {
        PlannerKind::Idm => Box::new(IdmPlanner),
        PlannerKind::Constant => Box::new(ConstantPlanner),
        PlannerKind::Mobil => Box::new(MobilPlanner::default()),
    }
}

pub fn command(
    scenario: &Path,
    seed: u64,
    kind: PlannerKind,
    record: Option<&Path>,
    trace_csv: Option<&Path>,
    json: bool,
) -> Result<()> {
    if scenario.is_dir() {
        if trace_csv.is_some() {
            anyhow::bail!(
                "--trace-csv writes one episode's states: give it a scenario file, not the folder {}",
                scenario.display()
            );
        }
        return command_dir(scenario, seed, kind, record, json);
    }
    let _span = tracing::info_span!("run", scenario = %scenario.display(), seed).entered();
    let loaded = load_scenario(scenario)?;
    let mut p = planner(kind);
    let mut trace = trace_csv.map(|_| String::from(TRACE_HEADER));
    let result = run_episode(&loaded, seed, p.as_mut(), record, trace.as_mut())?;
    if let (Some(path), Some(csv)) = (trace_csv, trace) {
        std::fs::write(path, csv).with_context(|| format!("cannot write {}", path.display()))?;
    }
    if json {
        out(&serde_json::to_string(&result)?)?;
    } else {
        out(&summary(&result))?;
    }
    Ok(())
}

/// Runs every `*.toml` scenario of a folder (sorted by file name); with `--record DIR` each
/// recording goes to `DIR/<scenario file stem>.rsrec`. Prints one result per scenario and,
/// without `--json`, a closing tally.
fn command_dir(
    dir: &Path,
    seed: u64,
    kind: PlannerKind,
    record: Option<&Path>,
    json: bool,
) -> Result<()> {
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .with_context(|| format!("cannot list {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    if files.is_empty() {
        anyhow::bail!("{} holds no *.toml scenario files", dir.display());
    }
    let mut tally: std::collections::BTreeMap<Outcome, usize> = Default::default();
    let mut others_collisions = 0;
    for f in &files {
        let _span = tracing::info_span!("run", scenario = %f.display(), seed).entered();
        let loaded = load_scenario(f)?;
        let rec = record.map(|d| {
            d.join(f.file_stem().unwrap_or_default())
                .with_extension("rsrec")
        });
        let mut p = planner(kind);
        let r = run_episode(&loaded, seed, p.as_mut(), rec.as_deref(), None)?;
        *tally.entry(r.outcome).or_default() += 1;
        others_collisions += r.evaluators.others_collisions.len();
        out(&if json {
            serde_json::to_string(&r)?
        } else {
            summary(&r)
        })?;
    }
    if !json {
        let parts: Vec<String> = tally.iter().map(|(o, n)| format!("{n} {o}")).collect();
        out(&format!(
            "{} scenarios: {}; {others_collisions} collisions among the other vehicles",
            files.len(),
            parts.join(", ")
        ))?;
    }
    Ok(())
}

/// Runs one episode, writing the recording frame by frame when asked.
pub fn run_episode(
    loaded: &Loaded,
    seed: u64,
    planner: &mut dyn Planner,
    record: Option<&Path>,
    mut trace: Option<&mut String>,
) -> Result<EpisodeResult> {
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
        return Err(
            e.context("the recording could not be written; the episode result is not reported")
        );
    }
    let result = result_of(loaded, &episode, &planner.name(), record);
    if let Some(mut w) = writer {
        w.write(&Frame::End(EndRecord {
            outcome: result.outcome,
            reason: result.reason.clone(),
            steps: result.steps,
            final_digest: episode.world().digest(),
        }))?;
        w.finish().context("closing the recording")?;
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

/// One human line.
pub fn summary(r: &EpisodeResult) -> String {
    let mut s = format!(
        "{} (ego {}, seed {}, planner {}): {} after {} steps ({:.1} s), digest {}",
        r.scenario, r.ego, r.seed, r.planner, r.outcome, r.steps, r.sim_time_s, r.final_digest
    );
    if let Some(reason) = &r.reason {
        s.push_str(&format!(", reason: {reason}"));
    }
    if !r.evaluators.others_collisions.is_empty() {
        s.push_str(&format!(
            ", {} collisions among the others",
            r.evaluators.others_collisions.len()
        ));
    }
    if let Some(p) = &r.recording {
        s.push_str(&format!(", recording {p}"));
    }
    s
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
