//! `rulesim run`: episodes of a scenario file or folder, with the LTL evaluators of a rule set,
//! optionally recorded.
//!
//! Default mode: a server (`rulesim serve`) and a planner process (`rulesim plan`) are spawned
//! from this binary on a fresh instance and the episodes go over iceoryx2. `--in-process`
//! runs the same runner (`rulesim-server`) with an in-process planner. `--planner mobil` (it
//! drives through the world model's raw controls), `--planner script:PATH` (a script that runs
//! out must abort the episode with its reason) and `--trace-csv` (the states live in the
//! server process) always run in-process. Both modes print the same JSON.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context, Result};
use rulesim_schemas::recording::SimParams;
use rulesim_schemas::wire::EpisodeRequest;
use rulesim_schemas::{ActionScript, EpisodeResult, Outcome, SourceText};
use rulesim_server::{Loaded, TRACE_HEADER, load_scenario, run_episode};
use rulesim_world::episode::{ConstantPlanner, IdmPlanner, MobilPlanner, ScriptPlanner};
use rulesim_world::{Planner, RuleBook};

use crate::control::{Pair, request_episode};
use crate::{MctsArgs, PlannerArg, PlannerKind, out};

/// Builds an in-process planner for an episode of `loaded` (a script is read and checked
/// here; MCTS needs the ego's goal and the rule set).
pub fn planner(
    arg: &PlannerArg,
    mcts: &MctsArgs,
    loaded: &Loaded,
    rules: Option<&Arc<RuleBook>>,
) -> Result<Box<dyn Planner>> {
    Ok(match arg {
        PlannerArg::Mcts => Box::new(mcts_planner(mcts, loaded, rules)?),
        PlannerArg::Builtin(PlannerKind::Idm) => Box::new(IdmPlanner),
        PlannerArg::Builtin(PlannerKind::Constant) => Box::new(ConstantPlanner),
        PlannerArg::Builtin(PlannerKind::Mobil) => Box::new(MobilPlanner::default()),
        PlannerArg::Script(path) => Box::new(script_planner(path)?),
    })
}

/// The scripted ego of an action script file.
pub fn script_planner(path: &Path) -> Result<ScriptPlanner> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read action script {}", path.display()))?;
    let script = ActionScript::parse(&SourceText::new(path.display().to_string(), text))?;
    Ok(ScriptPlanner::new(
        format!("script:{}", path.display()),
        script.actions,
    ))
}

/// The MCTS configuration of the command-line options.
pub fn mcts_config(mcts: &MctsArgs) -> Result<rulesim_mcts::MctsConfig> {
    let text = match &mcts.mcts_config {
        Some(p) => Some((
            p.display().to_string(),
            std::fs::read_to_string(p)
                .with_context(|| format!("cannot read MCTS config {}", p.display()))?,
        )),
        None => None,
    };
    let mut sets = mcts.sets.clone();
    if let Some(n) = mcts.iterations {
        sets.push(format!("iterations={n}"));
    }
    Ok(rulesim_mcts::MctsConfig::load(
        text.as_ref().map(|(n, t)| (n.as_str(), t.as_str())),
        &sets,
    )?)
}

/// The MCTS planner of the command-line options for an episode of `loaded`.
pub fn mcts_planner(
    mcts: &MctsArgs,
    loaded: &Loaded,
    rules: Option<&Arc<RuleBook>>,
) -> Result<rulesim_mcts::MctsPlanner> {
    let cfg = mcts_config(mcts)?;
    let goal = loaded.episode(0, SimParams::default())?.goal().clone();
    Ok(rulesim_mcts::MctsPlanner::new(
        cfg,
        mcts.variant,
        rules.cloned(),
        goal,
    )?)
}

/// The planner process's arguments, for planners that exist over the wire.
pub fn wire_args(arg: &PlannerArg, mcts: &MctsArgs) -> Result<Option<Vec<String>>> {
    Ok(match arg {
        PlannerArg::Builtin(PlannerKind::Idm) => Some(vec!["--planner".into(), "idm".into()]),
        PlannerArg::Builtin(PlannerKind::Constant) => {
            Some(vec!["--planner".into(), "constant".into()])
        }
        PlannerArg::Builtin(PlannerKind::Mobil) => None,
        // a script may run out, which a planner process cannot report over the wire
        PlannerArg::Script(_) => None,
        PlannerArg::Mcts => {
            mcts_config(mcts)?;
            let mut v = vec![
                "--planner".into(),
                "mcts".into(),
                "--variant".into(),
                mcts.variant.name().into(),
            ];
            if let Some(n) = mcts.iterations {
                v.extend(["--iterations".into(), n.to_string()]);
            }
            if let Some(c) = &mcts.mcts_config {
                let abs = std::path::absolute(c)
                    .with_context(|| format!("cannot resolve {}", c.display()))?;
                v.extend(["--config".into(), abs.display().to_string()]);
            }
            for s in &mcts.sets {
                v.extend(["--set".into(), s.clone()]);
            }
            Some(v)
        }
    })
}

/// How long `rulesim run` waits for one episode over IPC.
const EPISODE_TIMEOUT: Duration = Duration::from_secs(600);

/// The rule set choice of the command line, as loaded here and as sent to a server.
pub struct RulesChoice {
    /// The loaded rules (`None` with `--no-rules`).
    pub book: Option<Arc<RuleBook>>,
    /// `--rules FILE`, if given.
    pub path: Option<std::path::PathBuf>,
}

#[allow(clippy::too_many_arguments)]
pub fn command(
    scenario: &Path,
    seed: u64,
    kind: &PlannerArg,
    mcts: &MctsArgs,
    rules: RulesChoice,
    record: Option<&Path>,
    trace_csv: Option<&Path>,
    json: bool,
    in_process: bool,
) -> Result<()> {
    let wire = if in_process || trace_csv.is_some() {
        None
    } else {
        wire_args(kind, mcts)?
    };
    if scenario.is_dir() {
        if trace_csv.is_some() {
            anyhow::bail!(
                "--trace-csv writes one episode's states: give it a scenario file, not the folder {}",
                scenario.display()
            );
        }
        return command_dir(scenario, seed, kind, mcts, &rules, wire, record, json);
    }
    let _span = tracing::info_span!("run", scenario = %scenario.display(), seed).entered();
    let loaded = load_scenario(scenario)?;
    let result = match wire {
        Some(args) => {
            // the same checks as in-process before any process is spawned
            check_episode(&loaded, seed, &rules)?;
            let pair = Pair::spawn(&args)?;
            let r = request_episode(
                &pair.client,
                &request(scenario, seed, record, &rules)?,
                EPISODE_TIMEOUT,
            )?;
            pair.close()?;
            r
        }
        None => {
            let mut p = planner(kind, mcts, &loaded, rules.book.as_ref())?;
            let mut trace = trace_csv.map(|_| String::from(TRACE_HEADER));
            let r = run_episode(
                &loaded,
                seed,
                p.as_mut(),
                rules.book.as_ref(),
                record,
                trace.as_mut(),
            )?;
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

/// The checks the server will make, before any process is spawned.
fn check_episode(loaded: &Loaded, seed: u64, rules: &RulesChoice) -> Result<()> {
    let e = loaded.episode(seed, SimParams::default())?;
    if let Some(b) = &rules.book {
        e.with_rules(b.clone()).with_context(|| {
            format!(
                "rule set {} cannot be used on {}",
                b.source().name,
                loaded.scenario_src.name
            )
        })?;
    }
    Ok(())
}

fn request(
    scenario: &Path,
    seed: u64,
    record: Option<&Path>,
    rules: &RulesChoice,
) -> Result<EpisodeRequest> {
    let rules_path = match &rules.path {
        Some(p) => Some(
            std::path::absolute(p)
                .with_context(|| format!("cannot resolve {}", p.display()))?
                .display()
                .to_string(),
        ),
        None => None,
    };
    Ok(EpisodeRequest {
        scenario: scenario.display().to_string(),
        seed,
        ego: None,
        time_limit_s: None,
        step_timeout_ms: None,
        attach_timeout_ms: None,
        record: record.map(|p| p.display().to_string()),
        rules: rules_path,
        no_rules: rules.book.is_none(),
    })
}

/// Runs every `*.toml` scenario of a folder (sorted by file name); with `--record DIR` each
/// recording goes to `DIR/<scenario file stem>.rsrec`. Prints one result per scenario and,
/// without `--json`, a closing tally.
#[allow(clippy::too_many_arguments)]
fn command_dir(
    dir: &Path,
    seed: u64,
    kind: &PlannerArg,
    mcts: &MctsArgs,
    rules: &RulesChoice,
    wire: Option<Vec<String>>,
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
    let pair = wire.as_deref().map(Pair::spawn).transpose()?;
    let mut tally: BTreeMap<Outcome, usize> = Default::default();
    let mut others_collisions = 0;
    let mut violated: BTreeMap<String, usize> = BTreeMap::new();
    for f in &files {
        let _span = tracing::info_span!("run", scenario = %f.display(), seed).entered();
        let loaded = load_scenario(f)?;
        let rec = record.map(|d| {
            d.join(f.file_stem().unwrap_or_default())
                .with_extension("rsrec")
        });
        let r: EpisodeResult = match &pair {
            Some(pair) => {
                check_episode(&loaded, seed, rules)?;
                request_episode(
                    &pair.client,
                    &request(f, seed, rec.as_deref(), rules)?,
                    EPISODE_TIMEOUT,
                )?
            }
            None => {
                let mut p = planner(kind, mcts, &loaded, rules.book.as_ref())?;
                run_episode(
                    &loaded,
                    seed,
                    p.as_mut(),
                    rules.book.as_ref(),
                    rec.as_deref(),
                    None,
                )?
            }
        };
        *tally.entry(r.outcome).or_default() += 1;
        for (rule, n) in &r.violations {
            *violated.entry(rule.clone()).or_default() += usize::from(*n > 0);
        }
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
        let v: Vec<String> = violated
            .iter()
            .filter(|(_, n)| **n > 0)
            .map(|(r, n)| format!("{r} in {n}"))
            .collect();
        let rules_part = match (rules.book.is_some(), v.is_empty()) {
            (false, _) => String::new(),
            (true, true) => "; no rule violated".to_string(),
            (true, false) => format!("; rules violated: {}", v.join(", ")),
        };
        out(&format!(
            "{} scenarios: {}; {others_collisions} collisions among the other vehicles{rules_part}",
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
    if !r.violations.is_empty() {
        let v: Vec<String> = r
            .violations
            .iter()
            .map(|(rule, n)| format!("{rule} {n}"))
            .collect();
        s.push_str(&format!(", violations: {}", v.join(", ")));
    }
    if !r.evaluators.others_collisions.is_empty() {
        s.push_str(&format!(
            ", {} collisions among the others",
            r.evaluators.others_collisions.len()
        ));
    }
    if let Some(ms) = r.planning_ms_mean {
        s.push_str(&format!(", planning {ms:.1} ms/step"));
    }
    if let Some(p) = &r.recording {
        s.push_str(&format!(", recording {p}"));
    }
    s
}
