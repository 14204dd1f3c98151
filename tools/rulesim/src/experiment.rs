//! `rulesim experiment [--full]`: the paper's grid (six variants x 200, 500, 1000 iterations)
//! on the bundled scenario set ([`EXPERIMENT_SCENARIOS`] scenarios spread evenly over it, or all with
//! `--full`), then the viewer files of the episodes with violations and the report, all under
//! `--out`. Resumable like any batch.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use rulesim_eval::{BatchOptions, Shard, read_csv, run_grid};
use rulesim_schemas::Variant;
use rulesim_schemas::batch::GridFile;

use crate::out;
use crate::progress::BatchBar;

/// `rulesim experiment`.
#[derive(clap::Args)]
pub struct Args {
    /// Run every bundled scenario instead of the default subset of 30.
    #[arg(long)]
    full: bool,
    /// Output folder.
    #[arg(long, default_value = "results/experiment")]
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
}

/// The default subset: this many scenarios spread evenly over the bundled set (18 episodes
/// each: six variants x three budgets).
pub const EXPERIMENT_SCENARIOS: usize = 30;

pub fn command(a: Args) -> Result<()> {
    let _span = tracing::info_span!("experiment", full = a.full).entered();
    let set = if Path::new("scenarios/merge100").is_dir() {
        "scenarios/merge100"
    } else {
        "scenarios/hand"
    };
    let grid = GridFile {
        name: if a.full { "paper-full" } else { "paper-subset" }.into(),
        scenario_sets: vec![set.into()],
        variants: Variant::ALL.iter().map(|v| v.name().to_string()).collect(),
        iterations: vec![200, 500, 1000],
        seeds: vec![0],
        limit: (!a.full).then_some(EXPERIMENT_SCENARIOS),
        // the recording's vehicles become egos in time order: spread the subset over it
        spread: true,
        rules: None,
        planner_set: Vec::new(),
    };
    crate::planner::check_batch_planners(&grid.variants, &*crate::rules::bundled()?, &a.sets)?;
    let opts = BatchOptions {
        exe: std::env::current_exe().context("cannot locate the rulesim binary")?,
        out: a.out.clone(),
        workers: a.workers.unwrap_or_else(crate::progress::cores),
        shard: Shard::ALL,
        record: true,
        fault_first: None,
        planner_threads: a.threads,
        planner_sets: a.sets.clone(),
    };
    let bar = BatchBar::new(true);
    let summary = run_grid(&grid, Path::new("."), &opts, &bar)?;
    let per_min = bar.rate().0;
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
        match rulesim_viewer::render_recording(Path::new(&r.recording), &html) {
            Ok(()) => rendered += 1,
            Err(e) => tracing::warn!(recording = %r.recording, "viewer file not written: {e:#}"),
        }
    }
    crate::report::write(&[PathBuf::from(&summary.csv)], Some(&a.out))?;
    out(&format!(
        "experiment: {} episodes ({} run now, {} failed, {per_min:.1} episodes/min on {} workers, {} done before), {rendered} viewer files; results {} and {}, report {} and {}",
        summary.jobs,
        summary.ran,
        summary.failed,
        opts.workers,
        summary.skipped,
        summary.csv,
        summary.parquet,
        a.out.join("report.md").display(),
        a.out.join("report.svg").display(),
    ))
}
