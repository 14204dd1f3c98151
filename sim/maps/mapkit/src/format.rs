//! A map format as a plug-in: the [`MapFormat`] trait every importer crate implements once,
//! the options an import may be given ([`FormatOptions`], [`FormatOption`]) and what it returns
//! ([`Import`]). The table of formats is `rulesim_engine::maps::FORMATS`; the engine's map door
//! and `rulesim map import` read it and nothing else.

use std::path::Path;

use rulesim_schemas::SourceText;
use rulesim_schemas::map::MapFile;

use crate::{ImportError, MapDoc};

/// The options of an import. `name` and `speed_limit_mps` every format reads; the others only
/// the formats that list them in [`MapFormat::options`] (the command line refuses the rest).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FormatOptions {
    /// The map's name (default: the file's stem, [`default_name`]).
    pub name: Option<String>,
    /// The speed limit (m/s) instead of the format's own default.
    pub speed_limit_mps: Option<f64>,
    /// Lanelet2: the projection origin `(lat, lon)` in degrees.
    pub origin: Option<(f64, f64)>,
    /// The merge point to write instead of the computed one (in the output frame).
    pub merge_point: Option<[f64; 2]>,
    /// OpenDRIVE: keep the file's own coordinates instead of applying the header's offset.
    pub ignore_header_offset: bool,
}

/// An option only some formats read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FormatOption {
    /// [`FormatOptions::origin`], `--origin LAT,LON`.
    Origin,
    /// [`FormatOptions::merge_point`], `--merge-point X,Y`.
    MergePoint,
    /// [`FormatOptions::ignore_header_offset`], `--ignore-header-offset`.
    IgnoreHeaderOffset,
}

impl FormatOption {
    /// The command line's flag for it.
    pub fn flag(self) -> &'static str {
        match self {
            FormatOption::Origin => "--origin",
            FormatOption::MergePoint => "--merge-point",
            FormatOption::IgnoreHeaderOffset => "--ignore-header-offset",
        }
    }

    /// The format-specific options `opts` sets.
    pub fn set_in(opts: &FormatOptions) -> Vec<FormatOption> {
        let mut set = Vec::new();
        if opts.origin.is_some() {
            set.push(FormatOption::Origin);
        }
        if opts.merge_point.is_some() {
            set.push(FormatOption::MergePoint);
        }
        if opts.ignore_header_offset {
            set.push(FormatOption::IgnoreHeaderOffset);
        }
        set
    }
}

/// What an import made: the rulesim map text and what to tell the user.
#[derive(Debug, Clone)]
pub struct Import {
    /// The rulesim map file's text (a comment header, then the map), checked to build a road.
    pub text: String,
    /// One line: what became lanes, what was skipped (the command line appends where it wrote).
    pub summary: String,
    /// What rulesim's road cannot express and what was dropped, one note each.
    pub notes: Vec<String>,
}

/// A map format rulesim imports: one crate implements it, and one row of
/// `rulesim_engine::maps::FORMATS` makes every map reader accept its files (docs/ARCHITECTURE.md,
/// "Adding a map format").
pub trait MapFormat: Sync {
    /// Its name in messages (`Lanelet2`, `OpenDRIVE`, `CommonRoad`).
    fn name(&self) -> &'static str;

    /// The files it reads, for help texts and messages (`.osm (lat/lon), .osm_xy (x/y)`).
    fn files(&self) -> &'static str;

    /// Whether the file at `path` with the text `text` is of this format: by its name, by its
    /// content (the root element of an `.xml` file), or both. A truncated file of the format
    /// must still be claimed, so that its importer says what is wrong.
    fn sniff(&self, path: &Path, text: &str) -> bool;

    /// The options beyond `name` and `speed_limit_mps` it reads.
    fn options(&self) -> &'static [FormatOption] {
        &[]
    }

    /// Imports the text of a file (`file` names it in messages and in the map's source).
    fn import(&self, file: &str, text: &str, opts: &FormatOptions) -> Result<Import, ImportError>;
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

/// True if `path`'s extension is one of `exts` (ASCII case-insensitive, without the dot).
pub fn has_extension(path: &Path, exts: &[&str]) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| exts.iter().any(|x| e.eq_ignore_ascii_case(x)))
}

/// The text of an imported map: `header` (comment lines, each ending in a newline) and the
/// document, checked to parse as a rulesim map and to build a road, as every importer does
/// before it returns; an error is a bug of the importer (does not parse) or what the road
/// builder refuses.
pub fn finish(file: &str, header: &str, doc: &MapDoc) -> Result<String, ImportError> {
    let body = doc
        .to_toml()
        .map_err(|e| ImportError::map(file, format!("cannot write the map: {e}")))?;
    let text = format!("{header}{body}");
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
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_names_are_lane_ids() {
        assert_eq!(default_name("a/DR_DEU-Merging.osm"), "dr_deu_merging");
        assert_eq!(default_name(""), "imported");
    }

    #[test]
    fn extensions_ignore_case() {
        assert!(has_extension(Path::new("a.XODR"), &["xodr"]));
        assert!(!has_extension(Path::new("a.xodr.toml"), &["xodr"]));
        assert!(!has_extension(Path::new("xodr"), &["xodr"]));
    }

    #[test]
    fn only_the_format_options_that_are_set_are_listed() {
        let mut o = FormatOptions::default();
        assert!(FormatOption::set_in(&o).is_empty());
        o.origin = Some((1.0, 2.0));
        o.ignore_header_offset = true;
        assert_eq!(
            FormatOption::set_in(&o),
            [FormatOption::Origin, FormatOption::IgnoreHeaderOffset]
        );
        assert_eq!(FormatOption::MergePoint.flag(), "--merge-point");
    }
}
