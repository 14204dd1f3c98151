//! `rulesim-viewer`: the episode viewer (`rulesim replay PATH --render OUT.html|OUT.svg`).
//!
//! Owns: drawing a recorded episode. The recording is re-simulated exactly as `rulesim replay`
//! does (`rulesim_engine::replay_observed`: every digest and violation checked; a diverging
//! recording fails with the same error), collecting every active vehicle's state at every
//! tick. Then:
//! - `OUT.html` is one self-contained page ([`page`]; inline SVG, CSS and JS, nothing
//!   fetched): the road drawn once, the vehicles redrawn by a small script from a JSON data
//!   block (`<script type="application/json" id="rulesim-data">`), a time slider with
//!   play/pause, the tick and simulated time, a timeline of violation marks per rule under the
//!   slider, and the list of violations (click: jump to the tick); the vehicles involved in a
//!   violation are outlined in red at its tick. Its CSS and script are the files under
//!   `tools/viewer/assets/`, built in with `include_str!`.
//! - `OUT.svg` is one static frame ([`draw`]; default: the last tick) with a caption.
//!
//! Screen coordinates are world metres with y negated (world y points left of the driving
//! direction, the screen's y points down), so the picture is not mirrored.
//!
//! The data block (`format = "rulesim-viewer"`, version 1): `scenario`, `recording`,
//! `planner`, `seed`, `outcome`, `dt` (s), `ego`, `vehicles` (`[{id, length, width}]`),
//! `frame_fields` (`["id","x","y","theta","v"]`), `frames` (one flat number array per tick
//! 0..=last: the fields of each active vehicle in turn, x/y/v to 0.01, theta to 0.001) and
//! `violations` (`[{rule, tick, agents, at_end}]`, the recording's timeline).
//!
//! May depend on: `rulesim-schemas`, `rulesim-world` (road geometry), `rulesim-engine`
//! (replay).

pub mod draw;
pub mod page;

use std::collections::BTreeMap;
use std::path::Path;

use rulesim_engine::{ReplayError, ReplayReport, replay_observed};
use rulesim_schemas::ViolationEvent;
use rulesim_world::Road;
use rulesim_world::map::Vec2;

pub use draw::svg_frame;
pub use page::html;

/// One vehicle at one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleAt {
    /// Agent id.
    pub id: u32,
    /// Box centre x (m).
    pub x: f64,
    /// Box centre y (m).
    pub y: f64,
    /// Heading (rad).
    pub theta: f64,
    /// Speed (m/s).
    pub v: f64,
}

/// A re-simulated episode, ready to draw.
#[derive(Debug, Clone)]
pub struct EpisodeView {
    /// What `replay` found (scenario, seed, outcome, digests).
    pub report: ReplayReport,
    /// The planner that drove the ego (from the recording header).
    pub planner: String,
    /// The road.
    pub road: Road,
    /// The goal polygon.
    pub goal: Vec<Vec2>,
    /// The ego's id.
    pub ego: u32,
    /// World step (s).
    pub dt: f64,
    /// Box (length, width) of every vehicle that was ever active.
    pub sizes: BTreeMap<u32, (f64, f64)>,
    /// Active vehicles at every tick 0..=last, ascending id.
    pub frames: Vec<Vec<VehicleAt>>,
    /// The violation timeline.
    pub violations: Vec<ViolationEvent>,
}

/// What to write.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RenderKind {
    /// The animated viewer page.
    Html,
    /// One static frame.
    Svg,
}

impl RenderKind {
    /// The kind an output path asks for by its extension.
    pub fn of(out: &Path) -> Result<RenderKind, RenderError> {
        match out
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("html" | "htm") => Ok(RenderKind::Html),
            Some("svg") => Ok(RenderKind::Svg),
            _ => Err(RenderError::Kind(out.display().to_string())),
        }
    }
}

/// Why an episode could not be drawn.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// The output is neither `.html` nor `.svg`.
    #[error(
        "cannot render to {0}: unknown extension, expected OUT.html (the animated viewer) or OUT.svg (one frame)"
    )]
    Kind(String),
    /// The recording cannot be read.
    #[error("cannot read {path}: {cause}")]
    Read {
        /// The recording.
        path: String,
        /// The I/O error.
        cause: std::io::Error,
    },
    /// The recording does not replay.
    #[error(transparent)]
    Replay(#[from] ReplayError),
    /// The re-simulation gave nothing to draw.
    #[error("{0}: the re-simulation produced no state")]
    NoState(String),
    /// `--frame` beyond the last tick.
    #[error("--frame {frame} is outside the episode: {path} has ticks 0..={last}")]
    Frame {
        /// The frame asked for.
        frame: u64,
        /// The recording.
        path: String,
        /// Its last tick.
        last: u64,
    },
    /// The output cannot be written.
    #[error("cannot write {path}: {cause}")]
    Write {
        /// The output file.
        path: String,
        /// The I/O error.
        cause: std::io::Error,
    },
}

/// Re-simulates a recording (digest-checked, as `replay`) and collects every tick's states.
pub fn load_view(recording: &Path) -> Result<EpisodeView, RenderError> {
    let bytes =
        rulesim_schemas::input::read_bytes(recording, rulesim_schemas::input::MAX_DATA_BYTES)
            .map_err(|cause| RenderError::Read {
                path: recording.display().to_string(),
                cause,
            })?;
    let planner = rulesim_schemas::recording::Recording::decode(&bytes)
        .map(|r| r.header.planner)
        .unwrap_or_default();
    let mut first: Option<(Road, Vec<Vec2>, u32, f64)> = None;
    let mut sizes = BTreeMap::new();
    let mut frames = Vec::new();
    let report = replay_observed(recording, |ep| {
        let w = ep.world();
        if first.is_none() {
            first = Some((
                w.road().clone(),
                ep.goal().points().to_vec(),
                w.ego_id().get(),
                w.params().dt(),
            ));
        }
        frames.push(
            w.vehicles()
                .iter()
                .map(|v| {
                    sizes.entry(v.id.get()).or_insert((v.length, v.width));
                    VehicleAt {
                        id: v.id.get(),
                        x: v.state.x,
                        y: v.state.y,
                        theta: v.state.theta,
                        v: v.state.v,
                    }
                })
                .collect(),
        );
    })?;
    let Some((road, goal, ego, dt)) = first else {
        return Err(RenderError::NoState(recording.display().to_string()));
    };
    Ok(EpisodeView {
        violations: report.events.clone(),
        report,
        planner,
        road,
        goal,
        ego,
        dt,
        sizes,
        frames,
    })
}

/// Renders a recording to `out` (`.html`: the viewer; `.svg`: the last tick): the entry point
/// for the report and batch code (viewer files for episodes with violations).
pub fn render_recording(recording: &Path, out: &Path) -> Result<(), RenderError> {
    render_recording_at(recording, out, None).map(|_| ())
}

/// Renders a recording to `out`: `.html` opens at `frame` (default 0), `.svg` shows `frame`
/// (default the last tick). Returns the replay report.
pub fn render_recording_at(
    recording: &Path,
    out: &Path,
    frame: Option<u64>,
) -> Result<ReplayReport, RenderError> {
    let _span = tracing::info_span!(
        "render",
        recording = %recording.display(),
        out = %out.display()
    )
    .entered();
    let kind = RenderKind::of(out)?;
    let view = load_view(recording)?;
    let last = view.frames.len() as u64 - 1;
    if let Some(f) = frame
        && f > last
    {
        return Err(RenderError::Frame {
            frame: f,
            path: recording.display().to_string(),
            last,
        });
    }
    let text = match kind {
        RenderKind::Html => html(&view, frame.unwrap_or(0)),
        RenderKind::Svg => svg_frame(&view, frame.unwrap_or(last)),
    };
    std::fs::write(out, text).map_err(|cause| RenderError::Write {
        path: out.display().to_string(),
        cause,
    })?;
    tracing::info!(frames = view.frames.len(), "rendered");
    Ok(view.report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn extensions() {
        assert_eq!(
            RenderKind::of(Path::new("a.HTML")).unwrap(),
            RenderKind::Html
        );
        assert_eq!(RenderKind::of(Path::new("a.svg")).unwrap(), RenderKind::Svg);
        let e = RenderKind::of(Path::new("a.png")).unwrap_err().to_string();
        assert!(e.contains("unknown extension"), "{e}");
    }
}
