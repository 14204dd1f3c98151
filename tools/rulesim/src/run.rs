//! `rulesim run`: episodes of a scenario file or folder, with the LTL evaluators of a rule set,
//! optionally recorded.
//!
//! Default mode: a server (`rulesim serve`) and a planner process (`rulesim plan`) are spawned
//! from this binary on a fresh instance and the episodes go over iceoryx2. `--in-process`
//! runs the same runner (`rulesim-server`) with an in-process planner. Every planner runs both
//! ways (a script that runs out gives up over the wire with its reason, as it aborts
//! in-process); `--trace-csv` (the states live in the server process) always runs in-process.
//! Both modes start from the same prepared episode and print the same JSON.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context, Result};
use rulesim_engine::{EpisodeSetup, TRACE_HEADER, prepare_episode, run_episode};
use rulesim_eval::{Pair, request_episode};
use rulesim_schemas::wire::EpisodeRequest;
use rulesim_schemas::{EpisodeResult, Outcome, PlannerSpec};
use rulesim_world::RuleBook;

use crate::out;
use crate::planner::PlannerArgs;
use crate::rule_args::EpisodeArgs;

/// The folder a spawned server may write this run's recordings in (created here, by the user's
/// own process): the recording's folder, or the working folder without one.
fn record_dir(dir: Option<&Path>) -> Result<PathBuf> {
    match dir.filter(|d| !d.as_os_str().is_empty()) {
        Some(d) => {
            std::fs::create_dir_all(d).with_context(|| format!("cannot create {}", d.display()))?;
            Ok(d.to_path_buf())
        }
        None => Ok(PathBuf::from(".")),
    }
}

/// `rulesim run`.
#[derive(clap::Args)]
pub struct Args {
    /// The scenario file, or a folder: then every `*.toml` in it runs in turn.
    #[arg(long)]
    scenario: PathBuf,
    /// Episode seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[command(flatten)]
    planner: PlannerArgs,
    /// The rule set of the evaluators and the behaviour defaults.
    #[command(flatten)]
    episode: EpisodeArgs,
    /// Write a recording here (a folder when --scenario is a folder).
    #[arg(long)]
    record: Option<PathBuf>,
    /// Write every vehicle's state at every tick as CSV here.
    #[arg(long)]
    trace_csv: Option<PathBuf>,
    /// Print the result as one JSON object.
    #[arg(long)]
    json: bool,
    /// Run the planner in this process instead of spawning a server and a planner process.
    #[arg(long)]
    in_process: bool,
}

/// How long `rulesim run` waits for one episode over IPC.
const EPISODE_TIMEOUT: Duration = Duration::from_secs(600);

/// What every episode of one `rulesim run` shares.
struct Runner {
    seed: u64,
    planner: PlannerSpec,
    /// The loaded rules (`None` with `--no-rules`).
    rules: Option<Arc<RuleBook>>,
    /// `--rules FILE` made absolute, for the server.
    rules_path: Option<String>,
    /// `--behavior TABLE`.
    behavior: Option<String>,
    /// The server/planner pair (`None`: in-process).
    pair: Option<Pair>,
}

pub fn command(a: Args) -> Result<()> {
    let planner = a.planner.spec()?;
    let rules = a.episode.rules.book()?;
    let rules_path = a.episode.rules.server_path()?;
    let over_wire = !a.in_process && a.trace_csv.is_none();
    if a.scenario.is_dir() && a.trace_csv.is_some() {
        anyhow::bail!(
            "--trace-csv writes one episode's states: give it a scenario file, not the folder {}",
            a.scenario.display()
        );
    }
    let mut runner = Runner {
        seed: a.seed,
        planner,
        rules,
        rules_path,
        behavior: a.episode.behavior.clone(),
        pair: None,
    };
    // the planner process would refuse these; say so before anything is spawned (the
    // variants are checked against the rule set in both modes, before any episode)
    rulesim_planners::check(&runner.planner, runner.rules.as_deref())?;
    if a.scenario.is_dir() {
        return runner.folder(&a.scenario, a.record.as_deref(), a.json, over_wire);
    }
    let _span =
        tracing::info_span!("run", scenario = %a.scenario.display(), seed = a.seed).entered();
    let result = if over_wire {
        // the same checks as in-process before any process is spawned
        let setup = runner.setup(&a.scenario);
        prepare_episode(&setup)?;
        let dir = record_dir(a.record.as_deref().and_then(Path::parent))?;
        runner.start_pair(&dir)?;
        let r = runner.over_wire(&a.scenario, a.record.as_deref());
        runner.close()?;
        r?
    } else {
        let mut trace = a.trace_csv.as_ref().map(|_| String::from(TRACE_HEADER));
        let r = runner.in_process(&a.scenario, a.record.as_deref(), trace.as_mut())?;
        if let (Some(path), Some(csv)) = (&a.trace_csv, trace) {
            std::fs::write(path, csv)
                .with_context(|| format!("cannot write {}", path.display()))?;
        }
        r
    };
    out(&if a.json {
        serde_json::to_string(&result)?
    } else {
        summary(&result)
    })
}

impl Runner {
    fn setup<'a>(&'a self, scenario: &'a Path) -> EpisodeSetup<'a> {
        EpisodeSetup {
            scenario,
            seed: self.seed,
            ego: None,
            time_limit_s: None,
            behavior: self.behavior.as_deref(),
            rules: self.rules.clone(),
        }
    }

    /// Spawns the server and planner; the server may write recordings in `data_dir` (where
    /// this run's `--record` points). They wait with events (polling briefly first), so a
    /// searching planner has the cores to itself while the server waits.
    fn start_pair(&mut self, data_dir: &Path) -> Result<()> {
        let exe = std::env::current_exe().context("cannot locate the rulesim binary")?;
        let dir = data_dir.display().to_string();
        self.pair = Some(Pair::spawn(
            &exe,
            &["--wait", "event", "--data-dir", &dir],
            &rulesim_planners::plan_args(&self.planner)?,
        )?);
        Ok(())
    }

    fn close(&mut self) -> Result<()> {
        if let Some(p) = self.pair.take() {
            p.close()?;
        }
        Ok(())
    }

    /// One episode in this process.
    fn in_process(
        &self,
        scenario: &Path,
        record: Option<&Path>,
        trace: Option<&mut String>,
    ) -> Result<EpisodeResult> {
        let prepared = prepare_episode(&self.setup(scenario))?;
        let mut p =
            rulesim_planners::policy(&self.planner, prepared.rules.clone(), &prepared.goal)?;
        Ok(run_episode(&prepared, p.as_mut(), record, trace)?)
    }

    /// One episode on the server of the pair.
    fn over_wire(&self, scenario: &Path, record: Option<&Path>) -> Result<EpisodeResult> {
        let pair = self.pair.as_ref().context("no server was started")?;
        let req = EpisodeRequest {
            scenario: scenario.display().to_string(),
            seed: self.seed,
            ego: None,
            time_limit_s: None,
            step_timeout_ms: None,
            attach_timeout_ms: None,
            record: record.map(|p| p.display().to_string()),
            rules: self.rules_path.clone(),
            no_rules: self.rules.is_none(),
            behavior: self.behavior.clone(),
        };
        Ok(request_episode(&pair.client, &req, EPISODE_TIMEOUT)?)
    }

    /// Runs every `*.toml` scenario of a folder (sorted by file name); with `--record DIR` each
    /// recording goes to `DIR/<scenario file stem>.rsrec`. Prints one result per scenario and,
    /// without `--json`, a closing tally.
    fn folder(&mut self, dir: &Path, record: Option<&Path>, json: bool, wire: bool) -> Result<()> {
        let files = rulesim_eval::scenario_files(dir)?;
        if wire {
            self.start_pair(&record_dir(record)?)?;
        }
        let mut tally = Tally::default();
        for f in &files {
            let _span =
                tracing::info_span!("run", scenario = %f.display(), seed = self.seed).entered();
            let rec = record.map(|d| {
                d.join(f.file_stem().unwrap_or_default())
                    .with_extension("rsrec")
            });
            let r = if wire {
                prepare_episode(&self.setup(f))?;
                self.over_wire(f, rec.as_deref())?
            } else {
                self.in_process(f, rec.as_deref(), None)?
            };
            tally.add(&r);
            out(&if json {
                serde_json::to_string(&r)?
            } else {
                summary(&r)
            })?;
        }
        self.close()?;
        if !json {
            out(&tally.line(files.len(), self.rules.is_some()))?;
        }
        Ok(())
    }
}

/// The closing line of a folder run.
#[derive(Default)]
struct Tally {
    outcomes: BTreeMap<Outcome, usize>,
    others_collisions: usize,
    /// Episodes with at least one violation, per rule.
    violated: BTreeMap<String, usize>,
}

impl Tally {
    fn add(&mut self, r: &EpisodeResult) {
        *self.outcomes.entry(r.outcome).or_default() += 1;
        for (rule, n) in &r.violations {
            *self.violated.entry(rule.clone()).or_default() += usize::from(*n > 0);
        }
        self.others_collisions += r.evaluators.others_collisions.len();
    }

    fn line(&self, scenarios: usize, with_rules: bool) -> String {
        let parts: Vec<String> = self
            .outcomes
            .iter()
            .map(|(o, n)| format!("{n} {o}"))
            .collect();
        let v: Vec<String> = self
            .violated
            .iter()
            .filter(|(_, n)| **n > 0)
            .map(|(r, n)| format!("{r} in {n}"))
            .collect();
        let rules_part = match (with_rules, v.is_empty()) {
            (false, _) => String::new(),
            (true, true) => "; no rule violated".to_string(),
            (true, false) => format!("; rules violated: {}", v.join(", ")),
        };
        format!(
            "{scenarios} scenarios: {}; {} collisions among the other vehicles{rules_part}",
            parts.join(", "),
            self.others_collisions
        )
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
