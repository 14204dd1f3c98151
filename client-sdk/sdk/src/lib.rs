//! `rulesim-client`: the planner side of rulesim's iceoryx2 wire.
//!
//! Owns: attaching to a running simulator server (`rulesim serve --instance NAME`), the
//! session loop (episode header -> lock-step snapshots -> episode end), the [`Planner`] trait a
//! planner implements, detecting a vanished server (an error after a timeout, never a hang),
//! and the [`ControlClient`] that asks a server for episodes, its status or a shutdown. The wire
//! itself (types, layout) is `rulesim_schemas::wire`, documented in `schemas/WIRE.md`.
//!
//! Thin by design: no world model, no scenario parsing; a planner that needs them builds them
//! from the [`EpisodeHeader`] itself.
//!
//! The iceoryx2 layer (prefix, names, service limits, cleanup, errors) is `rulesim-ipc`,
//! shared with the server.
//!
//! May depend on: `rulesim-schemas`, `rulesim-ipc` (external: iceoryx2, thiserror, tracing);
//! never on the server or the world.
//!
//! ```no_run
//! use rulesim_client::{Attachment, ClientOptions, Planner};
//! use rulesim_schemas::wire::Snapshot;
//! use rulesim_schemas::{EgoAction, MacroAction};
//!
//! struct Keep;
//! impl Planner for Keep {
//!     fn name(&self) -> String { "keep".into() }
//!     fn act(&mut self, _s: &Snapshot) -> EgoAction { EgoAction::Macro(MacroAction::KeepAccel0) }
//! }
//! let mut a = Attachment::attach(&ClientOptions::new("demo")).unwrap();
//! a.run(&mut Keep).unwrap(); // returns when the server shuts down
//! ```
// timeouts: attaching, a vanished server, control replies
#![allow(clippy::disallowed_types, clippy::disallowed_methods)]

use std::time::{Duration, Instant};

use iceoryx2::node::NodeWaitFailure;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;
use rulesim_ipc::services::{
    self, CONTROL_SLICE_LEN, SESSION_ACK_SLICE_LEN, SliceClient, SliceServer, SliceService,
    StepServer,
};
use rulesim_ipc::{Access, IpcError, Role, names, node_state};
use rulesim_schemas::EgoAction;
use rulesim_schemas::wire::{
    self, Action, EpisodeEnd, EpisodeHeader, SessionAck, SessionMsg, Snapshot, WIRE_SCHEMA_VERSION,
    WaitMode,
};

pub use rulesim_ipc::services::EVENT_SPIN;
pub use rulesim_ipc::{
    PREFIX_ENV, private_prefix, remove_prefix_files, remove_stale_private_prefixes,
};

/// What can go wrong on the planner side.
#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    /// No server of this instance appeared in time.
    #[error("no rulesim server for instance '{instance}' within {waited_ms} ms ({detail})")]
    NoServer {
        /// The instance.
        instance: String,
        /// How long we waited.
        waited_ms: u64,
        /// The last failure.
        detail: String,
    },
    /// Another planner is attached already.
    #[error("instance '{0}' already has a planner attached (one planner per server)")]
    PlannerAttached(String),
    /// The server went away without saying goodbye.
    #[error(
        "the rulesim server of instance '{instance}' vanished (no simulator for {waited_ms} ms)"
    )]
    ServerVanished {
        /// The instance.
        instance: String,
        /// How long it was gone before we gave up.
        waited_ms: u64,
    },
    /// No reply to a control request in time.
    #[error("no reply from the server of instance '{instance}' within {waited_ms} ms")]
    NoReply {
        /// The instance.
        instance: String,
        /// How long we waited.
        waited_ms: u64,
    },
    /// A message from the server did not decode or had another schema version.
    #[error("protocol error: {0}")]
    Protocol(String),
    /// An iceoryx2 call failed (or the prefix is not valid).
    #[error(transparent)]
    Ipc(#[from] IpcError),
}

/// How to attach.
#[derive(Debug, Clone)]
pub struct ClientOptions {
    /// The server's instance name.
    pub instance: String,
    /// iceoryx2 file prefix; `None` = `$RULESIM_IOX_PREFIX` or iceoryx2's default.
    pub prefix: Option<String>,
    /// How long to wait for the server to appear.
    pub attach_timeout: Duration,
    /// How long the server may be gone before [`ClientError::ServerVanished`].
    pub server_timeout: Duration,
}

impl ClientOptions {
    /// Defaults: attach within 10 s, give up on a vanished server after 2 s.
    pub fn new(instance: impl Into<String>) -> Self {
        Self {
            instance: instance.into(),
            prefix: None,
            attach_timeout: Duration::from_secs(10),
            server_timeout: Duration::from_secs(2),
        }
    }
}

/// A planner: decides the ego's action for each snapshot.
pub trait Planner {
    /// A short name, reported in results and recordings.
    fn name(&self) -> String;
    /// A new episode starts. An error refuses the episode (the server reports it).
    fn begin(&mut self, _header: &EpisodeHeader) -> Result<(), String> {
        Ok(())
    }
    /// The action for a snapshot's tick.
    fn act(&mut self, snapshot: &Snapshot) -> EgoAction;
    /// The action, or a reason to give up: the episode then ends `aborted` with
    /// "planner gave up: REASON" (wire kind `ACTION_GIVE_UP`). The default never gives up.
    fn try_act(&mut self, snapshot: &Snapshot) -> Result<EgoAction, String> {
        Ok(self.act(snapshot))
    }
    /// The wire action sent for a snapshot; the default echoes the snapshot's episode and
    /// tick around [`Planner::try_act`]. Override only to control every wire field (fault
    /// tests).
    fn act_wire(&mut self, snapshot: &Snapshot) -> Action {
        match self.try_act(snapshot) {
            Ok(a) => Action::new(snapshot.episode_id, snapshot.tick, a),
            Err(why) => Action::give_up(snapshot.episode_id, snapshot.tick, &why),
        }
    }
    /// The episode ended.
    fn end(&mut self, _end: &EpisodeEnd) {}
    /// For a planner that searches, the search iterations behind each decision of the episode
    /// it just began (`None`: it does not search). Sent with the header's acknowledgement
    /// (`SessionAck.search_iterations`): the server divides it by the planning times it
    /// measures into the result's `iterations_per_s`.
    fn search_iterations(&self) -> Option<u32> {
        None
    }
}

/// Why [`Attachment::run`] returned without an error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stop {
    /// The server shut down and said so.
    ServerShutdown,
    /// SIGTERM or SIGINT.
    Signal,
    /// The requested number of episodes was played.
    Episodes,
}

/// What a run did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunSummary {
    /// Why it stopped.
    pub stop: Stop,
    /// Episodes that ended (an end message was received).
    pub episodes: u64,
    /// Snapshots answered.
    pub steps: u64,
}

/// The planner's ports on an instance's services.
struct Ports {
    session_service: SliceService,
    session: SliceServer,
    step: StepServer,
    snapshot_listener: Listener<ipc::Service>,
    action_notifier: Notifier<ipc::Service>,
}

/// A planner attached to a server: the iceoryx2 node and its ports. Dropping it detaches.
pub struct Attachment {
    instance: String,
    server_name: String,
    server_timeout: Duration,
    node: Node<ipc::Service>,
    session_service: SliceService,
    session: SliceServer,
    step: StepServer,
    snapshot_listener: Listener<ipc::Service>,
    action_notifier: Notifier<ipc::Service>,
}

impl Attachment {
    /// Attaches to the server of an instance, waiting up to `attach_timeout` for it.
    pub fn attach(opts: &ClientOptions) -> Result<Self, ClientError> {
        let cfg = rulesim_ipc::config(opts.prefix.as_deref())?;
        let node = rulesim_ipc::create_node(&cfg, Role::Planner, &opts.instance)?;
        // installs the SIGTERM/SIGINT handlers now rather than at the first wait
        let _ = node.wait(Duration::ZERO);
        let planner_name = names::planner_node(&opts.instance);
        let server_name = names::server_node(&opts.instance);
        let start = Instant::now();
        let inst = &opts.instance;
        let mut last;
        loop {
            match Self::open(&node, inst) {
                Ok(Ports {
                    session_service,
                    session,
                    step,
                    snapshot_listener,
                    action_notifier,
                }) => {
                    return Ok(Self {
                        instance: inst.clone(),
                        server_name,
                        server_timeout: opts.server_timeout,
                        node,
                        session_service,
                        session,
                        step,
                        snapshot_listener,
                        action_notifier,
                    });
                }
                Err(e @ ClientError::PlannerAttached(_)) => {
                    // the previous planner may be exiting, or dead and not yet cleaned up
                    let _ = node_state(&cfg, &planner_name);
                    if start.elapsed() >= opts.attach_timeout {
                        return Err(e);
                    }
                    last = e.to_string();
                }
                Err(e) => {
                    // a dead server's services cannot be opened until it is cleaned up
                    let _ = node_state(&cfg, &server_name);
                    last = e.to_string();
                }
            }
            if start.elapsed() >= opts.attach_timeout {
                return Err(ClientError::NoServer {
                    instance: inst.clone(),
                    waited_ms: start.elapsed().as_millis() as u64,
                    detail: last,
                });
            }
            if node.wait(Duration::from_millis(20)).is_err() {
                return Err(ClientError::NoServer {
                    instance: inst.clone(),
                    waited_ms: start.elapsed().as_millis() as u64,
                    detail: "interrupted by a signal".into(),
                });
            }
        }
    }

    /// Opens the instance's services and creates this planner's ports.
    fn open(node: &Node<ipc::Service>, inst: &str) -> Result<Ports, ClientError> {
        let session_service = services::session(node, inst, Access::Open)?;
        let session = services::slice_server(&session_service, SESSION_ACK_SLICE_LEN)
            .map_err(|_| ClientError::PlannerAttached(inst.to_string()))?;
        let step = services::step_server(&services::step(node, inst, Access::Open)?)
            .map_err(|_| ClientError::PlannerAttached(inst.to_string()))?;
        let snapshot_listener =
            services::listener(&services::snapshot_ready(node, inst, Access::Open)?)?;
        let action_notifier =
            services::notifier(&services::action_ready(node, inst, Access::Open)?)?;
        Ok(Ports {
            session_service,
            session,
            step,
            snapshot_listener,
            action_notifier,
        })
    }

    /// The instance attached to.
    pub fn instance(&self) -> &str {
        &self.instance
    }

    /// True while the server's node is alive and holds the session service's client port
    /// (a SIGKILLed server's node is dead: it is cleaned up and counts as gone).
    fn server_present(&self) -> bool {
        node_state(self.node.config(), &self.server_name) == Some(true)
            && self.session_service.dynamic_config().number_of_clients() > 0
    }

    /// Serves episodes until the server shuts down, a signal arrives, or the end of the
    /// `max_episodes`-th episode. A vanished server is an error after `server_timeout`.
    pub fn run_episodes(
        &mut self,
        planner: &mut dyn Planner,
        max_episodes: Option<u64>,
    ) -> Result<RunSummary, ClientError> {
        let mut sum = RunSummary {
            stop: Stop::ServerShutdown,
            episodes: 0,
            steps: 0,
        };
        let mut mode: Option<WaitMode> = None; // Some while an episode runs
        let mut begun = 0u64; // headers accepted (an end message may be lost after a timeout)
        let mut last_check = Instant::now();
        let mut last_sent = Instant::now();
        let mut gone_since: Option<Instant> = None;
        let check_every = Duration::from_millis(50);
        loop {
            // session messages first: header, end, shutdown
            if let Some(req) = self
                .session
                .receive()
                .map_err(|e| services::receive_error("session message", &e))?
            {
                let msg: SessionMsg = wire::decode("session", req.payload())
                    .map_err(|e| ClientError::Protocol(e.to_string()))?;
                let mut ack = SessionAck {
                    schema_version: WIRE_SCHEMA_VERSION,
                    planner: planner.name(),
                    error: String::new(),
                    search_iterations: None,
                };
                let mut stop = None;
                match &msg {
                    SessionMsg::Header(h) => {
                        if h.schema_version != WIRE_SCHEMA_VERSION {
                            ack.error = format!(
                                "wire schema version {} but this planner speaks {WIRE_SCHEMA_VERSION}",
                                h.schema_version
                            );
                        } else if let Err(e) = planner.begin(h) {
                            ack.error = e;
                        } else {
                            mode = Some(h.wait_mode);
                            begun += 1;
                            ack.search_iterations = planner.search_iterations();
                        }
                        tracing::info!(episode = h.episode_id, scenario = %h.scenario_name, "episode header");
                    }
                    SessionMsg::End(e) => {
                        planner.end(e);
                        mode = None;
                        sum.episodes += 1;
                        tracing::info!(episode = e.episode_id, outcome = %e.outcome, "episode end");
                        if max_episodes.is_some_and(|m| begun >= m) {
                            stop = Some(Stop::Episodes);
                        }
                    }
                    SessionMsg::Shutdown => stop = Some(Stop::ServerShutdown),
                }
                if let Err(e) = services::reply(&req, &wire::encode(&ack), "session ack") {
                    tracing::warn!("session ack not sent: {e}");
                }
                if let Some(s) = stop {
                    sum.stop = s;
                    return Ok(sum);
                }
                continue;
            }
            // snapshots
            if let Some(req) = self
                .step
                .receive()
                .map_err(|e| services::receive_error("snapshot", &e))?
            {
                let action = planner.act_wire(req.payload());
                if let Err(e) = req.send_copy(action) {
                    // the simulator gave up on this request (timeout); it is not fatal
                    tracing::warn!(
                        "action for tick {} not delivered: {}",
                        action.tick,
                        services::send_error("action", &e)
                    );
                }
                drop(req);
                if mode == Some(WaitMode::Event) {
                    let _ = self.action_notifier.notify();
                }
                last_sent = Instant::now();
                sum.steps += 1;
                continue;
            }
            // nothing to do: liveness, signals, then wait
            if last_check.elapsed() >= check_every {
                last_check = Instant::now();
                if let Err(NodeWaitFailure::Interrupt | NodeWaitFailure::TerminationRequest) =
                    self.node.wait(Duration::ZERO)
                {
                    sum.stop = Stop::Signal;
                    return Ok(sum);
                }
                if self.server_present() {
                    gone_since = None;
                } else {
                    let since = *gone_since.get_or_insert_with(Instant::now);
                    if since.elapsed() >= self.server_timeout {
                        return Err(ClientError::ServerVanished {
                            instance: self.instance.clone(),
                            waited_ms: since.elapsed().as_millis() as u64,
                        });
                    }
                }
            }
            match mode {
                Some(WaitMode::Spin) => std::thread::yield_now(),
                // the next snapshot often comes within the spin window: poll until then
                Some(WaitMode::Event) if last_sent.elapsed() < services::EVENT_SPIN => {
                    std::thread::yield_now();
                }
                Some(WaitMode::Event) => {
                    let _ = self
                        .snapshot_listener
                        .timed_wait(|_| {}, Duration::from_millis(10));
                }
                // between episodes: latency does not matter
                None => std::thread::sleep(Duration::from_micros(500)),
            }
        }
    }

    /// Serves episodes until the server shuts down or a signal arrives.
    pub fn run(&mut self, planner: &mut dyn Planner) -> Result<RunSummary, ClientError> {
        self.run_episodes(planner, None)
    }
}

/// A control client of a server: start episodes, ask the status, shut it down.
pub struct ControlClient {
    instance: String,
    server_name: String,
    node: Node<ipc::Service>,
    service: SliceService,
    client: SliceClient,
}

impl ControlClient {
    /// Connects to the control service of an instance, waiting up to `timeout` for the server.
    pub fn connect(
        instance: &str,
        prefix: Option<&str>,
        timeout: Duration,
    ) -> Result<Self, ClientError> {
        let cfg = rulesim_ipc::config(prefix)?;
        let node = rulesim_ipc::create_node(&cfg, Role::Control, instance)?;
        let start = Instant::now();
        let server_name = names::server_node(instance);
        loop {
            // a dead server's services cannot be opened until it is cleaned up
            let _ = node_state(&cfg, &server_name);
            match services::control(&node, instance, Access::Open) {
                Ok(service) if service.dynamic_config().number_of_servers() > 0 => {
                    let client = services::slice_client(&service, CONTROL_SLICE_LEN)?;
                    return Ok(Self {
                        instance: instance.to_string(),
                        server_name,
                        node,
                        service,
                        client,
                    });
                }
                Ok(_) => {}
                Err(e) => {
                    if start.elapsed() >= timeout {
                        return Err(ClientError::NoServer {
                            instance: instance.to_string(),
                            waited_ms: start.elapsed().as_millis() as u64,
                            detail: e.to_string(),
                        });
                    }
                }
            }
            if start.elapsed() >= timeout {
                return Err(ClientError::NoServer {
                    instance: instance.to_string(),
                    waited_ms: start.elapsed().as_millis() as u64,
                    detail: "the control service has no server".into(),
                });
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Sends a request and waits for the reply. A server that disappears is
    /// [`ClientError::ServerVanished`]; no reply within `timeout` is an error too.
    pub fn request(
        &self,
        req: &wire::ControlRequest,
        timeout: Duration,
    ) -> Result<wire::ControlReply, ClientError> {
        use std::sync::atomic::{AtomicU32, Ordering};
        static COUNTER: AtomicU32 = AtomicU32::new(1);
        let request_id = (u64::from(std::process::id()) << 32)
            | u64::from(COUNTER.fetch_add(1, Ordering::Relaxed));
        let bytes = wire::encode(&wire::ControlEnvelope {
            request_id,
            request: req.clone(),
        });
        let pending = services::send_request(&self.client, &bytes, "control request")?;
        let start = Instant::now();
        let mut last_check = Instant::now();
        // a reply meant for another (dead) client can land here: skip it
        let mine = |payload: &[u8]| -> Result<Option<wire::ControlReply>, ClientError> {
            let env: wire::ControlReplyEnvelope = wire::decode("control reply", payload)
                .map_err(|e| ClientError::Protocol(e.to_string()))?;
            if env.request_id == request_id {
                Ok(Some(env.reply))
            } else {
                tracing::warn!(
                    got = env.request_id,
                    want = request_id,
                    "dropping a control reply meant for another request"
                );
                Ok(None)
            }
        };
        loop {
            if let Some(resp) = pending
                .receive()
                .map_err(|e| services::receive_error("control reply", &e))?
                && let Some(reply) = mine(resp.payload())?
            {
                return Ok(reply);
            }
            if last_check.elapsed() >= Duration::from_millis(50) {
                last_check = Instant::now();
                if node_state(self.node.config(), &self.server_name) != Some(true)
                    || self.service.dynamic_config().number_of_servers() == 0
                {
                    // a reply may have landed just before the server left
                    while let Some(resp) = pending
                        .receive()
                        .map_err(|e| services::receive_error("control reply", &e))?
                    {
                        if let Some(reply) = mine(resp.payload())? {
                            return Ok(reply);
                        }
                    }
                    return Err(ClientError::ServerVanished {
                        instance: self.instance.clone(),
                        waited_ms: start.elapsed().as_millis() as u64,
                    });
                }
            }
            if start.elapsed() >= timeout {
                return Err(ClientError::NoReply {
                    instance: self.instance.clone(),
                    waited_ms: timeout.as_millis() as u64,
                });
            }
            std::thread::sleep(Duration::from_micros(200));
        }
    }
}
