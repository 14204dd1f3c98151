//! `rulesim-commonroad`: CommonRoad XML scenarios (formats 2018b and 2020a, as commonroad-io
//! 2024.3 reads them) into rulesim: the lanelet network as a rulesim map, the dynamic
//! obstacles as a recording.
//!
//! Owns: reading the XML with element positions ([`read`]), the lanelet network to a rulesim
//! road ([`network`]: centre lines and widths from the bounds, successors, neighbours by the
//! adjacency's driving direction and the line markings, lanelet types, speed limits from the
//! traffic signs ([`signs`]), exits, lane ends and merge points, the drivable area as the
//! lanelets' union, and what a rulesim road cannot hold dropped with a note), and the
//! obstacles as a recording at the scenario's own step and resampled onto the INTERACTION
//! track format's 10 Hz frames ([`obstacles`]). The format is [`CommonRoadFormat`], a row of
//! `rulesim_engine::maps::FORMATS`: an `.xml` file whose root element is `<commonRoad>`.
//!
//! May depend on: `rulesim-mapkit` (the conventions, the writer, XML reading with positions and
//! the error every importer shares), `rulesim-schemas` (the map format), `rulesim-world` (plane
//! geometry, the track type). No clock, no hashed iteration, no I/O; pure functions of the
//! file's text and the options.

pub mod network;
pub mod obstacles;
pub mod read;
pub mod signs;

use std::path::Path;

use rulesim_mapkit::{FormatOption, FormatOptions, Import, MapDoc, MapFormat};

pub use network::Report;
pub use obstacles::{Recording, Vehicle, VehicleState};
pub use read::{CommonRoad, parse};
pub use rulesim_mapkit::ImportError;

/// How to import.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ImportOptions {
    /// The map's name (default: the file's stem, lower-cased, `[a-z0-9_]`).
    pub name: Option<String>,
    /// The map's speed limit (m/s); default: the highest lane's, else 50 km/h.
    pub speed_limit_mps: Option<f64>,
    /// The merge point to write instead of the computed one.
    pub merge_point: Option<[f64; 2]>,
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

/// True for a text that is a CommonRoad file by its root element.
pub fn is_commonroad(text: &str) -> bool {
    rulesim_mapkit::root_element_name(text) == Some("commonRoad")
}

/// Imports the lanelet network of a CommonRoad text (`file` names it in messages and in the
/// map's source).
pub fn import(file: &str, text: &str, opts: &ImportOptions) -> Result<Imported, ImportError> {
    if let Some(v) = opts.speed_limit_mps
        && !(v.is_finite() && v > 0.0)
    {
        return Err(ImportError::Options(format!(
            "speed limit {v}: expected a finite number > 0"
        )));
    }
    let cr = parse(file, text)?;
    let name = opts
        .name
        .clone()
        .unwrap_or_else(|| rulesim_mapkit::default_name(file));
    let (mut doc, report) = network::build(file, &cr, name, opts.speed_limit_mps)?;
    if let Some([x, y]) = opts.merge_point {
        if !(x.is_finite() && y.is_finite()) {
            return Err(ImportError::Options(format!(
                "merge point {x},{y}: expected finite coordinates"
            )));
        }
        doc.merge_point = Some([rulesim_mapkit::r4(x), rulesim_mapkit::r4(y)]);
    }
    let header = format!(
        "# Imported by `rulesim map import` from {file}\n# (CommonRoad {}, {}: {} lanelets, {} as lanes l<lanelet id>). Format: rulesim-schemas' `map` module.\n",
        cr.version,
        if cr.benchmark.is_empty() {
            "no benchmark id"
        } else {
            &cr.benchmark
        },
        report.lanelets,
        report.lanes
    );
    let text = rulesim_mapkit::finish(file, &header, &doc)?;
    Ok(Imported { doc, text, report })
}

/// The recording of a CommonRoad text's dynamic obstacles (`file` names it in messages).
pub fn recording(file: &str, text: &str) -> Result<Recording, ImportError> {
    Ok(Recording::of(&parse(file, text)?))
}

fn counts(m: &std::collections::BTreeMap<String, u32>) -> String {
    if m.is_empty() {
        return "nothing".into();
    }
    m.iter()
        .map(|(k, n)| format!("{n} {k}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The CommonRoad format: `.xml` files whose root element is `<commonRoad>` (and every `.xml`
/// file no format before it in the table claims, so that a truncated one is refused by this
/// importer with its line).
#[derive(Debug, Clone, Copy, Default)]
pub struct CommonRoadFormat;

impl MapFormat for CommonRoadFormat {
    fn name(&self) -> &'static str {
        "CommonRoad"
    }

    fn files(&self) -> &'static str {
        "CommonRoad XML: .xml (2018b, 2020a)"
    }

    fn sniff(&self, path: &Path, text: &str) -> bool {
        is_commonroad(text)
            || (rulesim_mapkit::has_extension(path, &["xml"])
                && rulesim_mapkit::root_element_name(text).is_none_or(|r| r == "commonRoad"))
    }

    fn options(&self) -> &'static [FormatOption] {
        &[FormatOption::MergePoint]
    }

    fn import(&self, file: &str, text: &str, opts: &FormatOptions) -> Result<Import, ImportError> {
        let im = import(
            file,
            text,
            &ImportOptions {
                name: opts.name.clone(),
                speed_limit_mps: opts.speed_limit_mps,
                merge_point: opts.merge_point,
            },
        )?;
        let r = &im.report;
        let summary = format!(
            "imported {} lanelets as {} lanes in {} corridors ({} exits, {} lane ends), merge point {}, {} lanes with a speed limit; dropped {}; skipped {}",
            r.lanelets,
            r.lanes,
            r.corridors,
            r.exits,
            r.lane_ends,
            im.doc
                .merge_point
                .map_or_else(|| "none".to_string(), |m| format!("({}, {})", m[0], m[1])),
            r.speed_limits,
            counts(&r.dropped),
            counts(&r.skipped),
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
