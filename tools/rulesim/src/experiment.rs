//! `rulesim experiment [--full] [--profile reference|rulesim]`: the paper's grid (six variants x
//! 200, 500, 1000 iterations) of a profile's grid file (`grids/paper.toml`, the reference's
//! semantics, or `grids/paper-rulesim.toml`, rulesim's improvements) on its scenario set
//! ([`EXPERIMENT_SCENARIOS`] scenarios spread evenly over it, or all with `--full`), then the
//! viewer files of the episodes with violations and the report, all under `--out`. Resumable
//! like any batch.

use std::path::{Path, PathBuf};

use anyhow::Result;
use rulesim_eval::{Shard, read_csv, run_grid};

use crate::out;
use crate::progress::BatchBar;

/// `rulesim experiment`.
#[derive(clap::Args)]
pub struct Args {
    /// Run every bundled scenario instead of the default subset of 30.
    #[arg(long)]
    full: bool,
    /// Which semantics: `reference` (the paper's reference code, `grids/paper.toml`) or
    /// `rulesim` (rulesim's improvements, `grids/paper-rulesim.toml`; docs/FIDELITY.md).
    #[arg(long, value_enum, default_value_t = Profile::Reference)]
    profile: Profile,
    /// Another grid file instead of the profile's (e.g. grids/paper-straight.toml); its own
    /// rules, overrides and behaviour apply.
    #[arg(long)]
    grid: Option<PathBuf>,
    /// Output folder (default: results/experiment, results/experiment-rulesim for the rulesim
    /// profile).
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    pool: crate::batch::PoolArgs,
}

/// The default subset: this many scenarios spread evenly over the bundled set (18 episodes
/// each: six variants x three budgets).
pub const EXPERIMENT_SCENARIOS: usize = 30;

/// The semantics an experiment runs with: each is a grid file of the repository.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Profile {
    /// The reference code's semantics (the default).
    Reference,
    /// rulesim's improvements (docs/FIDELITY.md names each).
    Rulesim,
}

impl Profile {
    /// The grid file (relative to the repository's root) and the default output folder.
    pub fn files(self) -> (&'static str, &'static str) {
        match self {
            Profile::Reference => ("grids/paper.toml", "results/experiment"),
            Profile::Rulesim => ("grids/paper-rulesim.toml", "results/experiment-rulesim"),
        }
    }
}

pub fn command(a: Args) -> Result<()> {
    let _span = tracing::info_span!("experiment", full = a.full, profile = ?a.profile).entered();
    let (profile_grid, default_out) = a.profile.files();
    let grid_file = a
        .grid
        .clone()
        .unwrap_or_else(|| PathBuf::from(profile_grid));
    let out_dir = a.out.clone().unwrap_or_else(|| match &a.grid {
        Some(g) => Path::new("results").join(g.file_stem().unwrap_or_default()),
        None => PathBuf::from(default_out),
    });
    if !grid_file.is_file() {
        anyhow::bail!(
            "{} not found: run `rulesim experiment` from the repository's root (or run `rulesim batch --grid FILE` with a grid of your own)",
            grid_file.display()
        );
    }
    let (mut grid, base) = rulesim_eval::read_grid(&grid_file)?;
    grid.name = format!("{}-{}", grid.name, if a.full { "full" } else { "subset" });
    if !a.full {
        grid.limit = Some(EXPERIMENT_SCENARIOS);
        // the recording's vehicles become egos in time order: spread the subset over it
        grid.spread = true;
    }
    rulesim_eval::check_grid(
        &grid,
        &grid_file,
        &base,
        &a.pool.sets,
        &a.pool.variants,
        None,
    )?;
    let opts = a.pool.batch_options(out_dir.clone(), Shard::ALL, true)?;
    let bar = BatchBar::new(true);
    let summary = run_grid(&grid, &base, &opts, &bar)?;
    let per_min = bar.rate().0;
    // viewer files for the episodes with violations, then the report (which links them)
    let rows = read_csv(Path::new(&summary.csv))?;
    let mut rendered = 0;
    for r in rows
        .iter()
        .filter(|r| !r.recording.is_empty() && (r.collided || r.any_violation()))
    {
        let html = Path::new(&r.recording).with_extension("html");
        if html.exists() {
            continue;
        }
        match rulesim_viewer::render_recording(Path::new(&r.recording), &html) {
            Ok(()) => rendered += 1,
            Err(e) => tracing::warn!(recording = %r.recording, "viewer file not written: {e:#}"),
        }
    }
    crate::report::write(&[PathBuf::from(&summary.csv)], Some(&out_dir))?;
    out(&format!(
        "experiment: {} episodes ({} run now, {} failed, {per_min:.1} episodes/min on {} workers, {} done before), {rendered} viewer files; results {} and {}, report {} and {}",
        summary.jobs,
        summary.ran,
        summary.failed,
        opts.workers,
        summary.skipped,
        summary.csv,
        summary.parquet,
        out_dir.join("report.md").display(),
        out_dir.join("report.svg").display(),
    ))
}
