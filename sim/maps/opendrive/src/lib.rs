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
//! The format is [`OpenDrive`], a row of `rulesim_engine::maps::FORMATS`.
//!
//! May depend on: `rulesim-mapkit` (the conventions, the writer, XML reading with positions and
//! the error every importer shares), `rulesim-schemas` (the map format), `rulesim-world` (plane
//! geometry). No clock, no hashed iteration, no I/O; pure functions of the file's text and the
//! options.

pub mod convert;
pub mod geometry;
pub mod xodr;

use std::path::Path;

use rulesim_mapkit::{FormatOption, FormatOptions, Import, MapDoc, MapFormat};

pub use convert::Report;

/// Why an OpenDRIVE file could not be imported: the type every importer shares (file, element,
/// line and column).
pub use rulesim_mapkit::ImportError;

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
    let header = format!(
        "# Imported by `rulesim map import` from {file}\n# (OpenDRIVE: {} roads, {} driving lanes as lanes r<road>_s<section>_<m|p><lane id>);\n# {offset};\n# {merge}. Format: rulesim-schemas' `map` module.\n",
        report.roads, report.lanes
    );
    let text = rulesim_mapkit::finish(file, &header, &doc)?;
    Ok(Imported { doc, text, report })
}

fn point(p: Option<[f64; 2]>) -> String {
    p.map_or_else(|| "none".to_string(), |m| format!("({}, {})", m[0], m[1]))
}

/// The summary line of an import: what became lanes, the frame, the merge point, the centre
/// line points per lane.
fn summary(im: &Imported) -> String {
    let r = &im.report;
    let skipped: Vec<String> = r.skipped.iter().map(|(k, n)| format!("{n} {k}")).collect();
    let points: Vec<String> = r.points.iter().map(|(id, n)| format!("{id} {n}")).collect();
    format!(
        "imported {} roads, {} driving lanes as {} lanes in {} corridors ({} exits, {} lane ends), merge point {}{}; header offset {}; skipped {}; centre line points: {}; drivable area {} points",
        r.roads,
        r.lanes,
        im.doc.lanes.len(),
        r.corridors,
        r.exits,
        r.lane_ends,
        point(r.merge_point),
        match (r.merge_point, r.computed_merge_point) {
            (Some(m), Some(c)) if m != c => format!(" (given; computed {})", point(Some(c))),
            _ => String::new(),
        },
        r.header_offset.map_or_else(
            || "not applied".to_string(),
            |o| format!("({}, {}, hdg {}) applied", o.x, o.y, o.hdg)
        ),
        if skipped.is_empty() {
            "nothing".to_string()
        } else {
            skipped.join(", ")
        },
        points.join(", "),
        r.area_points,
    )
}

/// The OpenDRIVE format: `.xodr` files, or `.xml` files whose root element is `<OpenDRIVE>`.
#[derive(Debug, Clone, Copy, Default)]
pub struct OpenDrive;

impl MapFormat for OpenDrive {
    fn name(&self) -> &'static str {
        "OpenDRIVE"
    }

    fn files(&self) -> &'static str {
        "OpenDRIVE: .xodr"
    }

    fn sniff(&self, path: &Path, text: &str) -> bool {
        rulesim_mapkit::has_extension(path, &["xodr"])
            || (rulesim_mapkit::has_extension(path, &["xml"])
                && rulesim_mapkit::root_element_name(text) == Some("OpenDRIVE"))
    }

    fn options(&self) -> &'static [FormatOption] {
        &[FormatOption::MergePoint, FormatOption::IgnoreHeaderOffset]
    }

    fn import(&self, file: &str, text: &str, opts: &FormatOptions) -> Result<Import, ImportError> {
        let im = import(
            file,
            text,
            &ImportOptions {
                name: opts.name.clone(),
                speed_limit_mps: opts.speed_limit_mps,
                header_offset: !opts.ignore_header_offset,
                merge_point: opts.merge_point,
            },
        )?;
        Ok(Import {
            summary: summary(&im),
            text: im.text,
            notes: im.report.notes,
        })
    }
}

#[cfg(test)]
mod tests;
