//! `rulesim-planners`: the planner registry of rulesim, the one place where a planner
//! description (`rulesim_schemas::PlannerSpec`) becomes a planner.
//!
//! Owns: the table of built-in planners and the one parse of a planner's name ([`builtin`]:
//! [`BUILTINS`], [`parse`]), shared by the command line, the batch grids and the evaluation
//! daemon's jobs; the registry ([`registry`]): a description to an in-process policy
//! ([`registry::policy`], a `rulesim_world::Policy` the engine's runner drives), to the
//! planner a planner process attaches with ([`registry::planner_process`], a
//! `rulesim_client::Planner`, which reports its policy's search budget to the server), and to
//! that process's arguments ([`registry::plan_args`]: the description itself, serde-typed);
//! the checks made before any planner starts; and the planner process on the world model
//! ([`mirror::MirrorPlanner`]), through which every planner process of the `rulesim` binary
//! plans. Typed all the way: a budget or a thread count is a number from the description to
//! the MCTS configuration, in this process and in a planner process.
//!
//! May depend on: `rulesim-mcts`, `rulesim-world`, `rulesim-client`, `rulesim-schemas`
//! (never the server or the engine).

pub mod builtin;
pub mod mirror;
pub mod registry;

pub use builtin::{BUILTINS, Builtin, parse};

pub use mirror::{Factory, MirrorPlanner};
pub use registry::{
    RegistryError, check, check_batch_planners, check_mcts, mcts_config, plan_args,
    planner_process, planner_rules, policy, script_policy, spec_of_plan_arg, variant_set,
};
