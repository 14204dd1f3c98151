//! `rulesim-world`: the deterministic world model of rulesim.
//!
//! Owns: road geometry and lane corridors ([`road`]), plane geometry ([`geom`]), vehicle state
//! and single-track dynamics, the other agents' IDM/MOBIL behavior ([`behavior`]), the ego's
//! macro actions ([`world`]), collision with parry2d ([`collision`]), evaluators and in-process
//! episodes ([`episode`]), scenario files to worlds ([`scenario`]) and state digests
//! ([`digest`]).
//!
//! Pure and deterministic: no I/O, no IPC, no clock reads, no hashed iteration; randomness
//! only from seeded `rand_chacha` streams.
//!
//! May depend on: `rulesim-schemas` (and, for labels, `rulesim-rules`).

pub mod behavior;
pub mod collision;
pub mod digest;
pub mod episode;
pub mod geom;
pub mod road;
pub mod scenario;
pub mod synthetic;
pub mod world;

pub use episode::{Episode, EpisodeLimits, Planner, StepReport};
pub use road::Road;
pub use scenario::{ScenarioError, build_episode};
pub use world::{AgentId, Vehicle, VehicleState, World};
