//! `rulesim-ipc`: the iceoryx2 layer under both ends of rulesim's wire, the simulator server
//! (`rulesim-server`) and the planner and control clients (`rulesim-client`).
//!
//! Owns: the file prefix variable [`PREFIX_ENV`] and the iceoryx2 [`config`] built from it,
//! the node and service names of an instance ([`names`]), node creation and liveness, targeted
//! dead-node cleanup ([`node`]), the services with the limits both sides declare and the ports
//! with their loan sizes ([`services`]), sending and replying with slices, and the mapping of
//! iceoryx2 failures to readable errors ([`IpcError`]), and private prefixes whose files are
//! removed once their processes are gone ([`files`]). What the messages mean (the session
//! loop, the lock-step protocol, timeouts) is the server's and the client's business; the
//! message types are `rulesim_schemas::wire`. `schemas/WIRE.md` documents all of it.
//!
//! May depend on: `rulesim-schemas` only (external: iceoryx2, thiserror). Reads the clock in
//! one place: [`control`]'s creation of the control service retries for 3 s while a dead
//! server's service is cleaned up. The only file access is [`files`]' removal of a prefix's
//! files.

pub mod control;
pub mod error;
pub mod files;
pub mod names;
pub mod node;
pub mod services;

pub use error::IpcError;
pub use files::{private_prefix, remove_prefix_files, remove_stale_private_prefixes};
pub use node::{
    Role, cleanup_dead_nodes, cleanup_instance, cleanup_role, config, create_node, node_alive,
    node_state, other_live_node,
};
pub use services::Access;

/// Environment variable naming the iceoryx2 file prefix (`Config.global.prefix`; default:
/// iceoryx2's own, `iox2_`). Every process of one setup must use the same; the tests set a
/// unique one each so that their shared memory never meets anyone else's.
pub const PREFIX_ENV: &str = "RULESIM_IOX_PREFIX";
