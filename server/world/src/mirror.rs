//! A planner's own copy of the server's episode: rebuilt from the episode header's texts
//! (scenario, map, rule set, seed, parameters) with the same code the server builds it with, so
//! it advances bit for bit like the server's world, and checked against every snapshot.
//!
//! This is how planner processes that need the world model (MCTS, MOBIL) run without the
//! server crate: text to world is pure and lives here.

use std::sync::Arc;

use rulesim_schemas::map::MapFile;
use rulesim_schemas::recording::SimParams;
use rulesim_schemas::wire::{EpisodeHeader, Snapshot};
use rulesim_schemas::{ScenarioFile, SourceText};

use crate::episode::Episode;
use crate::ltl::RuleBook;
use crate::scenario::{ErrorSource, build_episode_on, build_road};
use crate::world::World;

/// A planner's copy of an episode, rebuilt from its header.
pub struct HeaderEpisode {
    /// The episode at tick 0, without evaluators (the planner monitors the rules itself).
    pub episode: Episode,
    /// The header's rule set.
    pub rules: Option<Arc<RuleBook>>,
}

/// Why an episode header does not rebuild an episode: "file:line:col: message".
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct HeaderError(pub String);

/// Rebuilds an episode from its header.
pub fn episode_of_header(h: &EpisodeHeader) -> Result<HeaderEpisode, HeaderError> {
    let scenario_src = SourceText::new(h.scenario_path.clone(), h.scenario_text.clone());
    let map_src = SourceText::new(h.map_path.clone(), h.map_text.clone());
    let scenario = ScenarioFile::parse(&scenario_src).map_err(|e| HeaderError(e.to_string()))?;
    let map = MapFile::parse(&map_src).map_err(|e| HeaderError(e.to_string()))?;
    let located = |e: crate::scenario::ScenarioError| {
        let src = match e.file {
            ErrorSource::Map => &map_src,
            ErrorSource::Scenario => &scenario_src,
        };
        HeaderError(format!("{}: {}", src.locate(e.span.as_ref()), e.message))
    };
    let road = build_road(&map).map_err(located)?;
    let params = SimParams {
        step_ms: h.step_ms,
        substeps: h.substeps,
    };
    let episode = build_episode_on(road, &scenario, h.seed, params).map_err(located)?;
    let rules = if h.rules_text.is_empty() {
        None
    } else {
        let src = SourceText::new("<episode header rules>", h.rules_text.clone());
        Some(Arc::new(
            RuleBook::load(&src).map_err(|e| HeaderError(e.to_string()))?,
        ))
    };
    Ok(HeaderEpisode { episode, rules })
}

/// The first difference between a snapshot and the planner's copy of the world, if any: the
/// tick, an agent missing, or an agent's state not equal bit for bit.
pub fn snapshot_mismatch(w: &World, s: &Snapshot) -> Option<String> {
    if w.tick() != s.tick {
        return Some(format!(
            "tick {} here, {} in the snapshot",
            w.tick(),
            s.tick
        ));
    }
    for a in std::iter::once(&s.ego).chain(s.others()) {
        let Some(i) = w.index_of(a.id.into()) else {
            return Some(format!("agent {} is not in the planner's world", a.id));
        };
        let v = &w.vehicles()[i].state;
        if (v.x, v.y, v.theta, v.v) != (a.x, a.y, a.theta, a.v) {
            return Some(format!("agent {} differs", a.id));
        }
    }
    None
}
