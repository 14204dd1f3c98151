//! `rulesim-mcts`: the interactive behavior planner of the paper, the MCTS family with
//! vectorised rewards (DESIGN.md §5).
//!
//! Owns: the generic vector-reward MCTS over an arena tree ([`search`]), the thresholded
//! lexicographic order ([`tlo`]), the planner parameters with their config file and the reward
//! computation of each variant element ([`config`]; the variants themselves are data, from
//! `rulesim-schemas`' variants files), and the driving model whose tree states are the product of the predicted
//! world and the rule automata states ([`drive`]). Deterministic: the budget is a number of
//! iterations, randomness comes from a `rand_chacha` stream seeded by the caller (the snapshot's
//! planner seed), no clock is read.
//! The planner process that runs it over the wire is `rulesim-planners`' (`MirrorPlanner`).
//!
//! May depend on: `rulesim-world` (prediction, labels), `rulesim-rules` (monitors),
//! `rulesim-schemas` (actions, the variants as data); never the wire.

pub mod config;
pub mod drive;
pub mod drive_joint;
pub mod joint;
pub mod search;
pub mod tlo;

pub use config::{
    AccelCost, Element, MctsConfig, MonitorSteps, PredictNeighbours, VariantDef, VariantSet,
};
pub use drive::{DriveModel, DriveState, MctsPlanner, PlannerError};
pub use drive_joint::{JointDrive, JointState};
pub use joint::{JointModel, JointSearch};
pub use search::{Model, Search, SearchParams};
