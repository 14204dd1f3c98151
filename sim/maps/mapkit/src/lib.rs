//! `rulesim-mapkit`: what every map importer of rulesim shares, so that a map format is one
//! crate and one table row (docs/ARCHITECTURE.md, "Adding a map format").
//!
//! Owns: the plug-in trait [`MapFormat`] with its options and result ([`format`]), the import
//! error every format returns ([`ImportError`]), XML reading with element positions ([`xml`]),
//! polyline simplification with the importers' centre-line tolerance ([`lines`]), the
//! conventions that turn an importer's lanes ([`LaneIn`]) into a rulesim road (one successor
//! per lane, exits, lane ends, corridor order, the merge point, the drivable area as the union
//! of the lanes' outlines: [`conventions`]) and the map writer ([`MapDoc`]). The formats are
//! the other crates under `sim/maps/`; their table is `rulesim_engine::maps::FORMATS`.
//!
//! May depend on: `rulesim-schemas` (the map format), `rulesim-world` (plane geometry and the
//! road builder, to validate what an importer writes). No clock, no hashed iteration, no I/O.

pub mod conventions;
pub mod doc;
pub mod error;
pub mod format;
pub mod lines;
pub mod xml;

pub use conventions::{
    Arranged, CLOSED_END_WIDTH_M, DEFAULT_SPEED_LIMIT_MPS, LaneIn, Report, arrange,
    pick_successors, pt, r4, union_outline, valid_id,
};
pub use doc::MapDoc;
pub use error::ImportError;
pub use format::{
    FormatOption, FormatOptions, Import, MapFormat, default_name, finish, has_extension,
};
pub use lines::{CENTERLINE_TOLERANCE_M, dist_to, simplify, simplify_by, simplify_with_widths};
pub use xml::{Pos, pos_of, read_xml, root_element_name, xml_document};
