//! The road map file format (TOML, `format = "rulesim-map"`, `version = 1`).
//!
//! ```toml
//! format = "rulesim-map"
//! version = 1
//! name = "merging_mt"
//! speed_limit_mps = 13.89
//! # the drivable area: one simple polygon, counter-clockwise or clockwise, in metres
//! drivable_area = [[0.0, 1.4], [125.0, 1.4], ...]
//! # where the merge completes (end of the taper); projected onto every corridor
//! merge_point = [70.0, 0.0]
//!
//! [[lanes]]
//! id = "left"                      # unique, [a-z0-9_]+
//! centerline = [[0.0, 0.0], [70.0, 0.0]]   # at least 2 points, in driving direction
//! widths = [2.8, 2.8]              # lane width at each centerline point (>= 0), linear between
//! right = "right"                  # optional neighbour ids (same direction of travel)
//! successors = ["down"]            # lanes that continue this one (at most one)
//! exit = false                     # true: vehicles leave the map at this lane's end;
//!                                  # false with no successor: the lane ends (vehicles must merge)
//! lanelet = 1200                   # optional: the Lanelet2 lanelet it was imported from
//! ```
//!
//! A map imported from Lanelet2 (`rulesim map import`) also carries where it came from:
//!
//! ```toml
//! [source]
//! file = "DR_DEU_Merging_MT.osm"
//! format = "lanelet2-osm"          # or "lanelet2-osm-xy" for .osm_xy copies (local x/y)
//! origin = [0.0, 0.0]              # lat, lon of the projection origin (UTM zone of it)
//! zone = "31N"
//! ```

use serde::{Deserialize, Serialize};
use serde_spanned::Spanned;

use crate::source::{FormatError, SourceText, check_header};

/// The format tag every map file carries.
pub const MAP_FORMAT: &str = "rulesim-map";
/// The map format version this build reads.
pub const MAP_VERSION: u32 = 1;

/// A parsed map file (not yet validated geometrically; see `rulesim-world`'s road builder).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapFile {
    /// Must be `"rulesim-map"`.
    pub format: Spanned<String>,
    /// Must be 1.
    pub version: Spanned<u32>,
    /// A short name.
    pub name: String,
    /// Speed limit in m/s.
    pub speed_limit_mps: Spanned<f64>,
    /// The drivable area polygon, `[x, y]` points in metres.
    pub drivable_area: Spanned<Vec<[f64; 2]>>,
    /// The merge point (end of the taper), if the map has a merge.
    #[serde(default)]
    pub merge_point: Option<Spanned<[f64; 2]>>,
    /// The lanes.
    pub lanes: Vec<Spanned<LaneSpec>>,
    /// Where an imported map came from (not read by the road builder).
    #[serde(default)]
    pub source: Option<MapSource>,
}

/// Where an imported map came from.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MapSource {
    /// The file it was imported from (its name).
    pub file: String,
    /// `lanelet2-osm` (lat/lon nodes, projected) or `lanelet2-osm-xy` (local x/y nodes).
    pub format: String,
    /// The projection origin, `[lat, lon]` in degrees, for projected maps.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub origin: Option<[f64; 2]>,
    /// The UTM zone all nodes were projected into (`31N`), for projected maps.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zone: Option<String>,
}

/// One lane of a map file.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct LaneSpec {
    /// Unique lane id.
    pub id: String,
    /// Centerline points in driving direction.
    pub centerline: Vec<[f64; 2]>,
    /// Lane width at each centerline point.
    pub widths: Vec<f64>,
    /// Left neighbour lane id.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub left: Option<String>,
    /// Right neighbour lane id.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub right: Option<String>,
    /// Lanes continuing this one.
    #[serde(default)]
    pub successors: Vec<String>,
    /// Vehicles leave the map at the end of this lane.
    #[serde(default)]
    pub exit: bool,
    /// The Lanelet2 lanelet this lane was imported from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lanelet: Option<i64>,
}

impl MapFile {
    /// Parses a map file's text, checking the format tag and version.
    pub fn parse(src: &SourceText) -> Result<MapFile, FormatError> {
        let map: MapFile =
            toml::from_str(&src.text).map_err(|e| FormatError::from_toml(src, &e))?;
        check_header(src, &map.format, &map.version, MAP_FORMAT, MAP_VERSION)?;
        Ok(map)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const OK: &str = r#"
format = "rulesim-map"
version = 1
name = "t"
speed_limit_mps = 13.0
drivable_area = [[0.0, -1.0], [10.0, -1.0], [10.0, 1.0], [0.0, 1.0]]
[[lanes]]
id = "a"
centerline = [[0.0, 0.0], [10.0, 0.0]]
widths = [2.0, 2.0]
exit = true
"#;

    #[test]
    fn parses_a_minimal_map() {
        let m = MapFile::parse(&SourceText::new("m.toml", OK)).unwrap();
        assert_eq!(m.lanes.len(), 1);
        assert!(m.lanes[0].get_ref().exit);
        assert!(m.merge_point.is_none());
    }

    #[test]
    fn wrong_version_names_the_line() {
        let t = OK.replace("version = 1", "version = 7");
        let e = MapFile::parse(&SourceText::new("m.toml", t)).unwrap_err();
        assert_eq!(e.at.unwrap().line, 3);
        assert!(
            e.message.contains("unsupported rulesim-map version 7"),
            "{e}"
        );
    }

    #[test]
    fn unknown_field_is_rejected_with_position() {
        let t = OK.replace("exit = true", "exit = true\nwidht = 3.0");
        let e = MapFile::parse(&SourceText::new("m.toml", t)).unwrap_err();
        assert!(e.message.contains("unknown field `widht`"), "{e}");
        assert_eq!(e.at.unwrap().line, 12);
    }
}
