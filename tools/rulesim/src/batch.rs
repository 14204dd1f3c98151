//! `rulesim batch --grid FILE`: a grid of scenario sets x planner variants x iteration budgets
//! x seeds, run by W workers, each a server process with a planner process over iceoryx2
//! (`rulesim_eval::batch`), with the shard from `--shard i/n` or the scheduler's environment.

use std::path::PathBuf;

use anyhow::{Context, Result};
use rulesim_eval::{BatchOptions, Shard, read_grid, run_grid};

use crate::out;
use crate::progress::BatchBar;

/// The worker pool and planner options every command that runs a grid shares (`batch`,
/// `experiment`, `study`).
#[derive(clap::Args)]
pub struct PoolArgs {
    /// Parallel server/planner pairs (default: the number of cores).
    #[arg(long)]
    pub workers: Option<usize>,
    /// Search threads of each MCTS planner process (results depend on the seed and this
    /// number; see `rulesim run --threads`).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=256))]
    pub threads: u32,
    /// Override one MCTS parameter of every MCTS planner (as `rulesim run --set`): e.g.
    /// --set monitor=edge (repeatable; applied after the grid's `planner_set`; kept beside the
    /// results, a resume must repeat them).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Add the MCTS variants of this file (format "rulesim-variants") to the bundled six and
    /// the grid's `variants_file` (repeatable), for the grid's `variants` to name.
    #[arg(long = "variants", value_name = "FILE")]
    pub variants: Vec<PathBuf>,
}

impl PoolArgs {
    /// The batch options of a run into `out` (this binary as every pair's processes).
    pub fn batch_options(&self, out: PathBuf, shard: Shard, record: bool) -> Result<BatchOptions> {
        Ok(BatchOptions {
            exe: std::env::current_exe().context("cannot locate the rulesim binary")?,
            out,
            workers: self.workers.unwrap_or_else(crate::progress::cores),
            shard,
            record,
            fault_first: None,
            planner_threads: self.threads,
            planner_sets: self.sets.clone(),
            variants: self.variants.clone(),
            planner_rules: None,
            control: None,
        })
    }
}

/// `rulesim batch`.
#[derive(clap::Args)]
pub struct Args {
    /// The grid file (TOML, format "rulesim-grid").
    #[arg(long)]
    grid: PathBuf,
    /// Output folder: results*.csv, results*.parquet, recordings/.
    #[arg(long, default_value = "results/batch")]
    out: PathBuf,
    #[command(flatten)]
    pool: PoolArgs,
    /// The rule set every MCTS planner optimises instead of the grid's (the grid's still
    /// counts the violations): plan with one formalisation, evaluate with another.
    #[arg(long = "planner-rules", value_name = "FILE")]
    planner_rules: Option<PathBuf>,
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
    // the grid's MCTS variants against its rule set with the overrides, before anything runs
    let _span = tracing::info_span!("batch", grid = %a.grid.display()).entered();
    let (grid, base) = read_grid(&a.grid)?;
    rulesim_eval::check_grid(
        &grid,
        &a.grid,
        &base,
        &a.pool.sets,
        &a.pool.variants,
        a.planner_rules.as_deref(),
    )?;
    let opts = BatchOptions {
        fault_first: a.fault_first,
        planner_rules: a.planner_rules.clone(),
        ..a.pool.batch_options(a.out, shard, a.record)?
    };
    let bar = BatchBar::new(!a.json);
    let summary = run_grid(&grid, &base, &opts, &bar)?;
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
