//! The simulator server: the iceoryx2 services of one instance, the episode lifecycle, the
//! remote planner of the lock-step loop, timeouts and fault handling.
//!
//! Services (`rulesim/<instance>/...`, layout in `schemas/WIRE.md`, names and limits in
//! `rulesim-ipc`): `control` (this process is the iceoryx2 server), `session` and `step`
//! (this process is the iceoryx2 client, the planner the server), and the `snapshot-ready` /
//! `action-ready` events for event waiting.
//!
//! Faults never stop the server: a planner that dies, stalls past the step timeout, answers
//! for another tick or episode, or sends an invalid action ends the episode as `aborted` with
//! the reason ([`remote`] returns a `PlanError`, the runner aborts and keeps the recording up
//! to that tick); the server then cleans up dead nodes and serves the next request. Clocks are
//! read here only, never in the world.
//!
//! One module per job: [`ports`] (node, services, planner liveness, cleanup), [`control`]
//! (control requests), [`session`] (session messages to the planner), [`episode`] (one
//! requested episode), [`remote`] (the planner seen from the world, snapshots), [`bench`] (the
//! lock-step round trip of `rulesim bench ipc`).

// clocks are this module's job: step and attach timeouts, cleanup intervals, the IPC bench
#![allow(clippy::disallowed_types, clippy::disallowed_methods)]

mod bench;
mod control;
mod episode;
mod ports;
mod remote;
mod session;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use iceoryx2::node::NodeWaitFailure;
use iceoryx2::prelude::PortFactory;
use rulesim_ipc::IpcError;
use rulesim_schemas::wire::{ControlReply, SessionMsg, WaitMode};

use control::ControlRequestPort;
use ports::Ports;

pub use rulesim_world::episode::snapshot_of;

/// Server settings.
#[derive(Debug, Clone)]
pub struct ServeOptions {
    /// Instance name (services `rulesim/<instance>/...`).
    pub instance: String,
    /// iceoryx2 file prefix; `None` = `$RULESIM_IOX_PREFIX` or iceoryx2's default.
    pub prefix: Option<String>,
    /// How the lock-step loop waits.
    pub wait_mode: WaitMode,
    /// With event waiting, how long the server polls for an action after sending a snapshot
    /// before it sleeps (default `rulesim_ipc::services::EVENT_SPIN`; zero when planners
    /// share the cores with many processes, as a vector of Python environments).
    pub event_spin: Duration,
    /// Default per-step planner timeout.
    pub step_timeout: Duration,
    /// Default time to wait for a planner to attach when an episode is requested.
    pub attach_timeout: Duration,
    /// Timeout for the planner's acknowledgement of a header or an end message.
    pub session_timeout: Duration,
    /// Stop (as on a shutdown request) once this process's parent is no longer the process
    /// with this id: for servers that a `rulesim run` spawned, so that they do not outlive it
    /// if it is killed.
    pub parent_pid: Option<u32>,
    /// The longest episode a request may ask for (its time limit, the scenario's or the
    /// request's override): a longer one is refused before it starts.
    pub max_time_limit_s: f64,
    /// The longest per-step planner timeout and attach timeout a request may ask for.
    pub max_request_timeout: Duration,
    /// The folder the server may write in (recordings): a request's path must lie inside it,
    /// and only folders inside it are created.
    pub data_dir: PathBuf,
}

impl ServeOptions {
    /// Defaults: spin waiting, 2 s step timeout, 10 s attach timeout, 5 s session timeout;
    /// requests may ask for episodes of up to an hour and timeouts of up to 10 minutes, and
    /// write recordings inside the working folder.
    pub fn new(instance: impl Into<String>) -> Self {
        Self {
            instance: instance.into(),
            prefix: None,
            wait_mode: WaitMode::Spin,
            event_spin: rulesim_ipc::services::EVENT_SPIN,
            step_timeout: Duration::from_millis(2000),
            attach_timeout: Duration::from_secs(10),
            session_timeout: Duration::from_secs(5),
            parent_pid: None,
            max_time_limit_s: 3600.0,
            max_request_timeout: Duration::from_secs(600),
            data_dir: PathBuf::from("."),
        }
    }
}

/// A running server: the node and the ports of one instance.
pub struct SimServer {
    opts: ServeOptions,
    ports: Ports,
    episodes_served: u64,
    next_episode: u64,
    shutdown: bool,
    /// Episode requests that arrived while an episode ran, served in arrival order.
    queue: std::collections::VecDeque<ControlRequestPort>,
}

/// Why the serving loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ServeStop {
    /// A control client asked.
    Shutdown,
    /// SIGTERM or SIGINT.
    Signal,
}

/// What can stop the server from starting or running.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// A live server of the instance exists.
    #[error("a rulesim server for instance '{0}' is already running")]
    AlreadyRunning(String),
    /// An iceoryx2 call failed (or the instance or prefix is not valid).
    #[error(transparent)]
    Ipc(#[from] IpcError),
}

impl SimServer {
    /// Cleans up stale resources of dead processes of this instance and creates the services.
    pub fn start(opts: ServeOptions) -> Result<Self, ServeError> {
        let ports = Ports::open(&opts)?;
        tracing::info!(instance = opts.instance.as_str(), "server ready");
        Ok(Self {
            opts,
            ports,
            episodes_served: 0,
            next_episode: 1,
            shutdown: false,
            queue: std::collections::VecDeque::new(),
        })
    }

    /// The instance name.
    pub fn instance(&self) -> &str {
        &self.opts.instance
    }

    /// Serves control requests until a shutdown request or SIGTERM/SIGINT; then tells an
    /// attached planner to exit.
    pub fn serve(&mut self) -> Result<ServeStop, ServeError> {
        let mut last_cleanup = Instant::now();
        let stop = loop {
            if self.shutdown {
                break ServeStop::Shutdown;
            }
            if let Some(req) = self.queue.pop_front() {
                // a client that left meanwhile gets a reply nobody reads; that is harmless
                self.handle_control(req);
                continue;
            }
            match self.ports.control.receive() {
                Ok(Some(req)) => {
                    self.handle_control(req);
                    continue;
                }
                Ok(None) => {}
                Err(e) => tracing::warn!(
                    "{}",
                    rulesim_ipc::services::receive_error("control request", &e)
                ),
            }
            if last_cleanup.elapsed() >= Duration::from_millis(500) {
                self.ports.cleanup_idle();
                last_cleanup = Instant::now();
                if let Some(parent) = self.opts.parent_pid
                    && std::os::unix::process::parent_id() != parent
                {
                    tracing::warn!("the parent process {parent} is gone: stopping");
                    break ServeStop::Shutdown;
                }
            }
            if let Err(NodeWaitFailure::Interrupt | NodeWaitFailure::TerminationRequest) =
                self.ports.node.wait(Duration::from_millis(1))
            {
                break ServeStop::Signal;
            }
        };
        for req in self.queue.drain(..) {
            rulesim_ipc::control::reply_to(
                &req,
                &ControlReply::Refused("the server is shutting down".into()),
            );
        }
        self.release_planner();
        // a reply lives in this process's shared memory: linger (bounded) until the control
        // clients have read it and left, or it may vanish with us
        let linger = Instant::now();
        while self
            .ports
            .control_service
            .dynamic_config()
            .number_of_clients()
            > 0
            && linger.elapsed() < Duration::from_millis(300)
        {
            std::thread::sleep(Duration::from_millis(2));
        }
        tracing::info!(?stop, "server stops");
        Ok(stop)
    }

    /// Tells an attached planner to exit (as at shutdown).
    pub fn release_planner(&self) {
        if self.ports.planner_attached() {
            let _ = self.session_call(&SessionMsg::Shutdown, Duration::from_millis(500));
        }
    }
}
