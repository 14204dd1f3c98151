//! `rulesim-lanelet2`: Lanelet2 maps (the INTERACTION dataset's OSM-XML) in and out of rulesim.
//!
//! Owns: reading OSM-XML with byte-exact positions ([`osm`]), the UTM projection Lanelet2's
//! `UtmProjector` uses ([`utm`]), lanelets and their topology ([`lanelets`]), the conversion to
//! a rulesim map ([`road`]: one lane per lanelet, exits, lane ends, the merge point, the
//! drivable area as the lanelets' union), and the reverse: writing a rulesim map as Lanelet2
//! in INTERACTION's conventions ([`export`]). The format is [`Lanelet2`], a row of
//! `rulesim_engine::maps::FORMATS` (every map reader reaches it through that table); the
//! conventions, the map writer and the error are every importer's (`rulesim-mapkit`).
//!
//! May depend on: `rulesim-mapkit` (the importers' shared pieces), `rulesim-schemas` (the map
//! format), `rulesim-world` (plane geometry). No clock, no hashed iteration; pure functions of
//! the file's text and the options.

pub mod export;
pub mod lanelets;
pub mod osm;
pub mod road;
pub mod utm;

use std::path::Path;

use rulesim_mapkit::{FormatOption, FormatOptions, Import, MapFormat};
use rulesim_schemas::map::MapSource;

pub use export::{ExportError, ExportOptions, export};
pub use rulesim_mapkit::{ImportError, MapDoc, Report, default_name};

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
            speed_limit_mps: rulesim_mapkit::DEFAULT_SPEED_LIMIT_MPS,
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
    let header = format!(
        "# Imported by `rulesim map import` from {} ({} lanelets; one lane per lanelet, ids\n# from the lanelets' names or ll<relation id>). Format: rulesim-schemas' `map` module.\n",
        file, report.lanelets
    );
    let text = rulesim_mapkit::finish(file, &header, &doc)?;
    Ok(Imported { doc, text, report })
}

/// The Lanelet2 format: `.osm` files (lat/lon nodes, projected) and `.osm_xy` copies (x/y).
#[derive(Debug, Clone, Copy, Default)]
pub struct Lanelet2;

impl MapFormat for Lanelet2 {
    fn name(&self) -> &'static str {
        "Lanelet2"
    }

    fn files(&self) -> &'static str {
        "Lanelet2 OSM-XML: .osm (lat/lon), .osm_xy (x/y)"
    }

    fn sniff(&self, path: &Path, _text: &str) -> bool {
        rulesim_mapkit::has_extension(path, &["osm", "osm_xy"])
    }

    fn options(&self) -> &'static [FormatOption] {
        &[FormatOption::Origin]
    }

    fn import(&self, file: &str, text: &str, opts: &FormatOptions) -> Result<Import, ImportError> {
        let defaults = ImportOptions::default();
        let im = import(
            file,
            text,
            &ImportOptions {
                origin: opts.origin.unwrap_or(defaults.origin),
                name: opts.name.clone(),
                speed_limit_mps: opts.speed_limit_mps.unwrap_or(defaults.speed_limit_mps),
            },
        )?;
        let r = &im.report;
        let skipped: Vec<String> = r.skipped.iter().map(|(k, n)| format!("{n} {k}")).collect();
        let summary = format!(
            "imported {} lanelets as {} lanes in {} corridors ({} exits, {} lane ends), merge point {}; skipped {} relations{}",
            r.lanelets,
            im.doc.lanes.len(),
            r.corridors,
            r.exits,
            r.lane_ends,
            r.merge_point
                .map_or_else(|| "none".to_string(), |m| format!("({}, {})", m[0], m[1])),
            r.skipped.values().sum::<u32>(),
            if skipped.is_empty() {
                String::new()
            } else {
                format!(" ({})", skipped.join(", "))
            },
        );
        Ok(Import {
            text: im.text,
            summary,
            notes: im.report.notes,
        })
    }
}

#[cfg(test)]
mod tests;
