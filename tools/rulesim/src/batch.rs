//! `rulesim batch --grid FILE`: a grid of scenario sets x planner variants x iteration budgets
//! x seeds, run by W workers, each a server process with a planner process over iceoryx2
//! (`rulesim_eval::batch`), with the shard from `--shard i/n` or the scheduler's environment.

use std::path::PathBuf;

use anyhow::{Context, Result};
use rulesim_eval::{BatchOptions, Shard, run_grid_file};

use crate::out;
use crate::progress::BatchBar;

/// `rulesim batch`.
#[derive(clap::Args)]
pub struct Args {
    /// The grid file (TOML, format "rulesim-grid").
    #[arg(long)]
    grid: PathBuf,
    /// Output folder: results*.csv, results*.parquet, recordings/.
    #[arg(long, default_value = "results/batch")]
    out: PathBuf,
    /// Parallel server/planner pairs (default: the number of cores).
    #[arg(long)]
    workers: Option<usize>,
    /// Search threads of each MCTS planner process (results depend on the seed and this
    /// number; see `rulesim run --threads`).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=256))]
    threads: u32,
    /// Override one MCTS parameter of every MCTS planner (as `rulesim run --set`): e.g.
    /// --set monitor=edge (repeatable; kept beside the results, a resume must repeat them).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
    /// Run the slice INDEX/COUNT of the grid.
    #[arg(long, conflicts_with = "shards")]
    shard: Option<String>,
    /// Run one of COUNT slices, the index from JOB_COMPLETION_INDEX or SLURM_ARRAY_TASK_ID.
    #[arg(long)]
    shards: Option<usize>,
    /// Write a recording per episode under OUT/recordings/.
    #[arg(long)]
    record: bool,
    /// Testing aid: inject this fault (see `plan --fault`) into the first planner process.
    #[arg(long, hide = true)]
    fault_first: Option<String>,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

pub fn command(a: Args) -> Result<()> {
    let shard = match (&a.shard, a.shards) {
        (Some(s), _) => Shard::parse(s)?,
        (None, Some(n)) => Shard::from_env(Some(n))?,
        (None, None) => Shard::ALL,
    };
    // the planners against the grid's rule set first; a grid or rule file that does not load
    // is reported by the batch itself, with its file, line and column
    let (variants, book) = grid_planners(&a.grid).unwrap_or_default();
    let book = match book {
        Some(b) => b,
        None => crate::rules::bundled()?,
    };
    crate::planner::check_batch_planners(&variants, &book, &a.sets)?;
    let opts = BatchOptions {
        exe: std::env::current_exe().context("cannot locate the rulesim binary")?,
        out: a.out,
        workers: a.workers.unwrap_or_else(crate::progress::cores),
        shard,
        record: a.record,
        fault_first: a.fault_first,
        planner_threads: a.threads,
        planner_sets: a.sets.clone(),
    };
    let bar = BatchBar::new(!a.json);
    let summary = run_grid_file(&a.grid, &opts, &bar)?;
    if a.json {
        return out(&serde_json::to_string(&summary)?);
    }
    out(&format!(
        "{} jobs: {} run now ({} failed, {:.1} episodes/min on {} workers), {} done before; results in {} and {}",
        summary.jobs,
        summary.ran,
        summary.failed,
        bar.rate().0,
        opts.workers,
        summary.skipped,
        summary.csv,
        summary.parquet
    ))
}

/// The planner names of a grid file and its rule set (`None`: the bundled one); `None` when
/// the grid or its rule file does not load.
fn grid_planners(
    grid: &std::path::Path,
) -> Option<(Vec<String>, Option<std::sync::Arc<rulesim_world::RuleBook>>)> {
    let text =
        rulesim_schemas::input::read_text(grid, rulesim_schemas::input::MAX_TEXT_BYTES).ok()?;
    let g = rulesim_schemas::batch::GridFile::parse(&rulesim_schemas::SourceText::new(
        grid.display().to_string(),
        text,
    ))
    .ok()?;
    let book = match &g.rules {
        Some(r) => {
            let base = grid.parent().unwrap_or(std::path::Path::new("."));
            Some(rulesim_server::load_rules(&base.join(r)).ok()?)
        }
        None => None,
    };
    Some((g.variants, book))
}
