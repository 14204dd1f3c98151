//! Reading scenario and map files, with every error as "file:line:col: message".

use std::path::{Path, PathBuf};
use std::sync::Arc;

use rulesim_schemas::map::MapFile;
use rulesim_schemas::recording::SimParams;
use rulesim_schemas::{FormatError, ScenarioFile, SourceText};
use rulesim_world::scenario::{ErrorSource, build_episode_on, build_road};
use rulesim_world::{Episode, Road};

/// Why a scenario (or its map) could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// A file could not be read.
    #[error("cannot read {}: {err}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        err: std::io::Error,
    },
    /// A scenario or map file is not valid in its format.
    #[error(transparent)]
    Format(#[from] FormatError),
    /// A located problem: "file:line:col: message" (unreadable map, map geometry).
    #[error("{0}")]
    Located(String),
}

/// Why an episode could not be built from a loaded scenario: "file:line:col: message".
#[derive(Debug, Clone, thiserror::Error)]
#[error("{0}")]
pub struct BuildError(pub String);

/// A scenario with its map, parsed and ready to build episodes from.
pub struct Loaded {
    /// The scenario file's name and text.
    pub scenario_src: SourceText,
    /// The map file's name and text.
    pub map_src: SourceText,
    /// The parsed scenario.
    pub scenario: ScenarioFile,
    /// The road built from the map.
    pub road: Arc<Road>,
}

impl Loaded {
    /// The same scenario with another ego: the value of `ego = N` is replaced in the scenario
    /// text (at its span, nothing else changes) and the text is checked again, so a recording,
    /// which carries the text, replays the episode of the chosen ego. Messages then name the
    /// scenario as "PATH (ego N)".
    pub fn with_ego(self, ego: u32) -> Result<Loaded, LoadError> {
        if *self.scenario.ego.get_ref() == ego {
            return Ok(self);
        }
        let mut text = self.scenario_src.text.clone();
        text.replace_range(self.scenario.ego.span(), &ego.to_string());
        let scenario_src = SourceText::new(format!("{} (ego {ego})", self.scenario_src.name), text);
        let scenario = ScenarioFile::parse(&scenario_src)?;
        Ok(Loaded {
            scenario_src,
            scenario,
            ..self
        })
    }

    /// Builds a fresh episode with a seed.
    pub fn episode(&self, seed: u64, params: SimParams) -> Result<Episode, BuildError> {
        build_episode_on(self.road.clone(), &self.scenario, seed, params).map_err(|e| {
            let src = match e.file {
                ErrorSource::Map => &self.map_src,
                ErrorSource::Scenario => &self.scenario_src,
            };
            BuildError(format!("{}: {}", src.locate(e.span.as_ref()), e.message))
        })
    }
}

fn read(path: &Path) -> Result<String, LoadError> {
    std::fs::read_to_string(path).map_err(|err| LoadError::Read {
        path: path.to_path_buf(),
        err,
    })
}

/// Loads a scenario file and the map it names (relative to the scenario's folder).
pub fn load_scenario(path: &Path) -> Result<Loaded, LoadError> {
    let text = read(path)?;
    let scenario_src = SourceText::new(path.display().to_string(), text);
    let scenario = ScenarioFile::parse(&scenario_src)?;
    let map_path = resolve_map(path, scenario.map.get_ref());
    let map_text = std::fs::read_to_string(&map_path).map_err(|e| {
        LoadError::Located(format!(
            "{}: map '{}' cannot be read ({}): {e}",
            scenario_src.locate(Some(&scenario.map.span())),
            scenario.map.get_ref(),
            map_path.display()
        ))
    })?;
    let map_src = SourceText::new(map_path.display().to_string(), map_text);
    load_texts(scenario_src, map_src, scenario)
}

/// Builds from texts already in memory (used by replay, where both come from the recording).
pub fn load_texts(
    scenario_src: SourceText,
    map_src: SourceText,
    scenario: ScenarioFile,
) -> Result<Loaded, LoadError> {
    let map = MapFile::parse(&map_src)?;
    let road = build_road(&map).map_err(|e| {
        LoadError::Located(format!(
            "{}: {}",
            map_src.locate(e.span.as_ref()),
            e.message
        ))
    })?;
    Ok(Loaded {
        scenario_src,
        map_src,
        scenario,
        road,
    })
}

/// The map path a scenario names, relative to the scenario file's folder.
pub fn resolve_map(scenario_path: &Path, map: &str) -> PathBuf {
    let m = Path::new(map);
    if m.is_absolute() {
        m.to_path_buf()
    } else {
        scenario_path.parent().unwrap_or(Path::new(".")).join(m)
    }
}
