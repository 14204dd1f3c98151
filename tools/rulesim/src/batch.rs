//! `rulesim batch --grid FILE`: a grid of scenario sets x planner variants x iteration budgets x
//! seeds, run by W workers, each a server process with a planner process over iceoryx2.
//!
//! - Jobs are enumerated in a fixed order (set, scenario file, variant, iterations, seed) and
//!   named by a key; `--shard i/n` (or `--shards n` with the index from `JOB_COMPLETION_INDEX`,
//!   Kubernetes Indexed Jobs, or `SLURM_ARRAY_TASK_ID`, Slurm arrays) keeps the jobs whose
//!   index is `i` modulo `n`: the shards partition the grid exactly.
//! - Every finished episode is appended to `results*.csv` at once (flushed), so an interrupted
//!   batch loses nothing; a rerun skips the keys already there and appends the rest. The
//!   Parquet twin is rewritten from the CSV at the end of every run.
//! - A failed episode (a scenario that does not load, a planner that crashed or stalled: the
//!   server reports it as aborted, or the pair itself died) is a row with `status = failed`
//!   and the reason; the worker starts a fresh server/planner pair and goes on.
//! - Servers wait for actions with events, not spinning: a search takes milliseconds, and a
//!   spinning server would take a core from the planners.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use anyhow::{Context, Result, bail};
use rulesim_schemas::batch::{BatchRow, GridFile};
use rulesim_schemas::wire::EpisodeRequest;
use rulesim_schemas::{EpisodeResult, SourceText};

use crate::control::{Pair, request_episode};
use crate::rows::{CsvAppender, read_csv, write_parquet};

/// How long one episode may take over IPC before its row says so.
const EPISODE_TIMEOUT: Duration = Duration::from_secs(900);

/// One episode of the grid.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Job {
    /// Unique key (`set/stem/variant/iterations/seed`).
    pub key: String,
    /// The scenario set as written in the grid.
    pub set: String,
    /// The scenario file.
    pub file: PathBuf,
    /// The variant (an MCTS variant, or `idm` / `constant`).
    pub variant: String,
    /// Iterations per planning step.
    pub iterations: u32,
    /// Episode seed.
    pub seed: u64,
}

/// A slice of the grid: jobs whose index is `index` modulo `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 0-based.
    pub index: usize,
    /// At least 1.
    pub count: usize,
}

impl Shard {
    /// The whole grid.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parses `i/n`.
    pub fn parse(s: &str) -> Result<Shard> {
        let (i, n) = s
            .split_once('/')
            .with_context(|| format!("--shard '{s}': expected INDEX/COUNT, e.g. 0/4"))?;
        let index: usize = i
            .trim()
            .parse()
            .with_context(|| format!("--shard '{s}': '{i}' is not an index"))?;
        let count: usize = n
            .trim()
            .parse()
            .with_context(|| format!("--shard '{s}': '{n}' is not a count"))?;
        Shard::new(index, count).with_context(|| format!("--shard '{s}'"))
    }

    fn new(index: usize, count: usize) -> Result<Shard> {
        if count == 0 || index >= count {
            bail!("the shard index must be below the shard count (got {index}/{count})");
        }
        Ok(Shard { index, count })
    }

    /// `--shards n`: the index from the scheduler's environment.
    pub fn from_env(count: Option<usize>) -> Result<Shard> {
        let var = |k: &str| std::env::var(k).ok().filter(|v| !v.is_empty());
        let (name, index) = match (var("JOB_COMPLETION_INDEX"), var("SLURM_ARRAY_TASK_ID")) {
            (Some(i), _) => ("JOB_COMPLETION_INDEX", i),
            (None, Some(i)) => ("SLURM_ARRAY_TASK_ID", i),
            (None, None) => bail!(
                "--shards needs the shard index from JOB_COMPLETION_INDEX (Kubernetes Indexed Job) or SLURM_ARRAY_TASK_ID (Slurm array); neither is set (use --shard INDEX/COUNT)"
            ),
        };
        let index: usize = index
            .parse()
            .with_context(|| format!("{name}='{index}' is not an index"))?;
        let count = match count.or_else(|| var("SLURM_ARRAY_TASK_COUNT")?.parse().ok()) {
            Some(c) => c,
            None => bail!("--shards COUNT is needed with {name}"),
        };
        Shard::new(index, count)
    }

    /// The file name suffix of this shard's results.
    pub fn suffix(self) -> String {
        if self.count == 1 {
            String::new()
        } else {
            format!("-shard-{}-of-{}", self.index, self.count)
        }
    }
}

/// The jobs of a grid (paths relative to `base`, the grid file's folder), in the fixed order.
pub fn jobs(grid: &GridFile, base: &Path) -> Result<Vec<Job>> {
    for v in &grid.variants {
        if !matches!(v.as_str(), "idm" | "constant") {
            v.parse::<rulesim_mcts::Variant>()?;
        }
    }
    let mut out = Vec::new();
    for set in &grid.scenario_sets {
        let dir = base.join(set);
        let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
            .with_context(|| format!("scenario set {set}: cannot list {}", dir.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|e| e == "toml"))
            .collect();
        files.sort();
        if files.is_empty() {
            bail!(
                "scenario set {set}: {} holds no *.toml scenarios",
                dir.display()
            );
        }
        if let Some(n) = grid.limit {
            files.truncate(n);
        }
        for f in &files {
            let stem = f.file_stem().unwrap_or_default().to_string_lossy();
            for v in &grid.variants {
                for &it in &grid.iterations {
                    for &seed in &grid.seeds {
                        out.push(Job {
                            key: format!("{set}/{stem}/{v}/{it}/{seed}"),
                            set: set.clone(),
                            file: f.clone(),
                            variant: v.clone(),
                            iterations: it,
                            seed,
                        });
                    }
                }
            }
        }
    }
    Ok(out)
}

/// The jobs of one shard.
pub fn shard_jobs(all: Vec<Job>, shard: Shard) -> Vec<Job> {
    all.into_iter()
        .enumerate()
        .filter(|(i, _)| i % shard.count == shard.index)
        .map(|(_, j)| j)
        .collect()
}

/// What `rulesim batch` does.
pub struct BatchOptions {
    /// The grid file (for [`run`]).
    pub grid: PathBuf,
    /// Output folder.
    pub out: PathBuf,
    /// Parallel server/planner pairs.
    pub workers: usize,
    /// The slice of the grid to run.
    pub shard: Shard,
    /// Write a recording per episode under `out/recordings/`.
    pub record: bool,
    /// Testing aid: `--fault` for the planner process of the first pair.
    pub fault_first: Option<String>,
    /// Show a progress bar.
    pub progress: bool,
}

/// What a batch run did.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct BatchSummary {
    /// Jobs in this shard.
    pub jobs: usize,
    /// Jobs skipped because their row exists.
    pub skipped: usize,
    /// Rows written in this run.
    pub ran: usize,
    /// Of them, failed.
    pub failed: usize,
    /// The CSV file.
    pub csv: String,
    /// The Parquet file.
    pub parquet: String,
}

/// The planner process's arguments for a job (the same as `rulesim run` would pass).
fn planner_args(job: &Job) -> Result<Vec<String>> {
    use crate::{MctsArgs, PlannerArg, PlannerKind};
    let (arg, variant) = match job.variant.as_str() {
        "idm" => (
            PlannerArg::Builtin(PlannerKind::Idm),
            rulesim_mcts::Variant::Sa,
        ),
        "constant" => (
            PlannerArg::Builtin(PlannerKind::Constant),
            rulesim_mcts::Variant::Sa,
        ),
        v => (PlannerArg::Mcts, v.parse()?),
    };
    let mcts = MctsArgs {
        variant,
        iterations: Some(job.iterations),
        mcts_config: None,
        sets: Vec::new(),
    };
    crate::run::wire_args(&arg, &mcts)?
        .with_context(|| format!("planner '{}' cannot run as a planner process", job.variant))
}

fn row_of(job: &Job, r: Result<EpisodeResult>, rule_set: &str) -> BatchRow {
    let base = |status: &str, reason: String| BatchRow {
        key: job.key.clone(),
        scenario_set: job.set.clone(),
        scenario: job
            .file
            .file_stem()
            .unwrap_or_default()
            .to_string_lossy()
            .into_owned(),
        ego: 0,
        variant: job.variant.clone(),
        iterations: job.iterations,
        seed: job.seed,
        status: status.into(),
        outcome: String::new(),
        reason,
        collided: false,
        reached_goal: false,
        steps: 0,
        sim_time_s: 0.0,
        violations_zipper: 0,
        violations_safe_distance: 0,
        violations_collision: 0,
        violations_json: "{}".into(),
        planning_ms_mean: 0.0,
        planning_ms_max: 0.0,
        iterations_per_s: 0.0,
        final_digest: String::new(),
        recording: String::new(),
        rule_set: rule_set.into(),
        tool_version: env!("CARGO_PKG_VERSION").into(),
    };
    match r {
        Err(e) => base("failed", format!("{e:#}")),
        Ok(r) => {
            let aborted = r.outcome == rulesim_schemas::Outcome::Aborted;
            let mut row = base(
                if aborted { "failed" } else { "ok" },
                r.reason.clone().unwrap_or_default(),
            );
            let count = |k: &str| r.violations.get(k).copied().unwrap_or(0);
            row.ego = r.ego;
            row.outcome = r.outcome.to_string();
            row.collided = r.collided;
            row.reached_goal = r.reached_goal;
            row.steps = r.steps;
            row.sim_time_s = r.sim_time_s;
            row.violations_zipper = count("zipper");
            row.violations_safe_distance = count("safe_distance");
            row.violations_collision = count("collision");
            row.violations_json =
                serde_json::to_string(&r.violations).unwrap_or_else(|_| "{}".into());
            row.planning_ms_mean = r.planning_ms_mean.unwrap_or(0.0);
            row.planning_ms_max = r.planning_ms_max.unwrap_or(0.0);
            row.iterations_per_s = r.iterations_per_s.unwrap_or(0.0);
            row.final_digest = r.final_digest;
            row.recording = r.recording.unwrap_or_default();
            if let Some(rs) = r.rule_set {
                row.rule_set = rs;
            }
            row
        }
    }
}

/// Runs (or resumes) the batch of a grid file.
pub fn run(opts: &BatchOptions) -> Result<BatchSummary> {
    let _span = tracing::info_span!("batch", grid = %opts.grid.display()).entered();
    let text = std::fs::read_to_string(&opts.grid)
        .with_context(|| format!("cannot read grid {}", opts.grid.display()))?;
    let grid = GridFile::parse(&SourceText::new(opts.grid.display().to_string(), text))?;
    let base = opts.grid.parent().unwrap_or(Path::new(".")).to_path_buf();
    run_grid(&grid, &base, opts)
}

/// Runs (or resumes) a batch of a parsed grid whose paths are relative to `base`.
pub fn run_grid(grid: &GridFile, base: &Path, opts: &BatchOptions) -> Result<BatchSummary> {
    let rules = match &grid.rules {
        Some(r) => {
            let p = base.join(r);
            crate::rules::load(&p)?;
            Some(std::path::absolute(&p)?.display().to_string())
        }
        None => None,
    };
    let rule_set = match &rules {
        Some(p) => crate::rules::load(Path::new(p))?.name().to_string(),
        None => crate::rules::bundled()?.name().to_string(),
    };
    let all = shard_jobs(jobs(grid, base)?, opts.shard);
    std::fs::create_dir_all(&opts.out)
        .with_context(|| format!("cannot create {}", opts.out.display()))?;
    let csv = opts.out.join(format!("results{}.csv", opts.shard.suffix()));
    let parquet = csv.with_extension("parquet");
    let done: BTreeSet<String> = if csv.exists() {
        read_csv(&csv)?.into_iter().map(|r| r.key).collect()
    } else {
        BTreeSet::new()
    };
    let todo: Vec<Job> = all
        .iter()
        .filter(|j| !done.contains(&j.key))
        .cloned()
        .collect();
    let skipped = all.len() - todo.len();
    tracing::info!(jobs = all.len(), skipped, "batch starts");
    let appender = Arc::new(Mutex::new(CsvAppender::open(&csv)?));
    let queue = Arc::new(Mutex::new(
        todo.into_iter().collect::<std::collections::VecDeque<_>>(),
    ));
    let bar = if opts.progress {
        let b = indicatif::ProgressBar::new((all.len() - skipped) as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:40}] {pos}/{len} episodes, ETA {eta} {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        b
    } else {
        indicatif::ProgressBar::hidden()
    };
    let failed = Arc::new(Mutex::new(0usize));
    let ran = Arc::new(Mutex::new(0usize));
    let workers = opts.workers.max(1);
    std::thread::scope(|scope| -> Result<()> {
        let mut handles = Vec::new();
        for w in 0..workers {
            let queue = queue.clone();
            let appender = appender.clone();
            let bar = bar.clone();
            let failed = failed.clone();
            let ran = ran.clone();
            let rules = rules.clone();
            let rule_set = rule_set.clone();
            let out = opts.out.clone();
            let record = opts.record;
            let mut fault = if w == 0 {
                opts.fault_first.clone()
            } else {
                None
            };
            handles.push(scope.spawn(move || -> Result<()> {
                let _span = tracing::info_span!("worker", w).entered();
                let mut pair: Option<(Vec<String>, Pair)> = None;
                loop {
                    let Some(job) = queue
                        .lock()
                        .map_err(|_| anyhow::anyhow!("queue poisoned"))?
                        .pop_front()
                    else {
                        break;
                    };
                    let mut args = planner_args(&job)?;
                    if let Some(f) = fault.take() {
                        args.extend(["--fault".into(), f]);
                    }
                    if pair.as_ref().is_none_or(|(a, _)| *a != args) {
                        if let Some((_, p)) = pair.take() {
                            let _ = p.close();
                        }
                        pair = Some((args.clone(), Pair::spawn_with(&["--wait", "event"], &args)?));
                    }
                    let (_, p) = pair.as_ref().expect("spawned above");
                    let rec = record.then(|| {
                        out.join("recordings")
                            .join(job.key.replace('/', "__"))
                            .with_extension("rsrec")
                    });
                    let req = EpisodeRequest {
                        scenario: std::path::absolute(&job.file)?.display().to_string(),
                        seed: job.seed,
                        ego: None,
                        time_limit_s: None,
                        step_timeout_ms: Some(60_000),
                        attach_timeout_ms: Some(30_000),
                        record: rec
                            .as_ref()
                            .map(|p| std::path::absolute(p).map(|a| a.display().to_string()))
                            .transpose()?,
                        rules: rules.clone(),
                        no_rules: false,
                    };
                    if let Some(r) = &rec
                        && let Some(d) = r.parent()
                    {
                        std::fs::create_dir_all(d)
                            .with_context(|| format!("cannot create {}", d.display()))?;
                    }
                    let result = request_episode(&p.client, &req, EPISODE_TIMEOUT);
                    let row = row_of(&job, result, &rule_set);
                    let is_failed = row.status == "failed";
                    appender
                        .lock()
                        .map_err(|_| anyhow::anyhow!("results file lock poisoned"))?
                        .append(&row)?;
                    *ran.lock()
                        .map_err(|_| anyhow::anyhow!("counter poisoned"))? += 1;
                    if is_failed {
                        *failed
                            .lock()
                            .map_err(|_| anyhow::anyhow!("counter poisoned"))? += 1;
                        tracing::warn!(key = %job.key, reason = %row.reason, "episode failed");
                        // the planner may be dead or stuck: start afresh
                        if let Some((_, p)) = pair.take() {
                            let _ = p.close();
                        }
                    }
                    bar.set_message(format!("{} {}", row.variant, row.scenario));
                    bar.inc(1);
                }
                if let Some((_, p)) = pair.take() {
                    p.close()?;
                }
                Ok(())
            }));
        }
        for h in handles {
            h.join()
                .map_err(|_| anyhow::anyhow!("a batch worker panicked"))??;
        }
        Ok(())
    })?;
    bar.finish_and_clear();
    let rows = read_csv(&csv)?;
    write_parquet(&parquet, &rows)?;
    let failed = *failed
        .lock()
        .map_err(|_| anyhow::anyhow!("counter poisoned"))?;
    let ran = *ran
        .lock()
        .map_err(|_| anyhow::anyhow!("counter poisoned"))?;
    Ok(BatchSummary {
        jobs: all.len(),
        skipped,
        ran,
        failed,
        csv: csv.display().to_string(),
        parquet: parquet.display().to_string(),
    })
}

/// The default subset of `rulesim experiment`: this many scenarios of the bundled set, sized to
/// finish in about ten minutes on two cores (18 episodes each: six variants x three budgets).
pub const EXPERIMENT_SCENARIOS: usize = 30;

/// `rulesim experiment [--full]`: the paper's grid (six variants x 200, 500, 1000 iterations) on
/// the bundled scenario set (the first [`EXPERIMENT_SCENARIOS`] scenarios, or all with
/// `--full`), then the report and the viewer files of the episodes with violations, all under
/// `out`. Resumable like any batch.
pub fn experiment(full: bool, out: &Path, workers: usize, progress: bool) -> Result<()> {
    let _span = tracing::info_span!("experiment", full).entered();
    let set = if Path::new("scenarios/merge100").is_dir() {
        "scenarios/merge100"
    } else {
        "scenarios/hand"
    };
    let grid = GridFile {
        name: if full { "paper-full" } else { "paper-subset" }.into(),
        scenario_sets: vec![set.into()],
        variants: rulesim_mcts::Variant::ALL
            .iter()
            .map(|v| v.name().to_string())
            .collect(),
        iterations: vec![200, 500, 1000],
        seeds: vec![0],
        limit: (!full).then_some(EXPERIMENT_SCENARIOS),
        rules: None,
    };
    let opts = BatchOptions {
        grid: PathBuf::new(),
        out: out.to_path_buf(),
        workers,
        shard: Shard::ALL,
        record: true,
        fault_first: None,
        progress,
    };
    let summary = run_grid(&grid, Path::new("."), &opts)?;
    // viewer files for the episodes with violations, then the report (which links them)
    let rows = read_csv(Path::new(&summary.csv))?;
    let mut rendered = 0;
    for r in rows.iter().filter(|r| {
        !r.recording.is_empty()
            && (r.violations_zipper > 0 || r.violations_safe_distance > 0 || r.collided)
    }) {
        let html = Path::new(&r.recording).with_extension("html");
        if html.exists() {
            continue;
        }
        match crate::render::render_recording(Path::new(&r.recording), &html) {
            Ok(()) => rendered += 1,
            Err(e) => tracing::warn!(recording = %r.recording, "viewer file not written: {e:#}"),
        }
    }
    crate::report::command(&[PathBuf::from(&summary.csv)], Some(out))?;
    crate::out(&format!(
        "experiment: {} episodes ({} run now, {} failed, {} done before), {rendered} viewer files; results {} and {}, report {} and {}",
        summary.jobs,
        summary.ran,
        summary.failed,
        summary.skipped,
        summary.csv,
        summary.parquet,
        out.join("report.md").display(),
        out.join("report.svg").display(),
    ))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(sets: &[&str], limit: Option<usize>) -> GridFile {
        GridFile {
            name: "t".into(),
            scenario_sets: sets.iter().map(|s| s.to_string()).collect(),
            variants: vec!["sa".into(), "sa-lex-zip-sd".into()],
            iterations: vec![200, 1000],
            seeds: vec![0, 1, 2],
            limit,
            rules: None,
        }
    }

    fn root() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
    }

    #[test]
    fn jobs_are_ordered_unique_and_shards_partition_them() {
        let all = jobs(&grid(&["scenarios/hand"], Some(4)), &root()).unwrap();
        assert_eq!(all.len(), 4 * 2 * 2 * 3);
        let keys: BTreeSet<&str> = all.iter().map(|j| j.key.as_str()).collect();
        assert_eq!(keys.len(), all.len(), "keys are unique");
        for n in 1..=5 {
            let mut seen = Vec::new();
            for i in 0..n {
                seen.extend(shard_jobs(all.clone(), Shard::new(i, n).unwrap()));
            }
            seen.sort_by(|a, b| a.key.cmp(&b.key));
            let mut want = all.clone();
            want.sort_by(|a, b| a.key.cmp(&b.key));
            assert_eq!(seen, want, "{n} shards cover the grid exactly once");
        }
        assert_eq!(
            all[0].key, "scenarios/hand/hand_01_single_merge/sa/200/0",
            "{:?}",
            all[0]
        );
    }

    #[test]
    fn bad_grids_and_shards_are_explained() {
        let mut g = grid(&["scenarios/hand"], None);
        g.variants.push("sa-lexx".into());
        let e = jobs(&g, &root()).unwrap_err().to_string();
        assert!(e.contains("unknown variant 'sa-lexx'"), "{e}");
        let e = jobs(&grid(&["scenarios/nope"], None), &root())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("scenario set scenarios/nope: cannot list"),
            "{e}"
        );
        assert!(Shard::parse("2/2").is_err());
        assert!(Shard::parse("x/2").is_err());
        assert_eq!(Shard::parse("1/3").unwrap(), Shard { index: 1, count: 3 });
        assert_eq!(Shard::parse("1/3").unwrap().suffix(), "-shard-1-of-3");
    }
}
