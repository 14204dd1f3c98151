//! `rulesim-lanelet2`: Lanelet2 maps (the INTERACTION dataset's OSM-XML) in and out of rulesim.
//!
//! Owns: reading OSM-XML with byte-exact positions ([`osm`]), the UTM projection Lanelet2's
//! `UtmProjector` uses ([`utm`]), lanelets and their topology ([`lanelets`]), the conversion to
//! a rulesim map ([`road`]: one lane per lanelet, exits, lane ends, the merge point, the
//! drivable area as the lanelets' union), and the reverse: writing a rulesim map as Lanelet2
//! in INTERACTION's conventions ([`export`]). The conversion's conventions and the map writer
//! ([`road`]: `LaneIn`, `arrange`, `union_outline`, [`MapDoc`]) are shared with the OpenDRIVE
//! importer (`rulesim-opendrive`); every map reader reaches both through `rulesim_engine::maps`.
//!
//! May depend on: `rulesim-schemas` (the map format), `rulesim-world` (plane geometry and the
//! road builder, to validate what it writes). No clock, no hashed iteration; pure functions of
//! the file's text and the options.

pub mod export;
pub mod lanelets;
pub mod osm;
pub mod road;
pub mod utm;

use std::path::Path;

use rulesim_schemas::SourceText;
use rulesim_schemas::map::{MapFile, MapSource};

pub use export::{ExportError, ExportOptions, export};
pub use road::{MapDoc, Report};

/// Why a map file could not be imported (a Lanelet2 file here, an OpenDRIVE file in
/// `rulesim-opendrive`, which shares this type). Every variant names the file; element errors
/// name the element and where it starts.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ImportError {
    /// The text is not well-formed XML (a truncated file, for one).
    #[error("{file}:{line}:{col}: not a well-formed XML file: {message}")]
    Xml {
        /// The file.
        file: String,
        /// Line (1-based).
        line: u32,
        /// Column (1-based).
        col: u32,
        /// The parser's message.
        message: String,
    },
    /// An element is missing something, has a bad value or refers to what is not there.
    #[error("{file}:{line}:{col}: {element}: {message}")]
    Element {
        /// The file.
        file: String,
        /// Line of the element (1-based).
        line: u32,
        /// Column of the element (1-based).
        col: u32,
        /// The element (`lanelet 20`, `way 11 (left bound of lanelet 20)`, `node 7`; OpenDRIVE:
        /// `road 0 geometry`, `road 0 lane -2`).
        element: String,
        /// What is wrong and what was expected.
        message: String,
    },
    /// The map as a whole cannot become a rulesim road.
    #[error("{file}: {message}")]
    Map {
        /// The file.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// The options are not usable.
    #[error("{0}")]
    Options(String),
}

impl ImportError {
    /// An element error: `file:line:col: element: message`.
    pub fn element(file: &str, at: osm::Pos, element: &str, message: String) -> Self {
        ImportError::Element {
            file: file.to_string(),
            line: at.line,
            col: at.col,
            element: element.to_string(),
            message,
        }
    }

    /// An error of the map as a whole: `file: message`.
    pub fn map(file: &str, message: String) -> Self {
        ImportError::Map {
            file: file.to_string(),
            message,
        }
    }
}

/// How to import.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportOptions {
    /// The projection origin `(lat, lon)` in degrees; INTERACTION's maps use (0, 0).
    pub origin: (f64, f64),
    /// The map's name (default: the file's stem, lower-cased, `[a-z0-9_]`).
    pub name: Option<String>,
    /// The speed limit (m/s); Lanelet2's German urban default is 50 km/h.
    pub speed_limit_mps: f64,
}

impl Default for ImportOptions {
    fn default() -> Self {
        ImportOptions {
            origin: (0.0, 0.0),
            name: None,
            speed_limit_mps: 50.0 / 3.6,
        }
    }
}

/// An imported map: the document, its TOML text and what was done.
#[derive(Debug, Clone)]
pub struct Imported {
    /// The map document.
    pub doc: MapDoc,
    /// The rulesim map file's text.
    pub text: String,
    /// What the import did.
    pub report: Report,
}

/// True for the file names Lanelet2 maps come in (`.osm`, `.osm_xy`).
pub fn is_lanelet2_path(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("osm") || e.eq_ignore_ascii_case("osm_xy"))
}

/// A map's default name: the file's stem, lower-cased, `[a-z0-9_]` (`imported` if empty).
pub fn default_name(file: &str) -> String {
    let stem = Path::new(file)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let s: String = stem
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '_'
            }
        })
        .collect();
    if s.is_empty() { "imported".into() } else { s }
}

/// Imports a Lanelet2 OSM-XML text (`file` names it in messages and in the map's source).
pub fn import(file: &str, text: &str, opts: &ImportOptions) -> Result<Imported, ImportError> {
    let (lat, lon) = opts.origin;
    if !((-90.0..=90.0).contains(&lat) && (-180.0..=180.0).contains(&lon)) {
        return Err(ImportError::Options(format!(
            "origin {lat},{lon}: expected a latitude in [-90, 90] and a longitude in [-180, 180]"
        )));
    }
    if !(opts.speed_limit_mps.is_finite() && opts.speed_limit_mps > 0.0) {
        return Err(ImportError::Options(format!(
            "speed limit {}: expected a finite number > 0",
            opts.speed_limit_mps
        )));
    }
    let proj = utm::LocalProjector::new(lat, lon);
    let parsed = osm::parse(file, text, &proj)?;
    let topo = lanelets::topology(file, &parsed)?;
    let zone = proj.zone();
    let base = Path::new(file)
        .file_name()
        .map_or_else(|| file.to_string(), |n| n.to_string_lossy().into_owned());
    let source = if parsed.geographic {
        MapSource {
            file: base,
            format: "lanelet2-osm".into(),
            origin: Some([lat, lon]),
            zone: Some(format!(
                "{}{}",
                zone.number,
                if zone.north { 'N' } else { 'S' }
            )),
        }
    } else {
        MapSource {
            file: base,
            format: "lanelet2-osm-xy".into(),
            origin: None,
            zone: None,
        }
    };
    let name = opts.name.clone().unwrap_or_else(|| default_name(file));
    let (doc, report) = road::build(file, &topo, name, opts.speed_limit_mps, source)?;
    let body = doc.to_toml().map_err(|e| ImportError::Map {
        file: file.to_string(),
        message: format!("cannot write the map: {e}"),
    })?;
    let text = format!(
        "# Imported by `rulesim map import` from {} ({} lanelets; one lane per lanelet, ids\n# from the lanelets' names or ll<relation id>). Format: rulesim-schemas' `map` module.\n{body}",
        file, report.lanelets
    );
    // what was written must build a road
    let map = MapFile::parse(&SourceText::new(file.to_string(), text.clone())).map_err(|e| {
        ImportError::Map {
            file: file.to_string(),
            message: format!("the imported map does not parse (a bug): {e}"),
        }
    })?;
    rulesim_world::Road::from_map(&map).map_err(|e| ImportError::Map {
        file: file.to_string(),
        message: format!("the imported road is not usable: {}", e.message),
    })?;
    Ok(Imported { doc, text, report })
}

#[cfg(test)]
mod tests;
