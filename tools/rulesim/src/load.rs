//! Reading scenario and map files, with every error as "file:line:col: message".

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context, Result, anyhow};
use rulesim_schemas::map::MapFile;
use rulesim_schemas::recording::SimParams;
use rulesim_schemas::{ScenarioFile, SourceText};
use rulesim_world::scenario::{ErrorSource, build_episode_on, build_road};
use rulesim_world::{Episode, Road};

/// A scenario with its map, parsed and ready to build episodes from.
pub struct Loaded {
    pub scenario_src: SourceText,
    pub map_src: SourceText,
    pub scenario: ScenarioFile,
    pub road: Arc<Road>,
}

impl Loaded {
    /// Builds a fresh episode with a seed.
    pub fn episode(&self, seed: u64, params: SimParams) -> Result<Episode> {
        build_episode_on(self.road.clone(), &self.scenario, seed, params).map_err(|e| {
            let src = match e.file {
                ErrorSource::Map => &self.map_src,
                ErrorSource::Scenario => &self.scenario_src,
            };
            anyhow!("{}: {}", src.locate(e.span.as_ref()), e.message)
        })
    }
}

fn read(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))
}

/// Loads a scenario file and the map it names (relative to the scenario's folder).
pub fn load_scenario(path: &Path) -> Result<Loaded> {
    let text = read(path)?;
    let scenario_src = SourceText::new(path.display().to_string(), text);
    let scenario = ScenarioFile::parse(&scenario_src)?;
    let map_path = resolve_map(path, scenario.map.get_ref());
    let map_text = std::fs::read_to_string(&map_path).map_err(|e| {
        anyhow!(
            "{}: map '{}' cannot be read ({}): {e}",
            scenario_src.locate(Some(&scenario.map.span())),
            scenario.map.get_ref(),
            map_path.display()
        )
    })?;
    let map_src = SourceText::new(map_path.display().to_string(), map_text);
    load_texts(scenario_src, map_src, scenario)
}

/// Builds from texts already in memory (used by replay, where both come from the recording).
pub fn load_texts(
    scenario_src: SourceText,
    map_src: SourceText,
    scenario: ScenarioFile,
) -> Result<Loaded> {
    let map = MapFile::parse(&map_src)?;
    let road = build_road(&map)
        .map_err(|e| anyhow!("{}: {}", map_src.locate(e.span.as_ref()), e.message))?;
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
