//! Running a batch grid: W workers, each with a server/planner process pair ([`pair`]) over
//! iceoryx2, taking jobs from one shared counter and handing their rows to the caller's thread,
//! which appends them to the results file.
//!
//! - Every finished episode is appended to `results*.csv` at once (flushed), so an interrupted
//!   batch loses nothing; a rerun skips the keys already there and appends the rest. The
//!   Parquet twin is rewritten from the CSV at the end of every run.
//! - The rows' columns are those of the grid's rule set ([`RowLayout`]: every rule its own
//!   `violations_<rule>` and `first_violation_tick_<rule>`, in the rule set's order). A rerun
//!   resumes a file with the same rules (in its own column order); a file of result-row
//!   version 1 is rewritten in today's version first; other rules are refused
//!   ([`BatchError::RulesDiffer`]).
//! - A failed episode (a scenario that does not load, a planner that crashed or stalled: the
//!   server reports it as aborted, or the pair itself died) is a row with `status = failed`
//!   and the reason; the worker starts a fresh server/planner pair and goes on.
//! - Servers wait for actions with events, not spinning: a search takes milliseconds, and a
//!   spinning server would take a core from the planners.
//! - Jobs run dearest first ([`job_work`]: an MCTS episode costs about its search budget), in
//!   a fixed mixed order among jobs of equal work (a hash of the key): the rate measured early
//!   covers every scenario and variant, so the ETA from it holds, and the cheap jobs fill the
//!   end while the other workers finish. What a row holds does not depend on the order.
// process management and request timeouts need the clock
#![allow(clippy::disallowed_types, clippy::disallowed_methods)]

pub mod pair;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::Duration;

use rulesim_engine::RulesLoadError;
use rulesim_schemas::batch::{
    BatchRow, GridFile, LayoutError, ROW_VERSION, RowLayout, RuleViolations,
};
use rulesim_schemas::wire::EpisodeRequest;
use rulesim_schemas::{EpisodeResult, FormatError, Outcome, PlannerSpecError, SourceText};

use crate::grid::{GridError, Job, Shard, grid_variants, jobs, shard_jobs};
use crate::rows::{CsvAppender, RowsError, read_csv_file, rewrite_csv, write_parquet};
use pair::{Pair, PairError, RequestError, request_episode};

/// How long one episode may take over IPC before its row says so.
const EPISODE_TIMEOUT: Duration = Duration::from_secs(900);

/// What a batch run needs besides its grid.
#[derive(Debug, Clone)]
pub struct BatchOptions {
    /// The rulesim binary, started as `serve` and `plan` for every pair.
    pub exe: PathBuf,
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
    /// Search threads of every MCTS planner process (`--threads N`; 1: the single tree,
    /// nothing added). The results depend on it, and a job's key does not include it: the
    /// number is kept beside the results (`results*.settings.json`) and a batch resumed with
    /// another number is refused ([`BatchError::ThreadsDiffer`]).
    pub planner_threads: u32,
    /// MCTS parameter overrides (`key=value`, as `rulesim run --set`) for every MCTS planner
    /// process, in order, after the grid's own (`planner_set` in the grid file,
    /// [`planner_sets`]); checked by the caller (this crate does not read MCTS configs). The
    /// whole list is kept in the settings file like the thread count: a resume with others is
    /// refused ([`BatchError::SetsDiffer`]).
    pub planner_sets: Vec<String>,
    /// Variants files added to the bundled variants and the grid's `variants_file` (the
    /// command line's `--variants`); every MCTS planner process gets them too.
    pub variants: Vec<PathBuf>,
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

/// Told about the rows of a batch as they are written (a progress bar, say).
pub trait Progress {
    /// The run starts with this many jobs to do, of this much work in all ([`job_work`]).
    fn start(&self, todo: u64, work: f64);
    /// A row was written; its job had this much work.
    fn row(&self, row: &BatchRow, work: f64);
    /// The run is over.
    fn finish(&self);
}

/// No progress display.
pub struct Quiet;

impl Progress for Quiet {
    fn start(&self, _: u64, _: f64) {}
    fn row(&self, _: &BatchRow, _: f64) {}
    fn finish(&self) {}
}

/// Why a batch could not run (a failed episode is not an error: it is a row).
#[derive(Debug, thiserror::Error)]
pub enum BatchError {
    /// The grid file cannot be read.
    #[error("cannot read grid {path}: {cause}")]
    ReadGrid {
        /// The file.
        path: String,
        /// The I/O error.
        cause: std::io::Error,
    },
    /// The grid file is not a valid grid.
    #[error(transparent)]
    GridFormat(#[from] FormatError),
    /// The grid's jobs cannot be named.
    #[error(transparent)]
    Grid(#[from] GridError),
    /// The grid's rule set does not load.
    #[error(transparent)]
    Rules(#[from] RulesLoadError),
    /// A file or folder of the batch.
    #[error("{what}: {cause}")]
    Io {
        /// What was attempted, e.g. "cannot create results/batch".
        what: String,
        /// The I/O error.
        cause: std::io::Error,
    },
    /// The results files.
    #[error(transparent)]
    Rows(#[from] RowsError),
    /// A server/planner pair could not be started or stopped.
    #[error(transparent)]
    Pair(#[from] PairError),
    /// A job's planner cannot run as a planner process.
    #[error(transparent)]
    Planner(#[from] PlannerSpecError),
    /// A worker thread panicked.
    #[error("a batch worker panicked")]
    Panicked,
    /// The results to resume were made with another number of search threads (the actions,
    /// and so the rows, depend on it).
    #[error(
        "{csv} holds results made with {recorded} search thread(s) per planner, this run asks for {requested}: rerun with --threads {recorded} to resume them, or choose another --out"
    )]
    ThreadsDiffer {
        /// The results file.
        csv: String,
        /// The threads its rows were made with (1 when no settings file is there: results
        /// from before the option).
        recorded: u32,
        /// The threads of this run.
        requested: u32,
    },
    /// The results to resume were made with other MCTS parameter overrides.
    #[error(
        "{csv} holds results made with the MCTS settings [{recorded}], this run asks for [{requested}]: rerun with the same --set options and grid planner_set to resume them, or choose another --out"
    )]
    SetsDiffer {
        /// The results file.
        csv: String,
        /// Its rows' overrides, comma-separated (empty: the defaults).
        recorded: String,
        /// This run's.
        requested: String,
    },
    /// The results to resume were made with another rule set.
    #[error(
        "{csv} holds results of the rules [{recorded}], this grid's rule set has [{requested}]: resume them with their rule set, or choose another --out"
    )]
    RulesDiffer {
        /// The results file.
        csv: String,
        /// Its rows' rules, comma-separated.
        recorded: String,
        /// The grid's.
        requested: String,
    },
    /// The grid's rule set names a rule twice (a rule set file refuses that itself).
    #[error(transparent)]
    Layout(#[from] LayoutError),
    /// The results to resume were made with other variants files.
    #[error(
        "{csv} holds results made with the variants files [{recorded}], this run has [{requested}]: rerun with the same grid variants_file and --variants to resume them, or choose another --out"
    )]
    VariantsDiffer {
        /// The results file.
        csv: String,
        /// Its rows' variants files, comma-separated.
        recorded: String,
        /// This run's.
        requested: String,
    },
    /// The settings file beside the results does not parse.
    #[error("{path}: {message}: delete it only together with the results it describes")]
    Settings {
        /// The file.
        path: String,
        /// What is wrong.
        message: String,
    },
}

/// What the rows of a results file depend on besides their keys, kept beside it.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct BatchSettings {
    /// Search threads per MCTS planner process.
    planner_threads: u32,
    /// MCTS parameter overrides (absent in files from before the option: none).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    planner_sets: Vec<String>,
    /// The variants files added to the bundled variants (the grid's `variants_file`, then the
    /// command line's `--variants`), absolute; absent: none, or a file from before the record.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    variants_files: Vec<String>,
}

/// The planner settings recorded beside a results file (`results*.csv` or `.parquet`), as a
/// sentence for the report; `None` without a settings file (results from before it, or not
/// from a batch), a note saying so when it does not parse.
pub(crate) fn settings_sentence(results: &Path) -> Option<String> {
    let name = results.display();
    Some(
        match read_settings(&results.with_extension("settings.json")) {
            Ok(None) => return None,
            Ok(Some(s)) => {
                let listed = |v: &[String]| {
                    v.iter()
                        .map(|x| format!("`{x}`"))
                        .collect::<Vec<_>>()
                        .join(", ")
                };
                format!(
                    "Planner settings of `{name}`: {} search thread(s) per MCTS planner; {}{}.",
                    s.planner_threads,
                    if s.planner_sets.is_empty() {
                        "the MCTS defaults".to_string()
                    } else {
                        format!("MCTS overrides {}", listed(&s.planner_sets))
                    },
                    if s.variants_files.is_empty() {
                        String::new()
                    } else {
                        format!("; variants files {}", listed(&s.variants_files))
                    }
                )
            }
            Err(e) => format!("Planner settings of `{name}`: unreadable ({e})."),
        },
    )
}

/// The variants files recorded beside a results file (none without a readable settings file).
pub(crate) fn recorded_variants_files(results: &Path) -> Vec<PathBuf> {
    read_settings(&results.with_extension("settings.json"))
        .ok()
        .flatten()
        .map_or_else(Vec::new, |s| {
            s.variants_files.into_iter().map(PathBuf::from).collect()
        })
}

/// The settings file at `path`, if there is one.
fn read_settings(path: &Path) -> Result<Option<BatchSettings>, BatchError> {
    if !path.exists() {
        return Ok(None);
    }
    let shown = path.display().to_string();
    let text = rulesim_schemas::input::read_text(path, 64 * 1024)
        .map_err(io(format!("cannot read {shown}")))?;
    serde_json::from_str(&text)
        .map(Some)
        .map_err(|e| BatchError::Settings {
            path: shown,
            message: format!("line {} column {}: {e}", e.line(), e.column()),
        })
}

/// Checks the settings of the results to resume against this run's (a results file without a
/// settings file has 1 thread and no overrides: it predates the options; one without variants
/// files resumes with any: it may predate their record), then writes this run's.
fn check_settings(csv: &Path, resuming: bool, now: &BatchSettings) -> Result<(), BatchError> {
    let (threads, sets) = (now.planner_threads, &now.planner_sets[..]);
    let path = csv.with_extension("settings.json");
    let shown = path.display().to_string();
    let recorded = read_settings(&path)?;
    if resuming {
        let recorded = recorded.unwrap_or(BatchSettings {
            planner_threads: 1,
            planner_sets: Vec::new(),
            variants_files: Vec::new(),
        });
        if recorded.planner_threads != threads.max(1) {
            return Err(BatchError::ThreadsDiffer {
                csv: csv.display().to_string(),
                recorded: recorded.planner_threads,
                requested: threads.max(1),
            });
        }
        if recorded.planner_sets != sets {
            return Err(BatchError::SetsDiffer {
                csv: csv.display().to_string(),
                recorded: recorded.planner_sets.join(", "),
                requested: sets.join(", "),
            });
        }
        if !recorded.variants_files.is_empty() && recorded.variants_files != now.variants_files {
            return Err(BatchError::VariantsDiffer {
                csv: csv.display().to_string(),
                recorded: recorded.variants_files.join(", "),
                requested: now.variants_files.join(", "),
            });
        }
    }
    let text = serde_json::to_string(&BatchSettings {
        planner_threads: threads.max(1),
        ..now.clone()
    })
    .map_err(|e| BatchError::Settings {
        path: shown.clone(),
        message: e.to_string(),
    })?;
    std::fs::write(&path, text + "\n").map_err(io(format!("cannot write {shown}")))
}

/// The file stem of a job's recording: its key with `/` as `__` and a set written with `..`
/// (a grid's `../scenarios/merge100`) as `up` (the server refuses paths with `..`).
pub fn recording_name(key: &str) -> String {
    key.split('/')
        .map(|part| if part == ".." { "up" } else { part })
        .collect::<Vec<_>>()
        .join("__")
}

/// The work of a job, for the order and the ETA of a batch, in search iterations per planning
/// step: an MCTS episode costs about its budget (planning is nearly all of its time) plus a
/// fixed part (the processes, the episode itself) that is all an IDM or scripted episode costs.
pub fn job_work(job: &Job) -> f64 {
    const FIXED: f64 = 20.0;
    match job.planner {
        rulesim_schemas::PlannerSpec::Mcts(_) => f64::from(job.iterations) + FIXED,
        _ => FIXED,
    }
}

/// FNV-1a of a job key: the fixed mixed order among jobs of equal work.
fn key_hash(key: &str) -> u64 {
    key.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// The order a batch runs its jobs in: dearest first, mixed among equals (see the module).
fn run_order(jobs: &mut [Job]) {
    jobs.sort_by(|a, b| {
        job_work(b)
            .total_cmp(&job_work(a))
            .then(key_hash(&a.key).cmp(&key_hash(&b.key)))
            .then(a.key.cmp(&b.key))
    });
}

fn io(what: String) -> impl FnOnce(std::io::Error) -> BatchError {
    move |cause| BatchError::Io { what, cause }
}

/// What a batch resumes: the keys done and the layout to append in, and the file's rows if it
/// must first be rewritten in that layout (a file of an older result-row version, or a header
/// of other rules without rows).
struct Resume {
    done: BTreeSet<String>,
    layout: RowLayout,
    rewrite: Option<crate::rows::ResultsFile>,
}

/// Reads an existing results file (if any) for a batch of `layout`'s rules: the file's own
/// layout if its rows have those rules (in any order), else refused. Writes nothing.
fn resume(csv: &Path, layout: RowLayout) -> Result<Resume, BatchError> {
    if !csv.exists() {
        return Ok(Resume {
            done: BTreeSet::new(),
            layout,
            rewrite: None,
        });
    }
    let file = read_csv_file(csv)?;
    let sorted = |l: &RowLayout| l.rules().iter().cloned().collect::<BTreeSet<String>>();
    // version-1 rows name their rules only when they ran: a file of failures has none
    let known = file.version == ROW_VERSION || file.rows.iter().any(|r| !r.violations.is_empty());
    if !file.rows.is_empty() && known && sorted(&file.layout) != sorted(&layout) {
        return Err(BatchError::RulesDiffer {
            csv: csv.display().to_string(),
            recorded: file.layout.rules().join(", "),
            requested: layout.rules().join(", "),
        });
    }
    let done = file.rows.iter().map(|r| r.key.clone()).collect();
    Ok(if file.version == ROW_VERSION && !file.rows.is_empty() {
        Resume {
            done,
            layout: file.layout,
            rewrite: None,
        }
    } else {
        let same = file.version == ROW_VERSION && file.layout == layout;
        Resume {
            done,
            layout,
            rewrite: (!same).then_some(file),
        }
    })
}

impl Resume {
    /// Rewrites the file in the layout to append in, if it must be.
    fn rewrite(&self, csv: &Path) -> Result<(), BatchError> {
        let Some(file) = &self.rewrite else {
            return Ok(());
        };
        rewrite_csv(csv, &self.layout, &file.rows)?;
        if file.version != ROW_VERSION {
            tracing::warn!(
                "{}: upgraded from result-row version {} to {ROW_VERSION} ({} rows; every rule its own columns, the first-violation ticks of these rows empty: version {} did not record them)",
                csv.display(),
                file.version,
                file.rows.len(),
                file.version
            );
        }
        Ok(())
    }
}

/// Runs (or resumes) the batch of a grid file (paths in it relative to its folder).
pub fn run_grid_file(
    grid: &Path,
    opts: &BatchOptions,
    progress: &dyn Progress,
) -> Result<BatchSummary, BatchError> {
    let _span = tracing::info_span!("batch", grid = %grid.display()).entered();
    let (parsed, base) = read_grid(grid)?;
    run_grid(&parsed, &base, opts, progress)
}

/// Reads and parses a grid file; returns it with the folder its paths are relative to.
pub fn read_grid(grid: &Path) -> Result<(GridFile, PathBuf), BatchError> {
    let text = rulesim_schemas::input::read_text(grid, rulesim_schemas::input::MAX_TEXT_BYTES)
        .map_err(|cause| BatchError::ReadGrid {
            path: grid.display().to_string(),
            cause,
        })?;
    let parsed = GridFile::parse(&SourceText::new(grid.display().to_string(), text))?;
    let base = grid.parent().unwrap_or(Path::new(".")).to_path_buf();
    Ok((parsed, base))
}

/// The MCTS overrides every MCTS planner of a batch runs with: the grid's `planner_set`, then
/// the command line's `extra` (a later one wins over an earlier one of the same key).
pub fn planner_sets(grid: &GridFile, extra: &[String]) -> Vec<String> {
    grid.planner_set.iter().chain(extra).cloned().collect()
}

/// Runs (or resumes) a batch of a parsed grid whose paths are relative to `base`.
pub fn run_grid(
    grid: &GridFile,
    base: &Path,
    opts: &BatchOptions,
    progress: &dyn Progress,
) -> Result<BatchSummary, BatchError> {
    let opts = &BatchOptions {
        planner_sets: planner_sets(grid, &opts.planner_sets),
        ..opts.clone()
    };
    let (rules, book) = match &grid.rules {
        Some(r) => {
            let p = base.join(r);
            let book = rulesim_engine::load_rules(&p)?;
            let abs =
                std::path::absolute(&p).map_err(io(format!("cannot resolve {}", p.display())))?;
            (Some(abs.display().to_string()), book)
        }
        None => (None, rulesim_engine::bundled_rules()?),
    };
    let rule_set = book.name().to_string();
    let layout = RowLayout::new(book.rules().iter().map(|r| r.name()))?;
    let variants = grid_variants(grid, base, &opts.variants)?;
    let all = shard_jobs(jobs(grid, base, &variants)?, opts.shard);
    std::fs::create_dir_all(&opts.out)
        .map_err(io(format!("cannot create {}", opts.out.display())))?;
    let csv = opts.out.join(format!("results{}.csv", opts.shard.suffix()));
    let parquet = csv.with_extension("parquet");
    let resumed = resume(&csv, layout)?;
    let variants_files = grid
        .variants_file
        .iter()
        .map(|f| base.join(f))
        .chain(opts.variants.iter().cloned())
        .map(|p| {
            std::path::absolute(&p)
                .map(|a| a.display().to_string())
                .map_err(io(format!("cannot resolve {}", p.display())))
        })
        .collect::<Result<Vec<_>, _>>()?;
    check_settings(
        &csv,
        !resumed.done.is_empty(),
        &BatchSettings {
            planner_threads: opts.planner_threads,
            planner_sets: opts.planner_sets.clone(),
            variants_files,
        },
    )?;
    // only now that the settings match: an upgraded file is not given back to an older rulesim
    resumed.rewrite(&csv)?;
    let Resume { done, layout, .. } = resumed;
    let mut todo: Vec<Job> = all
        .iter()
        .filter(|j| !done.contains(&j.key))
        .cloned()
        .collect();
    run_order(&mut todo);
    let skipped = all.len() - todo.len();
    tracing::info!(jobs = all.len(), skipped, "batch starts");
    let mut appender = CsvAppender::open(&csv, &layout)?;
    progress.start(todo.len() as u64, todo.iter().map(job_work).sum());
    let pool = Pool {
        jobs: &todo,
        next: AtomicUsize::new(0),
        stop: AtomicBool::new(false),
        opts,
        rules,
        rule_set,
        behavior: grid.behavior.clone(),
    };
    let (ran, failed) = pool.run(&mut appender, progress)?;
    progress.finish();
    let file = read_csv_file(&csv)?;
    write_parquet(&parquet, &file.layout, &file.rows)?;
    Ok(BatchSummary {
        jobs: all.len(),
        skipped,
        ran,
        failed,
        csv: csv.display().to_string(),
        parquet: parquet.display().to_string(),
    })
}

/// The jobs to do and what every worker shares: a counter that hands out the next job, a
/// stop flag, the options and the rule set.
struct Pool<'a> {
    jobs: &'a [Job],
    next: AtomicUsize,
    stop: AtomicBool,
    opts: &'a BatchOptions,
    /// The grid's rule set file (absolute), `None` for the bundled rules.
    rules: Option<String>,
    /// The rule set's name, for rows that failed before the server named it.
    rule_set: String,
    /// The grid's behaviour defaults for every agent (an inline TOML table).
    behavior: Option<String>,
}

impl Pool<'_> {
    /// The next job, or `None` when all are taken or the batch stops.
    fn take(&self) -> Option<&Job> {
        if self.stop.load(Ordering::Relaxed) {
            return None;
        }
        self.jobs.get(self.next.fetch_add(1, Ordering::Relaxed))
    }

    /// Runs the workers; this thread appends their rows. Returns (rows written, failed).
    fn run(
        &self,
        appender: &mut CsvAppender,
        progress: &dyn Progress,
    ) -> Result<(usize, usize), BatchError> {
        let workers = self.opts.workers.max(1);
        let (mut ran, mut failed) = (0, 0);
        std::thread::scope(|scope| {
            let (tx, rx) = mpsc::channel::<(BatchRow, f64)>();
            let handles: Vec<_> = (0..workers)
                .map(|w| {
                    let tx = tx.clone();
                    let fault = if w == 0 {
                        self.opts.fault_first.clone()
                    } else {
                        None
                    };
                    scope.spawn(move || Worker::new(self, fault).run(w, &tx))
                })
                .collect();
            drop(tx);
            let mut written = Ok(());
            for (row, work) in rx {
                if let Err(e) = appender.append(&row) {
                    // stop handing out jobs; the workers finish their current episode
                    self.stop.store(true, Ordering::Relaxed);
                    written = Err(e.into());
                    break;
                }
                ran += 1;
                if row.status == "failed" {
                    failed += 1;
                }
                progress.row(&row, work);
            }
            let mut result = written;
            for h in handles {
                let r = h.join().unwrap_or(Err(BatchError::Panicked));
                if result.is_ok() {
                    result = r;
                }
            }
            result
        })?;
        Ok((ran, failed))
    }
}

/// One worker: its server/planner pair (restarted for another planner or after a failure).
struct Worker<'a> {
    pool: &'a Pool<'a>,
    /// `--fault` for the first pair's planner (testing aid).
    fault: Option<String>,
    /// The running pair and the planner arguments it was started with.
    pair: Option<(Vec<String>, Pair)>,
}

impl<'a> Worker<'a> {
    fn new(pool: &'a Pool<'a>, fault: Option<String>) -> Self {
        Self {
            pool,
            fault,
            pair: None,
        }
    }

    /// Runs jobs until none is left, sending each row; then closes the pair.
    fn run(mut self, w: usize, rows: &mpsc::Sender<(BatchRow, f64)>) -> Result<(), BatchError> {
        let _span = tracing::info_span!("worker", w).entered();
        while let Some(job) = self.pool.take() {
            let row = self.episode(job)?;
            if rows.send((row, job_work(job))).is_err() {
                break; // the writer stopped
            }
        }
        if let Some((_, p)) = self.pair.take() {
            p.close()?;
        }
        Ok(())
    }

    /// The pair for a planner: the running one if it has the same planner, else a new one.
    fn pair_for(&mut self, job: &Job) -> Result<&Pair, BatchError> {
        let mut spec = job.planner.clone();
        if let rulesim_schemas::PlannerSpec::Mcts(m) = &mut spec {
            let threads = self.pool.opts.planner_threads;
            m.threads = (threads > 1).then_some(threads);
            m.sets.extend(self.pool.opts.planner_sets.iter().cloned());
        }
        let mut args = spec.plan_args()?;
        if let Some(f) = self.fault.take() {
            args.extend(["--fault".into(), f]);
        }
        if self.pair.as_ref().is_none_or(|(a, _)| *a != args) {
            if let Some((_, p)) = self.pair.take() {
                let _ = p.close();
            }
            // the server writes recordings under the batch's output folder only
            let data_dir = self.pool.opts.out.display().to_string();
            let p = Pair::spawn(
                &self.pool.opts.exe,
                &["--wait", "event", "--data-dir", &data_dir],
                &args,
            )?;
            self.pair = Some((args, p));
        }
        Ok(&self.pair.as_ref().expect("started above").1)
    }

    /// Runs one job and makes its row (a failed episode is a row too).
    fn episode(&mut self, job: &Job) -> Result<BatchRow, BatchError> {
        let opts = self.pool.opts;
        let rec = opts.record.then(|| {
            opts.out
                .join("recordings")
                .join(recording_name(&job.key))
                .with_extension("rsrec")
        });
        let absolute = |p: &Path| {
            std::path::absolute(p)
                .map(|a| a.display().to_string())
                .map_err(io(format!("cannot resolve {}", p.display())))
        };
        let req = EpisodeRequest {
            scenario: absolute(&job.file)?,
            seed: job.seed,
            ego: None,
            time_limit_s: None,
            step_timeout_ms: Some(60_000),
            attach_timeout_ms: Some(30_000),
            record: rec.as_deref().map(absolute).transpose()?,
            rules: self.pool.rules.clone(),
            no_rules: false,
            behavior: self.pool.behavior.clone(),
        };
        if let Some(d) = rec.as_deref().and_then(Path::parent) {
            std::fs::create_dir_all(d).map_err(io(format!("cannot create {}", d.display())))?;
        }
        let pair = self.pair_for(job)?;
        let result = request_episode(&pair.client, &req, EPISODE_TIMEOUT);
        let row = row_of(job, result, &self.pool.rule_set);
        if row.status == "failed" {
            tracing::warn!(key = %job.key, reason = %row.reason, "episode failed");
            // the planner may be dead or stuck: start afresh
            if let Some((_, p)) = self.pair.take() {
                let _ = p.close();
            }
        }
        Ok(row)
    }
}

/// The result row of a job: the episode's result, or a failure with its reason (no rules'
/// violations: 0 and no tick in every rule's columns).
pub fn row_of(job: &Job, r: Result<EpisodeResult, RequestError>, rule_set: &str) -> BatchRow {
    let base = |status: &str, reason: String| BatchRow {
        key: job.key.clone(),
        scenario_set: job.set.clone(),
        scenario: job
            .file
            .file_stem()
            .unwrap_or_default()
            .to_string_lossy()
            .into_owned(),
        variant: job.variant.clone(),
        iterations: job.iterations,
        seed: job.seed,
        status: status.into(),
        reason,
        rule_set: rule_set.into(),
        tool_version: env!("CARGO_PKG_VERSION").into(),
        ..BatchRow::default()
    };
    match r {
        Err(e) => base("failed", e.to_string()),
        Ok(r) => {
            let aborted = r.outcome == Outcome::Aborted;
            let mut row = base(
                if aborted { "failed" } else { "ok" },
                r.reason.clone().unwrap_or_default(),
            );
            row.ego = r.ego;
            row.outcome = r.outcome.to_string();
            row.collided = r.collided;
            row.reached_goal = r.reached_goal;
            row.steps = r.steps;
            row.sim_time_s = r.sim_time_s;
            row.violations = r
                .violations
                .keys()
                .chain(r.violation_first_tick.keys())
                .map(|rule| {
                    let v = RuleViolations {
                        count: r.violations.get(rule).copied().unwrap_or(0),
                        first_tick: r.violation_first_tick.get(rule).copied().flatten(),
                    };
                    (rule.clone(), v)
                })
                .collect();
            row.planning_ms_mean = r.planning_ms_mean.unwrap_or(0.0);
            row.planning_ms_max = r.planning_ms_max.unwrap_or(0.0);
            // the batch knows its planner's budget from the job's description
            let mut r = r;
            r.set_search_rate(match &job.planner {
                rulesim_schemas::PlannerSpec::Mcts(m) => m.iterations,
                _ => None,
            });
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

#[cfg(test)]
mod tests {
    use super::*;
    use rulesim_schemas::PlannerSpec;

    fn job(scenario: &str, variant: &str, it: u32) -> Job {
        Job {
            key: format!("set/{scenario}/{variant}/{it}/0"),
            set: "set".into(),
            file: format!("{scenario}.toml").into(),
            variant: variant.into(),
            planner: PlannerSpec::from_grid(variant, it, rulesim_schemas::VariantSet::bundled())
                .unwrap(),
            iterations: it,
            seed: 0,
        }
    }

    #[test]
    fn jobs_run_dearest_first_mixed_among_equals_and_always_in_one_order() {
        let mut grid = Vec::new();
        for s in ["s1", "s2", "s3", "s4"] {
            for v in ["sa", "sa-lex", "idm"] {
                for it in [200, 500, 1000] {
                    grid.push(job(s, v, it));
                }
            }
        }
        let mut a = grid.clone();
        run_order(&mut a);
        let works: Vec<f64> = a.iter().map(job_work).collect();
        assert!(works.windows(2).all(|w| w[0] >= w[1]), "{works:?}");
        assert_eq!(works[0], 1020.0);
        assert_eq!(*works.last().unwrap(), 20.0, "IDM costs no search");
        // the eight 1000-iteration searches come first, not in grid order (scenario by
        // scenario) but mixed over the scenarios
        let first: Vec<&str> = a[..8].iter().map(|j| j.key.as_str()).collect();
        let in_grid_order: Vec<&str> = grid
            .iter()
            .filter(|j| j.iterations == 1000 && j.variant != "idm")
            .map(|j| j.key.as_str())
            .collect();
        assert_ne!(first, in_grid_order);
        let mut sorted = first.clone();
        sorted.sort();
        let mut expected = in_grid_order.clone();
        expected.sort();
        assert_eq!(sorted, expected);
        // the order depends on the jobs only, not on the order they came in
        let mut b = grid.clone();
        b.reverse();
        run_order(&mut b);
        let keys = |v: &[Job]| v.iter().map(|j| j.key.clone()).collect::<Vec<_>>();
        assert_eq!(keys(&a), keys(&b));
    }

    #[test]
    fn recording_names_have_no_parent_steps() {
        assert_eq!(
            recording_name("../scenarios/merge100/s0001_ego1/sa/200/0"),
            "up__scenarios__merge100__s0001_ego1__sa__200__0"
        );
        assert_eq!(recording_name("hand/h1/sa/5/0"), "hand__h1__sa__5__0");
    }

    fn ours(threads: u32, sets: &[String]) -> BatchSettings {
        BatchSettings {
            planner_threads: threads,
            planner_sets: sets.to_vec(),
            variants_files: Vec::new(),
        }
    }

    #[test]
    fn resuming_with_another_thread_count_is_refused() {
        let dir = std::env::temp_dir().join(format!("rulesim-settings-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let csv = dir.join("results.csv");
        let settings = dir.join("results.settings.json");
        let _ = std::fs::remove_file(&settings);
        // results from before the settings file count as one thread
        assert!(check_settings(&csv, true, &ours(1, &[])).is_ok());
        assert!(matches!(
            check_settings(&csv, true, &ours(2, &[])),
            Err(BatchError::ThreadsDiffer {
                recorded: 1,
                requested: 2,
                ..
            })
        ));
        // a fresh batch writes its number, a resumed one must match it
        check_settings(&csv, false, &ours(2, &[])).unwrap();
        assert_eq!(
            std::fs::read_to_string(&settings).unwrap(),
            "{\"planner_threads\":2}\n"
        );
        assert!(check_settings(&csv, true, &ours(2, &[])).is_ok());
        let e = check_settings(&csv, true, &ours(1, &[]))
            .unwrap_err()
            .to_string();
        assert!(e.contains("made with 2 search thread(s) per planner, this run asks for 1: rerun with --threads 2"), "{e}");
        // the MCTS overrides are recorded and must match as well
        let edge = ["monitor=\"edge\"".to_string()];
        check_settings(&csv, false, &ours(2, &edge)).unwrap();
        assert_eq!(
            std::fs::read_to_string(&settings).unwrap(),
            "{\"planner_threads\":2,\"planner_sets\":[\"monitor=\\\"edge\\\"\"]}\n"
        );
        assert!(check_settings(&csv, true, &ours(2, &edge)).is_ok());
        // the report names them
        assert_eq!(
            settings_sentence(&csv.with_extension("parquet")).unwrap(),
            format!(
                "Planner settings of `{}`: 2 search thread(s) per MCTS planner; MCTS overrides `monitor=\"edge\"`.",
                csv.with_extension("parquet").display()
            )
        );
        assert_eq!(settings_sentence(&dir.join("other.csv")), None);
        let e = check_settings(&csv, true, &ours(2, &[]))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("made with the MCTS settings [monitor=\"edge\"], this run asks for []"),
            "{e}"
        );
        // the variants files are recorded and named; results that name none resume with any
        // (they may predate the record), others must match
        let with = |files: &[&str]| BatchSettings {
            variants_files: files.iter().map(|f| f.to_string()).collect(),
            ..ours(2, &[])
        };
        check_settings(&csv, false, &with(&["/g/v.toml"])).unwrap();
        assert_eq!(
            std::fs::read_to_string(&settings).unwrap(),
            "{\"planner_threads\":2,\"variants_files\":[\"/g/v.toml\"]}\n"
        );
        assert!(
            settings_sentence(&csv)
                .unwrap()
                .ends_with("the MCTS defaults; variants files `/g/v.toml`."),
            "{:?}",
            settings_sentence(&csv)
        );
        assert!(check_settings(&csv, true, &with(&["/g/v.toml"])).is_ok());
        let e = check_settings(&csv, true, &with(&[]))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("made with the variants files [/g/v.toml], this run has []: rerun with the same grid variants_file and --variants"),
            "{e}"
        );
        std::fs::write(&settings, "{\"planner_threads\": \"x\"}").unwrap();
        let e = check_settings(&csv, true, &ours(2, &[]))
            .unwrap_err()
            .to_string();
        assert!(e.contains("results.settings.json: line 1 column"), "{e}");
        assert!(
            settings_sentence(&csv).unwrap().contains(": unreadable ("),
            "{:?}",
            settings_sentence(&csv)
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
