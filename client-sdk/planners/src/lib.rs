//! `rulesim-planners`: the planner registry of rulesim, the one place where a planner
//! description (`rulesim_schemas::PlannerSpec`) becomes a planner.
//!
//! Owns: the registry ([`registry`]): a description to an in-process policy
//! ([`registry::policy`], a `rulesim_world::Policy` the engine's runner drives), to the
//! planner a planner process attaches with ([`registry::planner_process`], a
//! `rulesim_client::Planner`), and its search budget ([`registry::search_iterations`]) for the
//! statistics of whoever started it; the checks a batch makes before any planner starts; and
//! the planner process on the world model ([`mirror::MirrorPlanner`]), through which every
//! planner process of the `rulesim` binary plans. Typed all the way: a budget or a thread count
//! is a number from the description to the MCTS configuration. The command line that starts a
//! planner process elsewhere is the description's own `PlannerSpec::plan_args`.
//!
//! May depend on: `rulesim-mcts`, `rulesim-world`, `rulesim-client`, `rulesim-schemas`
//! (never the server or the engine).

pub mod mirror;
pub mod registry;

pub use mirror::{Factory, MirrorPlanner};
pub use registry::{
    RegistryError, check_batch_planners, check_mcts, mcts_config, planner_process, planner_rules,
    policy, script_policy, search_iterations, variant_set,
};
