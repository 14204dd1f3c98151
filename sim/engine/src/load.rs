//! Reading scenario and map files, with every error as "file:line:col: message".

use std::path::{Path, PathBuf};
use std::sync::Arc;

use rulesim_schemas::map::MapFile;
use rulesim_schemas::recording::SimParams;
use rulesim_schemas::{FormatError, ScenarioFile, SourceText};
use rulesim_world::episode::{ErrorSource, build_episode_on, build_road};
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

    /// The same scenario with another time limit (s): `time_limit_s` is replaced at its span,
    /// or added as a top-level key after the `ego` line, and the text is checked again (as
    /// [`Loaded::with_ego`], so recordings replay). Messages then name the scenario as
    /// "PATH (time limit Ts)".
    pub fn with_time_limit(self, secs: f64) -> Result<Loaded, LoadError> {
        if !(secs.is_finite() && secs > 0.0) {
            return Err(LoadError::Located(format!(
                "{}: time limit {secs} s requested, expected a finite number > 0",
                self.scenario_src.name
            )));
        }
        let value = format!("{secs:?}");
        let span = self.scenario.time_limit_s.as_ref().map(|t| t.span());
        self.set_top_level(
            "time_limit_s",
            span,
            &value,
            &format!("time limit {value}s"),
        )
    }

    /// The same scenario with behaviour defaults for every agent, as if the file said
    /// `behavior = TABLE` at the top level (an inline TOML table such as
    /// `{ cut_in_check = true }`, replacing the file's own top-level `behavior`; the agents'
    /// own keys still win). The text is checked again, so errors name the table's position and
    /// recordings replay. Messages then name the scenario as "PATH (behavior TABLE)".
    pub fn with_behavior(self, table: &str) -> Result<Loaded, LoadError> {
        let table = table.trim();
        if !(table.starts_with('{') && table.ends_with('}')) || table.contains('\n') {
            return Err(LoadError::Located(format!(
                "{}: behavior '{table}': expected an inline TOML table on one line, e.g. {{ cut_in_check = true }}",
                self.scenario_src.name
            )));
        }
        let span = self.scenario.behavior.as_ref().map(|b| b.span());
        self.set_top_level("behavior", span, table, &format!("behavior {table}"))
    }

    /// Sets a top-level key: its value replaced at `span`, or the line `key = value` added after
    /// the `ego` line; the text parsed again and named "PATH (label)".
    fn set_top_level(
        self,
        key: &str,
        span: Option<std::ops::Range<usize>>,
        value: &str,
        label: &str,
    ) -> Result<Loaded, LoadError> {
        let mut text = self.scenario_src.text.clone();
        match span {
            Some(span) => text.replace_range(span, value),
            None => {
                let after_ego = self.scenario.ego.span().end;
                match text[after_ego..].find('\n') {
                    Some(nl) => text.insert_str(after_ego + nl + 1, &format!("{key} = {value}\n")),
                    None => text.push_str(&format!("\n{key} = {value}\n")),
                }
            }
        }
        let scenario_src = SourceText::new(format!("{} ({label})", self.scenario_src.name), text);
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
    rulesim_schemas::input::read_text(path, rulesim_schemas::input::MAX_TEXT_BYTES).map_err(|err| {
        LoadError::Read {
            path: path.to_path_buf(),
            err,
        }
    })
}

/// Loads a scenario file and the map it names (relative to the scenario's folder).
pub fn load_scenario(path: &Path) -> Result<Loaded, LoadError> {
    let text = read(path)?;
    let scenario_src = SourceText::new(path.display().to_string(), text);
    let scenario = ScenarioFile::parse(&scenario_src)?;
    let map_path = resolve_map(path, scenario.map.get_ref());
    let map_text =
        rulesim_schemas::input::read_text(&map_path, rulesim_schemas::input::MAX_TEXT_BYTES)
            .map_err(|e| {
                LoadError::Located(format!(
                    "{}: map '{}' cannot be read ({}): {e}",
                    scenario_src.locate(Some(&scenario.map.span())),
                    scenario.map.get_ref(),
                    map_path.display()
                ))
            })?;
    // a map of one of the importers' formats (`maps::FORMATS`) is imported on the way in; the
    // episode (and its recording) then carries the imported rulesim map text
    let map_src = crate::maps::map_source(&map_path, map_text).map_err(|e| {
        LoadError::Located(format!(
            "{}: map '{}' cannot be imported: {e}",
            scenario_src.locate(Some(&scenario.map.span())),
            scenario.map.get_ref()
        ))
    })?;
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

#[cfg(test)]
mod tests {
    use super::*;

    fn zipper() -> Loaded {
        let p =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/hand/hand_03_zipper.toml");
        load_scenario(&p).expect("bundled scenario loads")
    }

    #[test]
    fn ego_and_time_limit_overrides_rewrite_only_their_value() {
        let base = zipper();
        let n_lines = base.scenario_src.text.lines().count();
        // no time_limit_s key in the file: it is added after the ego line
        let l = base.with_time_limit(12.5).unwrap();
        assert_eq!(l.scenario.time_limit(), 12.5);
        assert_eq!(l.scenario_src.text.lines().count(), n_lines + 1);
        // now the key exists: replaced at its span
        let l = l.with_time_limit(7.0).unwrap();
        assert_eq!(l.scenario.time_limit(), 7.0);
        assert_eq!(l.scenario_src.text.lines().count(), n_lines + 1);
        let l = l.with_ego(3).unwrap();
        assert_eq!(*l.scenario.ego.get_ref(), 3);
        assert!(
            l.scenario_src
                .name
                .ends_with("(time limit 12.5s) (time limit 7.0s) (ego 3)")
        );
        let e = zipper().with_ego(99).err().unwrap().to_string();
        assert!(e.contains("(ego 99):7:7") && e.contains("ego = 99"), "{e}");
        assert!(zipper().with_time_limit(f64::NAN).is_err());
        assert!(zipper().with_time_limit(-1.0).is_err());
    }
}
