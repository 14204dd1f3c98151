//! Getting an episode ready: the scenario loaded (with its ego and time-limit overrides), the
//! rule set checked against its map, the world parameters, and the [`EpisodeHeader`] a planner
//! process receives; and, on the planner's side, the planner's own copy of the episode rebuilt
//! from that header. The server and `rulesim run` both start here, so an episode is the same
//! episode either way.

use std::path::Path;
use std::sync::Arc;

use rulesim_schemas::recording::SimParams;
use rulesim_schemas::wire::{AgentHeader, EpisodeHeader, WIRE_SCHEMA_VERSION, WaitMode};
use rulesim_world::map::Polygon;
use rulesim_world::observation::RoadMismatch;
use rulesim_world::{RuleBook, RuleSetError};

use crate::load::{BuildError, LoadError, Loaded, load_scenario};

/// The world parameters of every episode rulesim runs (0.2 s steps, 2 integration sub-steps):
/// the one place they are chosen; recordings and episode headers carry them.
pub fn sim_params() -> SimParams {
    SimParams::default()
}

/// What to prepare.
#[derive(Debug, Clone)]
pub struct EpisodeSetup<'a> {
    /// The scenario file.
    pub scenario: &'a Path,
    /// The episode seed.
    pub seed: u64,
    /// Another agent as the ego, as if the scenario said `ego = N`.
    pub ego: Option<u32>,
    /// Another time limit (s), as if the scenario said `time_limit_s = T`.
    pub time_limit_s: Option<f64>,
    /// Behaviour defaults for every agent, an inline TOML table, as if the scenario said
    /// `behavior = TABLE` ([`Loaded::with_behavior`](crate::load::Loaded::with_behavior)).
    pub behavior: Option<&'a str>,
    /// The rule set of the LTL evaluators (`None`: no evaluators).
    pub rules: Option<Arc<RuleBook>>,
}

/// Why an episode could not be prepared: every message names the file and position.
#[derive(Debug, thiserror::Error)]
pub enum PrepareError {
    /// The scenario or its map does not load, or an override does not apply.
    #[error(transparent)]
    Load(#[from] LoadError),
    /// The scenario does not build on its map.
    #[error(transparent)]
    Build(#[from] BuildError),
    /// The rule set reads a label the map cannot provide.
    #[error("rule set {rules} cannot be used on {scenario}: {cause}")]
    Rules {
        /// The rule set's name (path).
        rules: String,
        /// The scenario's path.
        scenario: String,
        /// What is missing.
        cause: RoadMismatch,
    },
    /// The rule set text of an episode header is not a valid rule set.
    #[error("the episode header's rule set: {0}")]
    HeaderRules(#[from] RuleSetError),
}

/// An episode ready to run: loaded, checked, with its parameters.
pub struct Prepared {
    /// The scenario with its map.
    pub loaded: Loaded,
    /// The episode seed.
    pub seed: u64,
    /// World parameters ([`sim_params`]).
    pub params: SimParams,
    /// The rule set of the LTL evaluators, if any.
    pub rules: Option<Arc<RuleBook>>,
    /// The tick limit of the episode.
    pub max_ticks: u64,
    /// The ego's goal region.
    pub goal: Polygon,
}

/// Loads and checks an episode: the scenario file and its map, the overrides, a probe build
/// of the episode, and the rule set on its map.
pub fn prepare_episode(setup: &EpisodeSetup<'_>) -> Result<Prepared, PrepareError> {
    let mut loaded = load_scenario(setup.scenario)?;
    if let Some(ego) = setup.ego {
        loaded = loaded.with_ego(ego)?;
    }
    if let Some(secs) = setup.time_limit_s {
        loaded = loaded.with_time_limit(secs)?;
    }
    if let Some(table) = setup.behavior {
        loaded = loaded.with_behavior(table)?;
    }
    prepare_loaded(loaded, setup.seed, setup.rules.clone())
}

/// [`prepare_episode`] of a scenario already loaded.
pub fn prepare_loaded(
    loaded: Loaded,
    seed: u64,
    rules: Option<Arc<RuleBook>>,
) -> Result<Prepared, PrepareError> {
    let params = sim_params();
    let probe = loaded.episode(seed, params)?;
    if let Some(b) = &rules {
        probe
            .clone()
            .with_rules(b.clone())
            .map_err(|cause| PrepareError::Rules {
                rules: b.source().name.clone(),
                scenario: loaded.scenario_src.name.clone(),
                cause,
            })?;
    }
    Ok(Prepared {
        max_ticks: probe.limits().max_ticks,
        goal: probe.goal().clone(),
        loaded,
        seed,
        params,
        rules,
    })
}

/// The fields of a header that do not come from a scenario: schema version, episode id,
/// parameters and timing. Scenario fields are empty.
pub fn header_base(
    episode_id: u64,
    max_ticks: u64,
    step_timeout_ms: u32,
    wait_mode: WaitMode,
) -> EpisodeHeader {
    let params = sim_params();
    EpisodeHeader {
        schema_version: WIRE_SCHEMA_VERSION,
        episode_id,
        scenario_name: String::new(),
        scenario_path: String::new(),
        scenario_text: String::new(),
        map_path: String::new(),
        map_text: String::new(),
        ego: 0,
        seed: 0,
        step_ms: params.step_ms,
        substeps: params.substeps,
        max_ticks,
        step_timeout_ms,
        wait_mode,
        agents: Vec::new(),
        rules_text: String::new(),
    }
}

impl Prepared {
    /// The episode header a planner process receives.
    pub fn header(
        &self,
        episode_id: u64,
        step_timeout_ms: u32,
        wait_mode: WaitMode,
    ) -> EpisodeHeader {
        let l = &self.loaded;
        EpisodeHeader {
            scenario_name: l.scenario.name.clone(),
            scenario_path: l.scenario_src.name.clone(),
            scenario_text: l.scenario_src.text.clone(),
            map_path: l.map_src.name.clone(),
            map_text: l.map_src.text.clone(),
            ego: *l.scenario.ego.get_ref(),
            seed: self.seed,
            step_ms: self.params.step_ms,
            substeps: self.params.substeps,
            agents: l
                .scenario
                .agents
                .iter()
                .map(|a| {
                    let a = a.get_ref();
                    AgentHeader {
                        id: a.id,
                        length: a.length,
                        width: a.width,
                        entry_tick: a.entry_tick,
                        behavior: a.behavior.clone(),
                    }
                })
                .collect(),
            rules_text: self
                .rules
                .as_ref()
                .map(|b| b.source().text.clone())
                .unwrap_or_default(),
            ..header_base(episode_id, self.max_ticks, step_timeout_ms, wait_mode)
        }
    }
}

pub use rulesim_world::episode::{HeaderEpisode, HeaderError, episode_of_header};
