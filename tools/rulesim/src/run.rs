//! `rulesim run`: episodes of a scenario file or folder, optionally recorded.
//!
//! Default mode: a server (`rulesim serve`) and a planner process (`rulesim plan`) are spawned
//! from this binary on a fresh instance and the episodes go over iceoryx2. `--in-process`
//! runs the same runner (`rulesim-server`) with an in-process planner. `--planner mobil` (it
//! drives through the world model) and `--trace-csv` (the states live in the server process)
//! always run in-process. Both modes print the same JSON.

use std::path::Path;
use std::time::Duration;

use anyhow::{Context, Result};
use rulesim_schemas::recording::SimParams;
use rulesim_schemas::wire::EpisodeRequest;
use rulesim_schemas::{EpisodeResult, Outcome};
use rulesim_server::{TRACE_HEADER, load_scenario, run_episode};
use rulesim_world::Planner;
use rulesim_world::episode::{ConstantPlanner, IdmPlanner, MobilPlanner};

use crate::control::{Pair, request_episode};
use crate::{PlannerKind, out};

/// Builds an in-process planner.
pub fn planner(kind: PlannerKind) -> Box<dyn Planner> {
    match kind {
        PlannerKind::Idm => Box::new(IdmPlanner),
        PlannerKind::Constant => Box::new(ConstantPlanner),
        PlannerKind::Mobil => Box::new(MobilPlanner::default()),
    }
}

/// The planner process's `--planner` value, for planners that exist over the wire.
fn wire_planner(kind: PlannerKind) -> Option<&'static str> {
    match kind {
        PlannerKind::Idm => Some("idm"),
        PlannerKind::Constant => Some("constant"),
        PlannerKind::Mobil => None,
    }
}

/// How long `rulesim run` waits for one episode over IPC.
const EPISODE_TIMEOUT: Duration = Duration::from_secs(300);

#[allow(clippy::too_many_arguments)]
pub fn command(
    scenario: &Path,
    seed: u64,
    kind: PlannerKind,
    record: Option<&Path>,
    trace_csv: Option<&Path>,
    json: bool,
    in_process: bool,
) -> Result<()> {
    let wire = wire_planner(kind).filter(|_| !in_process && trace_csv.is_none());
    if scenario.is_dir() {
        if trace_csv.is_some() {
            anyhow::bail!(
                "--trace-csv writes one episode's states: give it a scenario file, not the folder {}",
                scenario.display()
            );
        }
        return command_dir(scenario, seed, kind, wire, record, json);
    }
    let _span = tracing::info_span!("run", scenario = %scenario.display(), seed).entered();
    let loaded = load_scenario(scenario)?;
    let result = match wire {
        Some(name) => {
            // the same checks as in-process before any process is spawned
            loaded.episode(seed, SimParams::default())?;
            let pair = Pair::spawn(name)?;
            let r = request_episode(
                &pair.client,
                &request(scenario, seed, record),
                EPISODE_TIMEOUT,
            )?;
            pair.close()?;
            r
        }
        None => {
            let mut p = planner(kind);
            let mut trace = trace_csv.map(|_| String::from(TRACE_HEADER));
            let r = run_episode(&loaded, seed, p.as_mut(), record, trace.as_mut())?;
            if let (Some(path), Some(csv)) = (trace_csv, trace) {
                std::fs::write(path, csv)
                    .with_context(|| format!("cannot write {}", path.display()))?;
            }
            r
        }
    };
    if json {
        out(&serde_json::to_string(&result)?)?;
    } else {
        out(&summary(&result))?;
    }
    Ok(())
}

fn request(scenario: &Path, seed: u64, record: Option<&Path>) -> EpisodeRequest {
    EpisodeRequest {
        scenario: scenario.display().to_string(),
        seed,
        ego: None,
        time_limit_s: None,
        step_timeout_ms: None,
        attach_timeout_ms: None,
        record: record.map(|p| p.display().to_string()),
    }
}

/// Runs every `*.toml` scenario of a folder (sorted by file name); with `--record DIR` each
/// recording goes to `DIR/<scenario file stem>.rsrec`. Prints one result per scenario and,
/// without `--json`, a closing tally.
fn command_dir(
    dir: &Path,
    seed: u64,
    kind: PlannerKind,
    wire: Option<&str>,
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
    let pair = wire.map(Pair::spawn).transpose()?;
    let mut tally: std::collections::BTreeMap<Outcome, usize> = Default::default();
    let mut others_collisions = 0;
    for f in &files {
        let _span = tracing::info_span!("run", scenario = %f.display(), seed).entered();
        let loaded = load_scenario(f)?;
        let rec = record.map(|d| {
            d.join(f.file_stem().unwrap_or_default())
                .with_extension("rsrec")
        });
        let r: EpisodeResult = match &pair {
            Some(pair) => {
                loaded.episode(seed, SimParams::default())?;
                request_episode(
                    &pair.client,
                    &request(f, seed, rec.as_deref()),
                    EPISODE_TIMEOUT,
                )?
            }
            None => {
                let mut p = planner(kind);
                run_episode(&loaded, seed, p.as_mut(), rec.as_deref(), None)?
            }
        };
        *tally.entry(r.outcome).or_default() += 1;
        others_collisions += r.evaluators.others_collisions.len();
        out(&if json {
            serde_json::to_string(&r)?
        } else {
            summary(&r)
        })?;
    }
    if let Some(pair) = pair {
        pair.close()?;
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
