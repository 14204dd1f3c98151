//! `rulesim study --grid G --rules A --rules B [--evaluate E]`: one grid planned once per rule
//! set and evaluated with one, side by side (`rulesim_eval::study`), each set a resumable batch
//! with its progress bar.

use std::io::Write as _;
use std::path::PathBuf;

use anyhow::Result;
use rulesim_eval::{Shard, StudyOptions, prepare_study, run_study};

use crate::out;
use crate::progress::BatchBar;

/// `rulesim study`.
#[derive(clap::Args)]
pub struct Args {
    /// The grid file (TOML, format "rulesim-grid"); its own `rules` are replaced by the
    /// evaluation set.
    #[arg(long)]
    grid: PathBuf,
    /// A rule set the planners optimise (repeatable, at least two; the report's order; the
    /// first is the baseline of the differences).
    #[arg(long = "rules", value_name = "FILE", required = true)]
    rules: Vec<PathBuf>,
    /// The rule set the evaluators count in every episode (default: the first --rules).
    #[arg(long, value_name = "FILE")]
    evaluate: Option<PathBuf>,
    /// Output folder: study.md, study.svg, study.csv, study.json, sets/<i>-<name>/.
    #[arg(long, default_value = "results/study")]
    out: PathBuf,
    #[command(flatten)]
    pool: crate::batch::PoolArgs,
    /// Write a recording per episode under each set's recordings/.
    #[arg(long)]
    record: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

pub fn command(a: Args) -> Result<()> {
    let _span = tracing::info_span!("study", grid = %a.grid.display()).entered();
    let opts = StudyOptions {
        grid: a.grid.clone(),
        rule_sets: a.rules.clone(),
        evaluate: a.evaluate.clone(),
        batch: a.pool.batch_options(a.out.clone(), Shard::ALL, a.record)?,
    };
    let study = prepare_study(&opts)?;
    let n = study.sets.len();
    let visible = !a.json;
    let summary = run_study(&study, &opts, &mut |i, set| {
        if visible {
            let _ = writeln!(
                std::io::stderr(),
                "rule set {}/{n}: {} ({})",
                i + 1,
                set.label,
                set.file.display()
            );
        }
        Box::new(BatchBar::new(visible))
    })?;
    if a.json {
        let batches: Vec<_> = summary
            .batches
            .iter()
            .map(|(label, s)| serde_json::json!({ "set": label, "batch": s }))
            .collect();
        return out(&serde_json::to_string(&serde_json::json!({
            "sets": batches,
            "markdown": summary.written.markdown,
            "svg": summary.written.svg,
            "csv": summary.written.csv,
            "rows": summary.written.rows,
        }))?);
    }
    let ran: usize = summary.batches.iter().map(|(_, s)| s.ran).sum();
    let failed: usize = summary.batches.iter().map(|(_, s)| s.failed).sum();
    let skipped: usize = summary.batches.iter().map(|(_, s)| s.skipped).sum();
    out(&format!(
        "{n} rule sets, {} episodes: {ran} run now ({failed} failed), {skipped} done before; report in {} and {}, rows in {}",
        summary.written.rows,
        summary.written.markdown.display(),
        summary.written.svg.display(),
        summary.written.csv.display()
    ))
}
