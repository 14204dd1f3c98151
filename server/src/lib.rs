//! `rulesim-server`: the simulator server process of rulesim, on top of `rulesim-engine`.
//!
//! Owns: the server itself ([`serve`]): the iceoryx2 services of one instance, the episode
//! lifecycle, the lock-step loop with a remote planner, timeouts and fault handling, over the
//! iceoryx2 layer of `rulesim-ipc`. Loading, preparing, running, recording and replaying an
//! episode are `rulesim-engine`'s; this crate adds the wire. Reads the clock (timeouts, the
//! IPC round-trip bench) in `serve` only; the world it drives does not.
//!
//! May depend on: `rulesim-engine`, `rulesim-world`, `rulesim-schemas`, `rulesim-ipc`.

pub mod serve;

pub use serve::{ServeError, ServeOptions, ServeStop, SimServer, snapshot_of};
