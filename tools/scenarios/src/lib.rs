//! `rulesim-scenarios`: where scenarios come from.
//!
//! Owns: the INTERACTION track file format, reading and writing ([`tracks`]), the front-end of
//! the synthetic traffic recorder (`rulesim scenarios record`: the world's generator written
//! as a track file and its metadata; [`record`]), and the scenario builder (`rulesim scenarios
//! build`: every vehicle of a recording as the ego once, written as scenario files through
//! serde; [`build`]). The bundled set `scenarios/merge100/` is this builder's output, byte for
//! byte.
//!
//! CommonRoad scenarios are recordings too: their dynamic obstacles become tracks
//! (`rulesim-commonroad`'s recording, resampled onto the track format's 10 Hz frames).
//!
//! May depend on: `rulesim-schemas` (map and scenario formats), `rulesim-world` (road
//! geometry, collision, the traffic generator), `rulesim-engine` (maps through
//! `rulesim_engine::maps`, loading scenarios), `rulesim-commonroad` (CommonRoad recordings).

pub mod build;
pub mod record;
pub mod tracks;

use std::path::Path;

use rulesim_schemas::FormatError;
use rulesim_schemas::map::MapFile;
use rulesim_world::Road;

pub use build::{BuildError, BuildOutcome, BuiltScenario, build_dir, build_scenarios, read_tracks};
pub use record::{RecordError, RecordOptions, Recorded, record};
pub use tracks::{TRACKS_HEADER, TracksError, parse_tracks, tracks_csv};

/// The bundled map, relative to the working folder.
pub const DEFAULT_MAP: &str = "scenarios/maps/merging_mt.toml";

/// Why a map did not load.
#[derive(Debug, thiserror::Error)]
pub enum MapError {
    /// The file cannot be read.
    #[error("cannot read map {path}: {cause}")]
    Read {
        /// The file.
        path: String,
        /// The I/O error.
        cause: std::io::Error,
    },
    /// The file is not a valid map file.
    #[error(transparent)]
    Format(#[from] FormatError),
    /// A map of another format (`rulesim_engine::maps::FORMATS`) could not be imported.
    #[error(transparent)]
    Import(#[from] rulesim_engine::maps::ImportError),
    /// The map's geometry does not build a road.
    #[error("{path}: {message}")]
    Geometry {
        /// The file.
        path: String,
        /// What is wrong.
        message: String,
    },
}

/// Loads a map file as a road: a rulesim map, or a map of one of the importers' formats
/// (`rulesim_engine::maps::FORMATS`: Lanelet2 with origin 0,0 as INTERACTION's maps, OpenDRIVE
/// in BARK's frame) imported with the default options.
pub fn load_road(path: &Path) -> Result<Road, MapError> {
    let text = rulesim_schemas::input::read_text(path, rulesim_schemas::input::MAX_TEXT_BYTES)
        .map_err(|cause| MapError::Read {
            path: path.display().to_string(),
            cause,
        })?;
    let src = rulesim_engine::maps::map_source(path, text)?;
    let map = MapFile::parse(&src)?;
    Road::from_map(&map).map_err(|e| MapError::Geometry {
        path: path.display().to_string(),
        message: e.message,
    })
}
