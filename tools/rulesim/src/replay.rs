//! `rulesim replay`: re-simulates a recording without any planner and checks every digest;
//! with `--render`, draws it (the episode viewer).

use std::path::PathBuf;

use anyhow::Result;

use crate::out;

/// `rulesim replay`.
#[derive(clap::Args)]
pub struct Args {
    /// The recording file.
    path: PathBuf,
    /// Print the result as one JSON object.
    #[arg(long)]
    json: bool,
    /// Also draw the episode: OUT.html (animated viewer) or OUT.svg (one frame).
    #[arg(long, value_name = "OUT")]
    render: Option<PathBuf>,
    /// The tick to draw (.svg, default the last) or to open at (.html, default 0).
    #[arg(long, requires = "render")]
    frame: Option<u64>,
}

pub fn command(a: Args) -> Result<()> {
    let _span = tracing::info_span!("replay", path = %a.path.display()).entered();
    let report = match &a.render {
        Some(to) => rulesim_viewer::render_recording_at(&a.path, to, a.frame)?,
        None => rulesim_engine::replay(&a.path)?,
    };
    if a.json {
        return out(&serde_json::to_string(&report)?);
    }
    out(&format!(
        "{}: {} ticks and {} rule violations reproduced{}{}, final digest {}",
        report.recording,
        report.ticks,
        report.violations,
        report
            .outcome
            .as_deref()
            .map(|o| format!(", outcome {o}"))
            .unwrap_or_default(),
        if report.truncated {
            " (recording truncated)"
        } else {
            ""
        },
        report.final_digest
    ))?;
    if let Some(file) = &a.render {
        out(&format!("rendered to {}", file.display()))?;
    }
    Ok(())
}
