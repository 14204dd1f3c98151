//! Scenario files to episodes: builds the road from the map, places every agent, and checks
//! what needs the map: known lanes, starts on their lane and on the drivable area, no two
//! agents overlapping when they appear, a simple goal polygon.

use std::ops::Range;
use std::sync::Arc;

use rulesim_schemas::map::MapFile;
use rulesim_schemas::recording::SimParams;
use rulesim_schemas::scenario::{AgentSpec, ScenarioFile};

use crate::behavior::BehaviorParams;
use crate::collision::collide;
use crate::episode::{Episode, EpisodeLimits};
use crate::geom::{Polygon, Vec2};
use crate::road::{MapError, Road};
use crate::world::{Vehicle, VehicleState, World, wrap_angle};

/// Which file a [`ScenarioError`] points into.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorSource {
    /// The map file.
    Map,
    /// The scenario file.
    Scenario,
}

/// A scenario that cannot be simulated on its map: which file, where, and what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct ScenarioError {
    /// The file the span points into.
    pub file: ErrorSource,
    /// Byte range in that file.
    pub span: Option<Range<usize>>,
    /// What is wrong and what was expected.
    pub message: String,
}

impl From<MapError> for ScenarioError {
    fn from(e: MapError) -> Self {
        Self {
            file: ErrorSource::Map,
            span: e.span,
            message: e.message,
        }
    }
}

fn sc_err(span: Range<usize>, message: String) -> ScenarioError {
    ScenarioError {
        file: ErrorSource::Scenario,
        span: Some(span),
        message,
    }
}

/// Builds the road of a map (shared by every episode on it).
pub fn build_road(map: &MapFile) -> Result<Arc<Road>, ScenarioError> {
    Ok(Arc::new(Road::from_map(map)?))
}

/// Builds the episode of a scenario on a road, seeded with `seed`.
pub fn build_episode_on(
    road: Arc<Road>,
    sc: &ScenarioFile,
    seed: u64,
    params: SimParams,
) -> Result<Episode, ScenarioError> {
    let ego = *sc.ego.get_ref();
    let mut vehicles = Vec::with_capacity(sc.agents.len());
    for a in &sc.agents {
        vehicles.push(place(&road, a.get_ref(), a.span(), a.get_ref().id == ego)?);
    }
    let ego_spec = sc.agents.iter().find(|a| a.get_ref().id == ego);
    if let Some(a) = ego_spec
        && a.get_ref().entry_tick != 0
    {
        return Err(sc_err(
            a.span(),
            format!(
                "agent {ego} is the ego and must enter at tick 0, not {}",
                a.get_ref().entry_tick
            ),
        ));
    }
    // no two agents may overlap when they appear together
    for (i, a) in vehicles.iter().enumerate() {
        for b in &vehicles[..i] {
            if a.entry_tick == b.entry_tick && collide(a, b) {
                return Err(sc_err(
                    sc.agents[i].span(),
                    format!(
                        "agent {} overlaps agent {} at its start (both enter at tick {})",
                        a.id, b.id, a.entry_tick
                    ),
                ));
            }
        }
    }
    let goal = Polygon::new(
        sc.goal
            .get_ref()
            .polygon
            .iter()
            .map(|p| Vec2::new(p[0], p[1]))
            .collect(),
    )
    .map_err(|e| sc_err(sc.goal.span(), format!("goal.polygon: {e}")))?;
    let dt = params.dt();
    let max_ticks = (sc.time_limit() / dt).round().max(1.0) as u64;
    let world =
        World::new(road, params, ego.into(), vehicles, seed).map_err(|e| ScenarioError {
            file: ErrorSource::Scenario,
            span: sc.agents.first().map(|a| a.span()),
            message: format!("agents: {e}"),
        })?;
    Ok(Episode::new(world, goal, EpisodeLimits { max_ticks }, seed))
}

/// Builds the road and the episode of a scenario file on its map file.
pub fn build_episode(
    map: &MapFile,
    sc: &ScenarioFile,
    seed: u64,
    params: SimParams,
) -> Result<Episode, ScenarioError> {
    build_episode_on(build_road(map)?, sc, seed, params)
}

fn place(
    road: &Road,
    a: &AgentSpec,
    span: Range<usize>,
    is_ego: bool,
) -> Result<Vehicle, ScenarioError> {
    let st = &a.start;
    let (pos, theta, lane) = match &st.lane {
        Some(lane_id) => {
            let li = road.lane_by_id(lane_id).ok_or_else(|| {
                sc_err(
                    span.clone(),
                    format!(
                        "agent {}: start.lane '{lane_id}' is not a lane of the map (known: {})",
                        a.id,
                        road.lane_ids()
                    ),
                )
            })?;
            let lane = &road.lanes[usize::from(li)];
            let s = st.s.unwrap_or(0.0);
            let d = st.d.unwrap_or(0.0);
            let len = lane.centerline.length();
            if !(0.0..=len).contains(&s) {
                return Err(sc_err(
                    span,
                    format!(
                        "agent {}: start.s = {s} is outside lane '{lane_id}' (expected 0..={len:.3})",
                        a.id
                    ),
                ));
            }
            let half = lane.width_at(s) / 2.0;
            if d.abs() > half {
                return Err(sc_err(
                    span,
                    format!(
                        "agent {}: start.d = {d} is outside lane '{lane_id}' (half width {half:.3} m at s = {s})",
                        a.id
                    ),
                ));
            }
            (
                lane.centerline.to_cartesian(s, d),
                lane.centerline.heading_at(s),
                li,
            )
        }
        None => {
            let p = Vec2::new(st.x.unwrap_or(0.0), st.y.unwrap_or(0.0));
            (p, wrap_angle(st.theta.unwrap_or(0.0)), road.nearest_lane(p))
        }
    };
    let state = VehicleState {
        x: pos.x,
        y: pos.y,
        theta,
        v: st.v,
    };
    let params = BehaviorParams::from_spec(&a.behavior, is_ego);
    let v = Vehicle::new(
        a.id.into(),
        a.length,
        a.width,
        state,
        params,
        road.corridor_of(lane),
        a.entry_tick,
    );
    if !road.drivable.contains_convex(&v.corners()) {
        return Err(sc_err(
            span,
            format!(
                "agent {}: its box at the start ({:.3}, {:.3}) does not lie on the drivable area",
                a.id, pos.x, pos.y
            ),
        ));
    }
    Ok(v)
}
