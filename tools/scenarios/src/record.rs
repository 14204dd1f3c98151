//! The synthetic recorder's front-end (`rulesim scenarios record`): the world's traffic
//! generator on a map, written as an INTERACTION track file ([`TRACKS_FILE`]) and a metadata
//! file ([`META_FILE`]: format, generator version, seed, rate, counts).

use std::path::PathBuf;
use std::sync::Arc;

use rulesim_world::generation::{
    FRAME_MS, GENERATOR_VERSION, TrafficConfig, TrafficError, TrafficRecording, generate,
};

use crate::tracks::tracks_csv;
use crate::{MapError, load_road};

/// File name of a generated recording (as INTERACTION names its track files).
pub const TRACKS_FILE: &str = "vehicle_tracks_000.csv";
/// File name of a generated recording's metadata.
pub const META_FILE: &str = "recording.json";

/// What to record.
#[derive(Debug, Clone)]
pub struct RecordOptions {
    /// Seed of the generator.
    pub seed: u64,
    /// Recorded minutes.
    pub minutes: f64,
    /// Output folder (gets [`TRACKS_FILE`] and [`META_FILE`]).
    pub out: PathBuf,
    /// The map (rulesim-map TOML).
    pub map: PathBuf,
}

/// What [`record`] wrote.
#[derive(Debug, Clone)]
pub struct Recorded {
    /// The generated recording (tracks and counts).
    pub recording: TrafficRecording,
    /// Rows of the track file.
    pub rows: usize,
    /// The track file.
    pub tracks_file: PathBuf,
    /// The metadata file.
    pub meta_file: PathBuf,
}

/// Why a recording could not be made.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The map does not load.
    #[error(transparent)]
    Map(#[from] MapError),
    /// The generator refused.
    #[error(transparent)]
    Generate(#[from] TrafficError),
    /// A file or folder could not be written.
    #[error("{what}: {cause}")]
    Io {
        /// What was attempted, e.g. "cannot write out/recording.json".
        what: String,
        /// The I/O error.
        cause: std::io::Error,
    },
}

fn io(what: String) -> impl FnOnce(std::io::Error) -> RecordError {
    move |cause| RecordError::Io { what, cause }
}

/// Generates the traffic of a map and writes it; `progress(frame, frames)` is told how far the
/// generator is.
pub fn record(
    opts: &RecordOptions,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<Recorded, RecordError> {
    let _span =
        tracing::info_span!("scenarios_record", seed = opts.seed, minutes = opts.minutes).entered();
    let road = Arc::new(load_road(&opts.map)?);
    let cfg = TrafficConfig::new(opts.seed, opts.minutes);
    let rec = generate(road.clone(), &cfg, progress)?;
    let out = &opts.out;
    std::fs::create_dir_all(out).map_err(io(format!("cannot create {}", out.display())))?;
    let csv_path = out.join(TRACKS_FILE);
    std::fs::write(&csv_path, tracks_csv(&rec.tracks))
        .map_err(io(format!("cannot write {}", csv_path.display())))?;
    let rows: usize = rec.tracks.iter().map(|t| t.points.len()).sum();
    let meta = serde_json::json!({
        "format": "rulesim-synthetic-recording",
        "generator_version": GENERATOR_VERSION,
        "seed": opts.seed,
        "minutes": opts.minutes,
        "rate_per_min": cfg.rate_per_min,
        "map": opts.map.display().to_string(),
        "map_name": road.name,
        "frame_ms": FRAME_MS,
        "frames": rec.frames,
        "tracks_file": TRACKS_FILE,
        "rows": rows,
        "counts": {
            "arrivals": rec.arrivals,
            "tracks": rec.tracks.len(),
            "left_road": rec.left_road,
            "on_road_at_end": rec.on_road_at_end,
            "queued_at_end": rec.queued_at_end,
            "overlapping_pairs": rec.overlap_pairs,
        },
    });
    let meta_path = out.join(META_FILE);
    let text = serde_json::to_string_pretty(&meta).unwrap_or_default() + "\n";
    std::fs::write(&meta_path, text)
        .map_err(io(format!("cannot write {}", meta_path.display())))?;
    Ok(Recorded {
        recording: rec,
        rows,
        tracks_file: csv_path,
        meta_file: meta_path,
    })
}

/// The frames a recording of `minutes` has (for a progress display).
pub fn frames(seed: u64, minutes: f64) -> u64 {
    TrafficConfig::new(seed, minutes).frames()
}
