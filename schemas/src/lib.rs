//! `rulesim-schemas`: the data formats every other rulesim crate agrees on.
//!
//! Owns: the map file and scenario file formats (TOML, versioned, with source spans so that
//! validation errors can name file, line and column), the ego action vocabulary, the binary
//! recording format (framed bincode, readable up to the last complete frame), and the episode
//! result type, the batch grid and result rows ([`batch`]), the rule set file format, the action
//! script format, the MCTS variants file format and the registry of variants, with the paper's
//! six bundled ([`variant`]: names, labels, reward elements as data), the planner
//! description shared by the command line, the batch grid and the report ([`planner`]), and the
//! iceoryx2 wire messages ([`wire`], documented byte by byte in `schemas/WIRE.md`; the
//! iceoryx2 layer itself, with the service names, is `rulesim-ipc`). Parsing and encoding live here because they *are* the format;
//! there is no simulation logic here.
//!
//! May depend on: no project crate (external: serde, serde_spanned, toml, bincode, thiserror,
//! and, with the feature `zero-copy` that `rulesim-ipc` turns on, iceoryx2's `ZeroCopySend` derive and trait crates only, not iceoryx2 itself).

pub mod action;
pub mod batch;
pub mod input;
pub mod map;
pub mod planner;
pub mod recording;
pub mod result;
pub mod ruleset;
pub mod scenario;
pub mod script;
pub mod source;
pub mod variant;
pub mod wire;

pub use action::{EgoAction, MacroAction};
pub use map::{LaneSpec, MapFile};
pub use planner::{MctsSpec, PlannerSpec, PlannerSpecError};
pub use recording::{Recording, RecordingError, RecordingHeader, TickRecord};
pub use result::{EpisodeResult, Outcome, ViolationEvent};
pub use ruleset::{LabelOverrides, RuleSetFile, RuleSpec};
pub use scenario::{
    AgentSpec, BehaviorSpec, EgoLaneChange, GoalSpec, IdmLeader, LaneChangeGaps, LaneChangeTargets,
    LaneEndRule, ScenarioFile, StartSpec, Tracking,
};
pub use script::ActionScript;
pub use source::{FormatError, LineCol, SourceText};
pub use variant::{Element, VariantDef, VariantSet};
