//! `rulesim-server`: the simulator server of rulesim.
//!
//! Owns: loading scenarios and maps with "file:line:col: message" errors ([`load`]), rule
//! sets (the bundled merge rules and files, [`rules`]), writing recordings frame by frame
//! ([`record`]), and the episode runner shared by the server and the
//! in-process `rulesim run` ([`runner`]), and the server process itself ([`serve`]): the
//! iceoryx2 services of an instance, the episode lifecycle, the lock-step loop with a remote
//! planner, timeouts and fault handling, stale-resource cleanup.
//!
//! May depend on: `rulesim-world`, `rulesim-rules`, `rulesim-schemas`.

pub mod load;
pub mod record;
pub mod rules;
pub mod runner;
pub mod serve;

pub use load::{BuildError, LoadError, Loaded, load_scenario, load_texts};
pub use record::{RecordError, RecordingWriter};
pub use rules::{BUNDLED_RULES_NAME, RulesLoadError, bundled_rules, load_rules};
pub use runner::{RunError, TRACE_HEADER, result_of, run_episode, trace_rows};
pub use serve::{ServeError, ServeOptions, ServeStop, SimServer};
