//! `rulesim-world`: the deterministic world model of rulesim.
//!
//! Owns: road geometry and lane corridors ([`road`]), plane geometry ([`geom`]), vehicle state
//! and single-track dynamics, the other agents' IDM/MOBIL behavior ([`behavior`]), the ego's
//! macro actions ([`world`]), collision with parry2d ([`collision`]), traffic labels
//! ([`labels`]), rule books and LTL evaluators ([`ltl`]), evaluators and in-process episodes
//! ([`episode`]), scenario files to worlds ([`scenario`]), a planner's copy of the server's
//! episode rebuilt from the episode header ([`mirror`]) and state digests
//! ([`digest`]), and seeded human-like traffic recordings ([`traffic`]).
//!
//! Pure and deterministic: no I/O, no IPC, no clock reads, no hashed iteration; randomness
//! only from seeded `rand_chacha` streams.
//!
//! May depend on: `rulesim-schemas`, `rulesim-rules`.

pub mod behavior;
pub mod collision;
pub mod digest;
pub mod episode;
pub mod geom;
pub mod ids;
pub mod labels;
pub mod ltl;
pub mod mirror;
pub mod road;
pub mod scenario;
pub mod synthetic;
pub mod traffic;
pub mod world;

pub use episode::{Episode, EpisodeLimits, Planner, StepReport};
pub use labels::{Label, LabelFrame};
pub use ltl::{LtlEvaluators, RuleBook, RuleSetError};
pub use road::Road;
pub use scenario::{ScenarioError, build_episode};
pub use world::{AgentId, Vehicle, VehicleState, World};
