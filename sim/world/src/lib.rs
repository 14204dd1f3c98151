//! `rulesim-world`: the deterministic world model of rulesim.
//!
//! Owns, by layer (each a module of re-exports; the files behind them are private):
//! - [`map`]: plane geometry and the road (lanes, corridors, Frenet projection, lane ends, the
//!   drivable area, the merge point), lane and corridor indices;
//! - [`mechanics`]: vehicle state and single-track dynamics, the ego's macro actions, agent ids
//!   and slots, collision with parry2d, state digests;
//! - [`behavior`]: the other agents' IDM/MOBIL behavior;
//! - [`observation`]: traffic labels, rule books and LTL evaluators;
//! - [`episode`]: evaluators and in-process episodes, the in-process planners, scenario files
//!   to worlds, a planner's copy of the server's episode rebuilt from the episode header;
//! - [`generation`]: seeded human-like traffic recordings, generated dense merges.
//!
//! Pure and deterministic: no I/O, no IPC, no clock reads, no hashed iteration; randomness
//! only from seeded `rand_chacha` streams.
//!
//! May depend on: `rulesim-schemas`, `rulesim-rules`.

mod collision;
mod digest;
#[path = "episode.rs"]
mod episode_loop;
mod geom;
mod ids;
mod labels;
mod ltl;
mod mirror;
mod road;
mod scenario;
mod synthetic;
mod traffic;
mod world;

/// The map layer: plane geometry (polylines with Frenet projection, polygons, boxes) and the
/// road (lanes, corridors, lane ends, drivable area, merge point) with its typed indices.
pub mod map {
    pub use crate::geom::*;
    pub use crate::ids::{CorridorIdx, LaneIdx};
    pub use crate::road::*;
}

/// The mechanics layer: vehicles, their typed ids and slots, the world's step (dynamics, the
/// ego's macro actions, IDM/MOBIL lookups), collision and state digests.
pub mod mechanics {
    pub use crate::collision::*;
    pub use crate::digest::*;
    pub use crate::ids::{AgentId, Slot};
    pub use crate::world::*;
}

/// The behavior layer: the other agents' IDM/MOBIL parameters and decisions.
pub mod behavior;

/// The observation layer: traffic labels on a world state, rule books bound to them and the
/// LTL evaluators that monitor an episode.
pub mod observation {
    pub use crate::labels::*;
    pub use crate::ltl::*;
}

/// The episode layer: episodes and their evaluators, the in-process planners, scenario files
/// to episodes, and a planner's mirror of the server's episode rebuilt from its header.
pub mod episode {
    pub use crate::episode_loop::*;
    pub use crate::mirror::*;
    pub use crate::scenario::*;
}

/// The generation layer: seeded human-like traffic recordings and generated dense merges.
pub mod generation {
    pub use crate::synthetic::*;
    pub use crate::traffic::*;
}

pub use episode_loop::{Episode, EpisodeLimits, Policy, StepReport};
pub use labels::{Label, LabelFrame};
pub use ltl::{LtlEvaluators, RuleBook, RuleSetError, UnusedParameter};
pub use road::Road;
pub use scenario::{ScenarioError, build_episode};
pub use world::{AgentId, Vehicle, VehicleState, World};
