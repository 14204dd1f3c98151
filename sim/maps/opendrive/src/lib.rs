//! `rulesim-opendrive`: OpenDRIVE maps (`.xodr`, such as BARK's version of the paper's
//! `DR_DEU_Merging_MT` map) into rulesim.
//!
//! Owns: reading OpenDRIVE XML with element positions ([`xodr`]), the reference line of the
//! plan view (lines, arcs, spirals, `poly3`, `paramPoly3`: [`geometry`]), and the conversion to
//! a rulesim map ([`convert`]): lane offsets, lane sections and width polynomials sampled and
//! simplified into one rulesim lane per driving lane and section, successors through lane and
//! road links, neighbours, the drivable area as the union of the roads' outer borders
//! (shoulders and borders included), exits, lane ends and the merge point by the conventions the
//! Lanelet2 importer uses (its `road` module, which both importers share, with the map writer
//! `MapDoc`).
//!
//! The header's `<offset>` is applied by default (`ImportOptions::header_offset`), as BARK's
//! reader did when the paper ran: bark 15b67601 (May 2020),
//! `bark/runtime/commons/xodr_parser.py` lines 297-303 call `PlanView::ApplyOffsetTransform(x,
//! y, hdg)`, which rotates the reference line by `hdg` and then translates it by `(x, y)`
//! (`bark/world/opendrive/plan_view.cpp` lines 107-113); BARK's merge point (966, 1008) is in
//! that frame. Readers that ignore the offset (pyxodr, most tools) see the file's own
//! coordinates: `header_offset = false` (`--ignore-header-offset`). `laneOffset` is applied as
//! the standard says; BARK's reader of that time did not read it (it came with bark faca4dfa,
//! Nov 2020, added to the widths of lanes ±1, with the file's header offset changed to
//! y = -0.9 in 01c0a910 to keep the lanes about where they were), so on the bundled map BARK's
//! lanes lie the lane offset, 0.5 m, to the right of these.
//!
//! May depend on: `rulesim-schemas` (the map format), `rulesim-world` (plane geometry and the
//! road builder, to validate what it writes), `rulesim-lanelet2` (the conventions and the
//! writer both importers share, XML reading with positions). No clock, no hashed iteration, no
//! I/O; pure functions of the file's text and the options.

pub mod convert;
pub mod geometry;
pub mod xodr;

use std::path::Path;

use rulesim_lanelet2::MapDoc;
use rulesim_schemas::SourceText;
use rulesim_schemas::map::MapFile;

pub use convert::Report;

/// Why an OpenDRIVE file could not be imported: the type both importers share (file, element,
/// line and column).
pub use rulesim_lanelet2::ImportError;

/// How to import.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportOptions {
    /// The map's name (default: the file's stem, lower-cased, `[a-z0-9_]`).
    pub name: Option<String>,
    /// The speed limit (m/s); default: the file's first `<speed max>`, else 50 km/h.
    pub speed_limit_mps: Option<f64>,
    /// Apply the header's `<offset>` as BARK does (the default); false keeps the file's own
    /// coordinates, as pyxodr does.
    pub header_offset: bool,
    /// The merge point to write instead of the computed one (in the output frame).
    pub merge_point: Option<[f64; 2]>,
}

impl Default for ImportOptions {
    fn default() -> Self {
        ImportOptions {
            name: None,
            speed_limit_mps: None,
            header_offset: true,
            merge_point: None,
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

/// True for the file names OpenDRIVE maps come in (`.xodr`).
pub fn is_opendrive_path(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("xodr"))
}

/// Imports an OpenDRIVE text (`file` names it in messages and in the map's source).
pub fn import(file: &str, text: &str, opts: &ImportOptions) -> Result<Imported, ImportError> {
    if let Some(v) = opts.speed_limit_mps
        && !(v.is_finite() && v > 0.0)
    {
        return Err(ImportError::Options(format!(
            "speed limit {v}: expected a finite number > 0"
        )));
    }
    if let Some([x, y]) = opts.merge_point
        && !(x.is_finite() && y.is_finite())
    {
        return Err(ImportError::Options(format!(
            "merge point {x},{y}: expected finite coordinates"
        )));
    }
    let parsed = xodr::parse(file, text)?;
    let (doc, report) = convert::build(file, &parsed, opts)?;
    let body = doc
        .to_toml()
        .map_err(|e| ImportError::map(file, format!("cannot write the map: {e}")))?;
    let offset = match report.header_offset {
        Some(o) => format!(
            "header offset x = {}, y = {}, hdg = {} applied (as BARK does)",
            o.x, o.y, o.hdg
        ),
        None if parsed.offset.is_some() => "header offset not applied".into(),
        None => "no header offset".into(),
    };
    let merge = match (opts.merge_point, report.computed_merge_point) {
        (Some(_), Some(c)) => format!("merge point given (computed: {}, {})", c[0], c[1]),
        (Some(_), None) => "merge point given (none computed)".into(),
        (None, _) => "merge point computed".into(),
    };
    let text = format!(
        "# Imported by `rulesim map import` from {file}\n# (OpenDRIVE: {} roads, {} driving lanes as lanes r<road>_s<section>_<m|p><lane id>);\n# {offset};\n# {merge}. Format: rulesim-schemas' `map` module.\n{body}",
        report.roads, report.lanes
    );
    // what was written must build a road
    let map = MapFile::parse(&SourceText::new(file.to_string(), text.clone())).map_err(|e| {
        ImportError::map(
            file,
            format!("the imported map does not parse (a bug): {e}"),
        )
    })?;
    rulesim_world::Road::from_map(&map).map_err(|e| {
        ImportError::map(
            file,
            format!("the imported road is not usable: {}", e.message),
        )
    })?;
    Ok(Imported { doc, text, report })
}

#[cfg(test)]
mod tests;
