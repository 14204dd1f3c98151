//! A planner's own copy of the server's episode: rebuilt from the episode header's texts
//! (scenario, map, rule set, seed, parameters) with the same code the server builds it with, so
//! it advances bit for bit like the server's world, and checked against every snapshot.
//!
//! Also the other direction, the world's wire view: [`snapshot_of`], the snapshot the server
//! sends. This is how planner processes that need the world model (MCTS, MOBIL) run without the
//! server crate: text to world and world to wire are pure and live here.

use std::sync::Arc;

use rulesim_schemas::map::MapFile;
use rulesim_schemas::recording::SimParams;
use rulesim_schemas::wire::{
    AgentState, EpisodeHeader, FLAG_CHANGING, MAX_AGENTS, Snapshot, WIRE_SCHEMA_VERSION,
};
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
/// tick, an agent missing, an agent's state not equal bit for bit, or (for what the snapshot
/// does not show: agents beyond the nearest 32, hidden behavior state) the state digest.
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
    let here = w.digest();
    if s.state_digest != here {
        return Some(format!(
            "state digest {here:016x} here, {:016x} in the snapshot",
            s.state_digest
        ));
    }
    None
}

/// Fills one agent's wire state.
fn agent_state(w: &World, i: usize) -> AgentState {
    let v = &w.vehicles()[i];
    let f = w.frame(i, v.corridor);
    AgentState {
        id: v.id.get(),
        lane: u32::from(w.lane_of(i)),
        corridor: u32::from(v.corridor),
        flags: if v.changing { FLAG_CHANGING } else { 0 },
        x: v.state.x,
        y: v.state.y,
        theta: v.state.theta,
        v: v.state.v,
        accel: v.last_accel,
        steer: v.last_steer,
        length: v.length,
        width: v.width,
        s: f.s,
        d: f.d,
    }
}

/// The snapshot of a world at its current tick as the server sends it (`schemas/WIRE.md`,
/// `Snapshot`): the ego, the nearest [`MAX_AGENTS`] others in ascending id (ties in distance
/// go to the lower id), `episode_id` and `planner_seed` as given, and `min_gap` as the
/// evaluator status `min_front_gap_m` (NaN: none yet). The rule violation counts are left at
/// zero (the server fills them from its evaluators).
pub fn snapshot_of(w: &World, episode_id: u64, planner_seed: u64, min_gap: f64) -> Snapshot {
    let ei = w.ego_index();
    let ego = agent_state(w, ei);
    let mut idx: Vec<(f64, u32, usize)> = w
        .vehicles()
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != ei)
        .map(|(i, v)| {
            let dx = v.state.x - ego.x;
            let dy = v.state.y - ego.y;
            (dx * dx + dy * dy, v.id.get(), i)
        })
        .collect();
    let total = idx.len();
    if idx.len() > MAX_AGENTS {
        idx.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        idx.truncate(MAX_AGENTS);
    }
    idx.sort_by_key(|e| e.1);
    let mut s = Snapshot {
        schema_version: WIRE_SCHEMA_VERSION,
        n_others: idx.len() as u32,
        episode_id,
        tick: w.tick(),
        planner_seed,
        state_digest: w.digest(),
        sim_time_s: w.time(),
        min_front_gap_m: min_gap,
        others_exited: w.exited(),
        n_others_total: total as u32,
        ego,
        ..Snapshot::default()
    };
    for (k, (_, _, i)) in idx.iter().enumerate() {
        s.others[k] = agent_state(w, *i);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::dense_merge;
    use rulesim_schemas::wire;

    #[test]
    fn snapshots_carry_the_world_and_the_nearest_others_in_id_order() {
        let ep = dense_merge(10, 7);
        let w = ep.world();
        let s = snapshot_of(w, 4, 99, f64::NAN);
        assert_eq!((s.episode_id, s.tick, s.planner_seed), (4, 0, 99));
        assert_eq!(s.schema_version, WIRE_SCHEMA_VERSION);
        assert_eq!(s.ego.id, w.ego_id().get());
        assert_eq!(s.n_others as usize, w.vehicles().len() - 1);
        assert_eq!(s.n_others_total, s.n_others);
        let ids: Vec<u32> = s.others().iter().map(|a| a.id).collect();
        assert!(ids.windows(2).all(|p| p[0] < p[1]), "{ids:?}");
        assert!(!ids.contains(&s.ego.id));
        assert_eq!((s.n_rules, s.violations), (0, [0; wire::MAX_RULES]));

        // more agents than fit: the nearest ones are kept
        let big = dense_merge(MAX_AGENTS + 8, 7);
        let w = big.world();
        let s = snapshot_of(w, 1, 0, 3.0);
        assert_eq!(s.n_others as usize, MAX_AGENTS);
        assert_eq!(s.n_others_total as usize, w.vehicles().len() - 1);
        let dist = |a: &AgentState| (a.x - s.ego.x).hypot(a.y - s.ego.y);
        let farthest_kept = s.others().iter().map(dist).fold(0.0, f64::max);
        let kept: Vec<u32> = s.others().iter().map(|a| a.id).collect();
        for (i, v) in w.vehicles().iter().enumerate() {
            if v.id.get() != s.ego.id && !kept.contains(&v.id.get()) {
                assert!(dist(&agent_state(w, i)) >= farthest_kept);
            }
        }
    }

    /// A copy of the world matches its own snapshot; a snapshot whose digest differs (state the
    /// snapshot does not show) is a mismatch, as is a moved agent.
    #[test]
    fn mismatches_are_found_by_state_and_by_digest() {
        let big = dense_merge(MAX_AGENTS + 8, 7);
        let w = big.world();
        let s = snapshot_of(w, 1, 0, f64::NAN);
        assert_eq!(s.state_digest, w.digest());
        assert_eq!(snapshot_mismatch(w, &s), None);
        let mut d = s;
        d.state_digest ^= 1;
        assert!(
            snapshot_mismatch(w, &d).is_some_and(|m| m.starts_with("state digest")),
            "{:?}",
            snapshot_mismatch(w, &d)
        );
        let mut m = s;
        m.others[0].x += 1e-9;
        assert_eq!(
            snapshot_mismatch(w, &m),
            Some(format!("agent {} differs", m.others[0].id))
        );
    }
}
