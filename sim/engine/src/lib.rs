//! `rulesim-engine`: the simulation engine of rulesim, everything an episode needs short of
//! the wire. The server (`rulesim-server`), the viewer, the evaluation crate and the command
//! line's in-process runs share it; it has no IPC in its dependency tree.
//!
//! Owns: the one door for map files ([`maps`]: rulesim TOML as is, the formats of its table
//! `FORMATS` (Lanelet2, OpenDRIVE, CommonRoad) through their importers), loading scenarios and maps with "file:line:col: message" errors
//! ([`load`]), rule sets (the bundled merge rules and files, [`rules`]), getting an episode
//! ready and its header ([`prepare`]), the episode runner with an in-process planner
//! ([`runner`]), writing recordings frame by frame ([`record`]) and replaying them
//! ([`replay`]). Reads the clock in one place only: the runner's planning-time statistics.
//!
//! May depend on: `rulesim-world`, `rulesim-schemas`, `rulesim-mapkit` and the map format
//! crates of the table (`rulesim-lanelet2`, `rulesim-opendrive`, `rulesim-commonroad`); never `rulesim-ipc` or
//! iceoryx2.

pub mod load;
pub mod maps;
pub mod prepare;
pub mod record;
pub mod replay;
pub mod rules;
pub mod runner;

pub use load::{BuildError, LoadError, Loaded, load_scenario, load_texts};
pub use prepare::{
    EpisodeSetup, HeaderEpisode, PrepareError, Prepared, episode_of_header, prepare_episode,
    prepare_loaded, sim_params,
};
pub use record::{RecordError, RecordingWriter};
pub use replay::{ReplayError, ReplayReport, replay, replay_observed};
pub use rules::{BUNDLED_RULES_NAME, RulesLoadError, bundled_rules, load_rules};
pub use runner::{RunError, TRACE_HEADER, result_of, run_episode, trace_rows};
