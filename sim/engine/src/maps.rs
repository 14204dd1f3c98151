//! The one door every map reader of rulesim goes through ([`map_source`]), so a map of any
//! format of [`FORMATS`] works wherever a map path does (`--map`, a scenario's `map = "..."`):
//! the file is imported with its importer's default options on the way in, and everything
//! after sees a rulesim map text. `rulesim map import` reads the same table.
//!
//! The table and the dispatch by file name and content; no I/O: the caller reads the file.

use std::path::Path;

use rulesim_schemas::SourceText;

/// Why a map file could not be imported (the type every importer shares).
pub use rulesim_mapkit::ImportError;
pub use rulesim_mapkit::{FormatOption, FormatOptions, Import, MapFormat};

/// The map formats rulesim imports, in the order they are asked whether a file is theirs
/// ([`MapFormat::sniff`]). Adding a format is one crate under `sim/maps/` and one row here
/// (docs/ARCHITECTURE.md, "Adding a map format"; the test `the_format_table_lists_every_importer`
/// below keeps the two in step).
pub static FORMATS: &[&dyn MapFormat] = &[
    &rulesim_lanelet2::Lanelet2,
    &rulesim_opendrive::OpenDrive,
    &rulesim_commonroad::CommonRoadFormat,
];

/// The format of the file at `path` with the text `text`, if rulesim imports it (a rulesim map
/// is read as it is: `None`).
pub fn format_of(path: &Path, text: &str) -> Option<&'static dyn MapFormat> {
    FORMATS.iter().copied().find(|f| f.sniff(path, text))
}

/// True for the files rulesim imports rather than reads as they are.
pub fn is_import_path(path: &Path, text: &str) -> bool {
    format_of(path, text).is_some()
}

/// The files of every format, for help texts and messages (`Lanelet2 OSM-XML: .osm ...; ...`).
pub fn formats_help() -> String {
    FORMATS
        .iter()
        .map(|f| f.files())
        .collect::<Vec<_>>()
        .join("; ")
}

/// The rulesim map text of a map file read from `path`: the text itself for a rulesim map, the
/// import with default options for a file of one of the [`FORMATS`]. The returned source is
/// named after the path (with " (imported)" for an import), so later errors point at the right
/// file.
pub fn map_source(path: &Path, text: String) -> Result<SourceText, ImportError> {
    let name = path.display().to_string();
    let Some(format) = format_of(path, &text) else {
        return Ok(SourceText::new(name, text));
    };
    let imported = format.import(&name, &text, &FormatOptions::default())?.text;
    Ok(SourceText::new(format!("{name} (imported)"), imported))
}

#[cfg(test)]
mod tests {
    use super::*;

    const OSM: &str = include_str!("../../../tests/data/interaction/TestScenarioForScripts.osm");
    const XODR: &str =
        include_str!("../../../scenarios/maps/deu/DR_DEU_Merging_MT_v01_shifted.xodr");
    const TOML: &str = include_str!("../../../scenarios/maps/merging_mt.toml");
    const XML: &str = include_str!("../../../tests/data/commonroad/maps/DEU_Merging-1.xml");

    /// One file of every format, as the table's order finds it.
    fn samples() -> Vec<(&'static str, &'static str, &'static str)> {
        vec![
            ("Lanelet2", "x/m.osm", OSM),
            ("OpenDRIVE", "x/M.XODR", XODR),
            ("CommonRoad", "x/DEU_Merging-1.xml", XML),
        ]
    }

    #[test]
    fn the_format_table_lists_every_importer() {
        // every crate under sim/maps/ but the kit is a format of the table, once, and claims
        // its own sample file only
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../maps");
        let mut crates: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n != "mapkit")
            .collect();
        crates.sort();
        let mut names: Vec<String> = FORMATS.iter().map(|f| f.name().to_lowercase()).collect();
        names.sort();
        assert_eq!(
            names, crates,
            "one row of FORMATS per crate under sim/maps/"
        );
        let samples = samples();
        assert_eq!(samples.len(), FORMATS.len(), "a sample file per format");
        for (name, path, text) in samples {
            let f = format_of(Path::new(path), text).unwrap();
            assert_eq!(f.name(), name, "{path}");
            let claimed: Vec<&str> = FORMATS
                .iter()
                .filter(|f| f.sniff(Path::new(path), text))
                .map(|f| f.name())
                .collect();
            assert_eq!(claimed, [name], "{path} is claimed by one format");
        }
        assert!(format_of(Path::new("m.toml"), TOML).is_none());
        assert!(formats_help().contains(".osm_xy") && formats_help().contains(".xodr"));
        assert!(formats_help().contains(".xml"));
    }

    #[test]
    fn map_source_imports_the_formats_of_the_table_only() {
        for (_, path, text) in samples() {
            let s = map_source(Path::new(path), text.to_string()).unwrap();
            assert_eq!(s.name, format!("{path} (imported)"));
            assert!(s.text.contains("format = \"rulesim-map\""), "{path}");
        }
        let s = map_source(Path::new("m.toml"), TOML.to_string()).unwrap();
        assert_eq!(s.text, TOML);
        assert!(
            is_import_path(Path::new("A.OSM"), "") && is_import_path(Path::new("a.osm_xy"), "")
        );
        assert!(
            is_import_path(Path::new("a.xodr"), "") && !is_import_path(Path::new("a.toml"), "")
        );
        // errors keep their importer's message
        let e = map_source(Path::new("t.xodr"), XODR[..500].to_string()).unwrap_err();
        assert!(e.to_string().starts_with("t.xodr:"), "{e}");
    }
}
