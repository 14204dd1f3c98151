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

mod check;
pub mod pair;
mod resume;
mod settings;
mod worker;

pub use check::check_grid;
use resume::{Resume, resume};
use settings::{BatchSettings, check_settings};
pub(crate) use settings::{recorded_variants_files, settings_sentence};
use worker::Pool;
pub use worker::row_of;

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

use crate::grid::{GridBase, GridError, Job, Shard, grid_variants, jobs, shard_jobs};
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
    /// The rule set every MCTS planner optimises instead of the grid's (`rulesim study`: plan
    /// with one formalisation, evaluate with the grid's); `None`: the grid's. Kept in the
    /// settings file: a resume with another is refused ([`BatchError::PlannerRulesDiffer`]).
    pub planner_rules: Option<PathBuf>,
    /// Stops the batch from outside (an evaluation daemon's cancel): `None` for a batch that
    /// runs to its end.
    pub control: Option<std::sync::Arc<BatchControl>>,
}

/// Stops a running batch from another thread: no job is handed out any more, and the
/// episodes running are cancelled on their servers (`ControlRequest::Cancel`); their rows are
/// not written, so the results hold exactly the episodes that ran to their end.
#[derive(Debug, Default)]
pub struct BatchControl {
    stop: AtomicBool,
    /// The pairs with an episode running: instance and iceoryx2 prefix.
    running: std::sync::Mutex<BTreeSet<(String, Option<String>)>>,
}

impl BatchControl {
    /// Whether the batch was stopped.
    pub fn stopped(&self) -> bool {
        self.stop.load(Ordering::SeqCst)
    }

    /// Stops the batch: no new episode starts, and every running one is cancelled.
    pub fn cancel(&self) {
        self.stop.store(true, Ordering::SeqCst);
        let running: Vec<_> = self
            .running
            .lock()
            .map(|r| r.iter().cloned().collect())
            .unwrap_or_default();
        for (instance, prefix) in running {
            let reply = rulesim_client::ControlClient::connect(
                &instance,
                prefix.as_deref(),
                Duration::from_secs(5),
            )
            .and_then(|c| {
                c.request(
                    &rulesim_schemas::wire::ControlRequest::Cancel,
                    Duration::from_secs(5),
                )
            });
            tracing::info!(%instance, ?reply, "cancel");
        }
    }

    fn set_running(&self, pair: (String, Option<String>), running: bool) {
        if let Ok(mut r) = self.running.lock() {
            if running {
                r.insert(pair);
            } else {
                r.remove(&pair);
            }
        }
    }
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
    /// The grid's MCTS planners would all fail alike (a variant's rules, an override).
    #[error(transparent)]
    Planners(#[from] rulesim_planners::RegistryError),
    /// The grid's own `planner_set` is not a set of MCTS parameters.
    #[error("{grid}: planner_set: {cause}")]
    PlannerSet {
        /// The grid file.
        grid: String,
        /// What is wrong.
        cause: rulesim_mcts::config::ConfigError,
    },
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
    /// The results to resume were planned with another rule set.
    #[error(
        "{csv} holds results planned with the rule set [{recorded}], this run plans with [{requested}]: resume them with the same planner rules, or choose another --out"
    )]
    PlannerRulesDiffer {
        /// The results file.
        csv: String,
        /// Its rows' planner rule set file (empty: the grid's).
        recorded: String,
        /// This run's.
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
pub fn read_grid(grid: &Path) -> Result<(GridFile, GridBase), BatchError> {
    let text = rulesim_schemas::input::read_text(grid, rulesim_schemas::input::MAX_TEXT_BYTES)
        .map_err(|cause| BatchError::ReadGrid {
            path: grid.display().to_string(),
            cause,
        })?;
    let parsed = GridFile::parse(&SourceText::new(grid.display().to_string(), text))?;
    let base = GridBase::new(grid.parent().unwrap_or(Path::new(".")));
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
    base: &GridBase,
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
            planner_rules: opts
                .planner_rules
                .as_deref()
                .map(|p| {
                    std::path::absolute(p)
                        .map(|a| a.display().to_string())
                        .map_err(io(format!("cannot resolve {}", p.display())))
                })
                .transpose()?,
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

#[cfg(test)]
mod tests;
