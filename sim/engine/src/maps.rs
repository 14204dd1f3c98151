//! The one door every map reader of rulesim goes through ([`map_source`]), so a
//! Lanelet2 (`.osm`, `.osm_xy`) or OpenDRIVE (`.xodr`) path works wherever a map path does
//! (`--map`, a scenario's `map = "..."`): the file is imported with its importer's default
//! options on the way in, and everything after sees a rulesim map text.
//!
//! The dispatch by file name and its error; no I/O: the caller reads the file.

use std::path::Path;

use rulesim_schemas::SourceText;

/// Why a map file could not be imported (the type both importers share).
pub use rulesim_lanelet2::ImportError;

/// True for the file names rulesim imports rather than reads as they are.
pub fn is_import_path(path: &Path) -> bool {
    rulesim_lanelet2::is_lanelet2_path(path) || rulesim_opendrive::is_opendrive_path(path)
}

/// The rulesim map text of a map file read from `path`: the text itself for a rulesim map, the
/// import with default options for a Lanelet2 or OpenDRIVE file. The returned source is named
/// after the path (with " (imported)" for an import), so later errors point at the right file.
pub fn map_source(path: &Path, text: String) -> Result<SourceText, ImportError> {
    let name = path.display().to_string();
    let imported = if rulesim_lanelet2::is_lanelet2_path(path) {
        rulesim_lanelet2::import(&name, &text, &Default::default())?.text
    } else if rulesim_opendrive::is_opendrive_path(path) {
        rulesim_opendrive::import(&name, &text, &Default::default())?.text
    } else {
        return Ok(SourceText::new(name, text));
    };
    Ok(SourceText::new(format!("{name} (imported)"), imported))
}

#[cfg(test)]
mod tests {
    use super::*;

    const OSM: &str = include_str!("../../../tests/data/interaction/TestScenarioForScripts.osm");
    const XODR: &str =
        include_str!("../../../scenarios/maps/deu/DR_DEU_Merging_MT_v01_shifted.xodr");
    const TOML: &str = include_str!("../../../scenarios/maps/merging_mt.toml");

    #[test]
    fn map_source_imports_lanelet2_and_opendrive_paths_only() {
        for (path, text) in [("x/m.osm", OSM), ("x/M.XODR", XODR)] {
            let s = map_source(Path::new(path), text.to_string()).unwrap();
            assert_eq!(s.name, format!("{path} (imported)"));
            assert!(s.text.contains("format = \"rulesim-map\""), "{path}");
        }
        let s = map_source(Path::new("m.toml"), TOML.to_string()).unwrap();
        assert_eq!(s.text, TOML);
        assert!(is_import_path(Path::new("A.OSM")) && is_import_path(Path::new("a.osm_xy")));
        assert!(is_import_path(Path::new("a.xodr")) && !is_import_path(Path::new("a.toml")));
        // errors keep their importer's message
        let e = map_source(Path::new("t.xodr"), XODR[..500].to_string()).unwrap_err();
        assert!(e.to_string().starts_with("t.xodr:"), "{e}");
    }
}
