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
//! lanelet = 1200                   # optional: the Lanelet2 or CommonRoad lanelet it was imported from
//! ```
//!
//! Optional lane fields that CommonRoad maps carry (`rulesim map import X.xml`); each is left
//! out when absent, so maps without them read and write as before:
//!
//! ```toml
//! adjacent_left = "l12"            # a same-direction neighbour across a line that forbids lane
//! adjacent_right = "l14"           # changes (not a lane-change target; `left`/`right` are)
//! types = ["mainCarriageWay", "interstate"]   # CommonRoad's laneletType names (`LaneType`)
//! speed_limit_mps = 22.22          # this lane's limit (the map's `speed_limit_mps` is the highest)
//! left_line = "dashed"             # the line markings of its bounds (`LineMarking`)
//! right_line = "broad_solid"
//! merge_point = [120.0, 3.5]       # on a lane that ends, in a map with several lane ends: where
//!                                  # its merge completes (the map's `merge_point` is the first)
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
    /// `lanelet2-osm` (lat/lon nodes, projected), `lanelet2-osm-xy` (local x/y nodes),
    /// `opendrive`, `commonroad-2018b` or `commonroad-2020a`.
    pub format: String,
    /// The projection origin, `[lat, lon]` in degrees, for projected maps.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub origin: Option<[f64; 2]>,
    /// The UTM zone all nodes were projected into (`31N`), for projected maps.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zone: Option<String>,
}

/// One lane of a map file.
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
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
    /// The Lanelet2 or CommonRoad lanelet this lane was imported from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lanelet: Option<i64>,
    /// A same-direction neighbour on the left across a line that forbids lane changes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub adjacent_left: Option<String>,
    /// A same-direction neighbour on the right across a line that forbids lane changes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub adjacent_right: Option<String>,
    /// The lane's types (CommonRoad's lanelet types).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub types: Vec<LaneType>,
    /// This lane's speed limit (m/s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_limit_mps: Option<f64>,
    /// The line marking of its left bound.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub left_line: Option<LineMarking>,
    /// The line marking of its right bound.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub right_line: Option<LineMarking>,
    /// On a lane that ends, in a map with several lane ends: where its merge completes (its end
    /// projected onto the corridor beside it; the map's `merge_point` is the first lane end's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub merge_point: Option<[f64; 2]>,
}

/// A unit enum written as its names (both ways, one table): `NAMES`, `name`, `parse`, and
/// serde through the names.
macro_rules! named_enum {
    ($(#[$m:meta])* $name:ident, $what:literal { $($(#[$vm:meta])* $v:ident = $s:literal,)* }) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
        pub enum $name {
            $($(#[$vm])* $v,)*
        }

        impl $name {
            /// Every name, in declaration order.
            pub const NAMES: &[&str] = &[$($s,)*];

            /// Its name in files.
            pub fn name(self) -> &'static str {
                match self {
                    $($name::$v => $s,)*
                }
            }

            /// The value of a name (`None` for no name of it).
            pub fn parse(s: &str) -> Option<Self> {
                match s {
                    $($s => Some($name::$v),)*
                    _ => None,
                }
            }
        }

        impl Serialize for $name {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                s.serialize_str(self.name())
            }
        }

        impl<'de> Deserialize<'de> for $name {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                let s = String::deserialize(d)?;
                Self::parse(&s).ok_or_else(|| {
                    serde::de::Error::custom(format!(
                        "unknown {} `{s}`, expected one of {}",
                        $what,
                        Self::NAMES.join(", ")
                    ))
                })
            }
        }
    };
}

named_enum! {
    /// A lane's type: CommonRoad's lanelet types (commonroad-io 2024.3 `LaneletType`), by their
    /// names in CommonRoad files.
    LaneType, "lane type" {
        /// `urban`.
        Urban = "urban",
        /// `country`.
        Country = "country",
        /// `highway`.
        Highway = "highway",
        /// `driveWay`.
        DriveWay = "driveWay",
        /// `mainCarriageWay`.
        MainCarriageWay = "mainCarriageWay",
        /// `accessRamp`.
        AccessRamp = "accessRamp",
        /// `exitRamp`.
        ExitRamp = "exitRamp",
        /// `shoulder`.
        Shoulder = "shoulder",
        /// `busLane`.
        BusLane = "busLane",
        /// `busStop`.
        BusStop = "busStop",
        /// `bicycleLane`.
        BicycleLane = "bicycleLane",
        /// `sidewalk`.
        Sidewalk = "sidewalk",
        /// `crosswalk`.
        Crosswalk = "crosswalk",
        /// `interstate`.
        Interstate = "interstate",
        /// `intersection`.
        Intersection = "intersection",
        /// `border`.
        Border = "border",
        /// `parking`.
        Parking = "parking",
        /// `restricted` (cars not allowed).
        Restricted = "restricted",
        /// `restricted_area` (no vehicles).
        RestrictedArea = "restricted_area",
        /// `unknown`.
        Unknown = "unknown",
    }
}

named_enum! {
    /// The marking of a lane's bound: CommonRoad's line markings (commonroad-io 2024.3
    /// `LineMarking`), by their names in CommonRoad files.
    LineMarking, "line marking" {
        /// `dashed`.
        Dashed = "dashed",
        /// `solid`.
        Solid = "solid",
        /// `solid_solid`.
        SolidSolid = "solid_solid",
        /// `dashed_dashed`.
        DashedDashed = "dashed_dashed",
        /// `solid_dashed`: solid on the line's left, dashed on its right (in the lane's
        /// direction).
        SolidDashed = "solid_dashed",
        /// `dashed_solid`: dashed on the line's left, solid on its right.
        DashedSolid = "dashed_solid",
        /// `curb`.
        Curb = "curb",
        /// `lowered_curb`.
        LoweredCurb = "lowered_curb",
        /// `broad_dashed`.
        BroadDashed = "broad_dashed",
        /// `broad_solid`.
        BroadSolid = "broad_solid",
        /// `unknown`.
        Unknown = "unknown",
        /// `no_marking`.
        NoMarking = "no_marking",
    }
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
    fn commonroad_lane_fields_are_optional_and_checked() {
        let t = OK.replace(
            "exit = true",
            "exit = true\ntypes = [\"mainCarriageWay\", \"interstate\"]\nspeed_limit_mps = 22.22\nleft_line = \"broad_dashed\"\nadjacent_right = \"b\"\nmerge_point = [1.0, 2.0]",
        );
        let m = MapFile::parse(&SourceText::new("m.toml", t)).unwrap();
        let l = m.lanes[0].get_ref();
        assert_eq!(l.types, [LaneType::MainCarriageWay, LaneType::Interstate]);
        assert_eq!(l.speed_limit_mps, Some(22.22));
        assert_eq!(l.left_line, Some(LineMarking::BroadDashed));
        assert_eq!(l.right_line, None);
        assert_eq!(l.adjacent_right.as_deref(), Some("b"));
        assert_eq!(l.merge_point, Some([1.0, 2.0]));
        // absent: the minimal map has none of them
        let m = MapFile::parse(&SourceText::new("m.toml", OK)).unwrap();
        assert!(m.lanes[0].get_ref().types.is_empty());
        let t = OK.replace("exit = true", "exit = true\ntypes = [\"motorway\"]");
        let e = MapFile::parse(&SourceText::new("m.toml", t)).unwrap_err();
        assert!(e.message.contains("unknown lane type `motorway`"), "{e}");
        assert_eq!(e.at.unwrap().line, 12);
    }

    #[test]
    fn names_round_trip() {
        for n in LaneType::NAMES {
            assert_eq!(LaneType::parse(n).unwrap().name(), *n);
        }
        for n in LineMarking::NAMES {
            assert_eq!(LineMarking::parse(n).unwrap().name(), *n);
        }
        assert_eq!(LaneType::parse("Urban"), None);
    }

    #[test]
    fn unknown_field_is_rejected_with_position() {
        let t = OK.replace("exit = true", "exit = true\nwidht = 3.0");
        let e = MapFile::parse(&SourceText::new("m.toml", t)).unwrap_err();
        assert!(e.message.contains("unknown field `widht`"), "{e}");
        assert_eq!(e.at.unwrap().line, 12);
    }
}
