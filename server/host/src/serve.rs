//! The simulator server: iceoryx2 services of one instance, the episode lifecycle, the remote
//! planner of the lock-step loop, timeouts and fault handling.
//!
//! Services (`rulesim/<instance>/...`, layout in `schemas/WIRE.md`): `control` (this process
//! is the iceoryx2 server), `session` and `step` (this process is the iceoryx2 client, the
//! planner the server), and the `snapshot-ready` / `action-ready` events for event waiting.
//!
//! Faults never stop the server: a planner that dies, stalls past the step timeout, answers
//! for another tick or episode, or sends an invalid action ends the episode as `aborted` with
//! the reason ([`RemotePlanner`] returns a `PlanError`, the runner aborts and keeps the
//! recording up to that tick); the server then cleans up dead nodes and serves the next
//! request. Clocks are read here only, never in the world.

use std::path::Path;
use std::time::{Duration, Instant};

use iceoryx2::node::{NodeView, NodeWaitFailure};
use iceoryx2::port::client::Client;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::server::Server as IoxServer;
use iceoryx2::prelude::*;
use rulesim_schemas::EpisodeResult;
use rulesim_schemas::recording::SimParams;
use rulesim_schemas::wire::{
    self, Action, AgentHeader, AgentState, ControlEnvelope, ControlReply, ControlReplyEnvelope,
    ControlRequest, EpisodeEnd, EpisodeHeader, EpisodeRequest, FLAG_CHANGING, MAX_AGENTS,
    ServerStatus, SessionAck, SessionMsg, Snapshot, WIRE_SCHEMA_VERSION, WaitMode,
};
use rulesim_world::episode::PlanError;
use rulesim_world::{Planner, World};

use crate::load::load_scenario;
use crate::runner::run_episode;

/// Environment variable naming the iceoryx2 file prefix (same as `rulesim-client`'s).
pub const PREFIX_ENV: &str = "RULESIM_IOX_PREFIX";

/// What can stop the server from starting or running.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// Bad instance name or prefix.
    #[error("{0}")]
    Config(String),
    /// A live server of the instance exists.
    #[error("a rulesim server for instance '{0}' is already running")]
    AlreadyRunning(String),
    /// An iceoryx2 call failed.
    #[error("iceoryx2: {0}")]
    Ipc(String),
}

fn ipc<E: std::fmt::Debug>(what: &'static str) -> impl Fn(E) -> ServeError {
    move |e| ServeError::Ipc(format!("{what}: {e:?}"))
}

/// Server settings.
#[derive(Debug, Clone)]
pub struct ServeOptions {
    /// Instance name (services `rulesim/<instance>/...`).
    pub instance: String,
    /// iceoryx2 file prefix; `None` = `$RULESIM_IOX_PREFIX` or iceoryx2's default.
    pub prefix: Option<String>,
    /// How the lock-step loop waits.
    pub wait_mode: WaitMode,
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
}

impl ServeOptions {
    /// Defaults: spin waiting, 2 s step timeout, 10 s attach timeout, 5 s session timeout.
    pub fn new(instance: impl Into<String>) -> Self {
        Self {
            instance: instance.into(),
            prefix: None,
            wait_mode: WaitMode::Spin,
            step_timeout: Duration::from_millis(2000),
            attach_timeout: Duration::from_secs(10),
            session_timeout: Duration::from_secs(5),
            parent_pid: None,
        }
    }
}

/// The iceoryx2 configuration for a file prefix (`None`: `$RULESIM_IOX_PREFIX` if set, else
/// iceoryx2's global configuration).
pub fn iox_config(prefix: Option<&str>) -> Result<Config, ServeError> {
    let mut cfg = Config::global_config().clone();
    let env = std::env::var(PREFIX_ENV).ok();
    if let Some(p) = prefix.or(env.as_deref()).filter(|p| !p.is_empty()) {
        cfg.global.prefix = FileName::new(p.as_bytes()).map_err(|e| {
            ServeError::Config(format!(
                "'{p}' is not a valid iceoryx2 prefix (letters, digits, '_', '-', '.'): {e:?}"
            ))
        })?;
    }
    Ok(cfg)
}

fn service_name(s: &str) -> Result<ServiceName, ServeError> {
    ServiceName::new(s).map_err(|e| ServeError::Config(format!("service name {s}: {e:?}")))
}

/// Removes the resources of dead nodes (processes that died without cleaning up) whose name
/// satisfies `select`. Returns how many were removed.
///
/// Cleanup is always targeted, never `Node::try_cleanup_dead_nodes` while requests are held:
/// once a dead client's port is removed, a new client may reuse its connection slot, and an
/// `ActiveRequest` still held for the dead one would then alias the new client's request
/// (same channel and request id: a reply lands at the wrong client, and dropping the stale
/// request disconnects the new one). Measured with iceoryx2 0.10.0.
pub fn cleanup_dead_nodes(cfg: &Config, select: &dyn Fn(&str) -> bool) -> usize {
    let mut dead = Vec::new();
    let _ = Node::<ipc::Service>::list(cfg, |state| {
        if let NodeState::Dead(view) = state
            && view
                .details()
                .as_ref()
                .is_some_and(|d| select(d.name().as_str()))
        {
            dead.push(view);
        }
        CallbackProgression::Continue
    });
    let mut n = 0;
    for view in dead {
        if view.try_remove_stale_resources().is_ok() {
            n += 1;
        }
    }
    n
}

/// Removes the resources of every dead node of an instance (server, planners, control
/// clients: node names `rulesim-*/<instance>`).
pub fn cleanup_dead_nodes_of(cfg: &Config, instance: &str) -> usize {
    let suffix = format!("/{instance}");
    cleanup_dead_nodes(cfg, &|n| n.starts_with("rulesim-") && n.ends_with(&suffix))
}

/// Why a session message was not acknowledged.
#[derive(Debug, thiserror::Error)]
enum SessionError {
    /// No live planner holds the session service any more.
    #[error("planner process vanished")]
    Vanished,
    /// Anything else (timeout, iceoryx2 failure, undecodable ack).
    #[error("{0}")]
    Other(String),
}

type SliceServer = IoxServer<ipc::Service, [u8], (), [u8], ()>;
type SliceClient = Client<ipc::Service, [u8], (), [u8], ()>;
type StepClient = Client<ipc::Service, Snapshot, (), Action, ()>;
type RrFactory<Q, R> =
    iceoryx2::service::port_factory::request_response::PortFactory<ipc::Service, Q, (), R, ()>;
type ControlRequestPort = iceoryx2::active_request::ActiveRequest<ipc::Service, [u8], (), [u8], ()>;

/// A running server: the node and the ports of one instance.
pub struct SimServer {
    opts: ServeOptions,
    node: Node<ipc::Service>,
    control_service: RrFactory<[u8], [u8]>,
    control: SliceServer,
    session_service: RrFactory<[u8], [u8]>,
    session: SliceClient,
    step_service: RrFactory<Snapshot, Action>,
    step: StepClient,
    snapshot_notifier: Notifier<ipc::Service>,
    action_listener: Listener<ipc::Service>,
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

impl SimServer {
    /// Cleans up stale resources of dead processes of this instance and creates the services.
    pub fn start(opts: ServeOptions) -> Result<Self, ServeError> {
        let inst = opts.instance.as_str();
        if inst.is_empty() || inst.contains('/') {
            return Err(ServeError::Config(format!(
                "instance name '{inst}' must be non-empty and contain no '/'"
            )));
        }
        let cfg = iox_config(opts.prefix.as_deref())?;
        let stale = cleanup_dead_nodes_of(&cfg, inst);
        if stale > 0 {
            tracing::info!(stale, "removed resources of dead nodes of instance {inst}");
        }
        let node_name = NodeName::new(&format!("rulesim-server/{inst}"))
            .map_err(|e| ServeError::Config(format!("node name: {e:?}")))?;
        let node = NodeBuilder::new()
            .config(&cfg)
            .name(&node_name)
            .create::<ipc::Service>()
            .map_err(ipc("creating the node"))?;
        // installs the SIGTERM/SIGINT handlers now rather than at the first wait
        let _ = node.wait(Duration::ZERO);
        // a dead server's control service goes with its node; another process may be cleaning
        // it up right now (a planner that noticed the death): retry for a while, and call the
        // instance taken only while a live server node other than ours exists
        let control_name = service_name(&wire::service::control(inst))?;
        let started = Instant::now();
        let control_service = loop {
            let created = node
                .service_builder(&control_name)
                .request_response::<[u8], [u8]>()
                .max_servers(1)
                .max_clients(16)
                .create();
            match created {
                Ok(s) => break s,
                Err(iceoryx2::service::builder::request_response::RequestResponseCreateError::AlreadyExists) => {
                    let server_name = format!("rulesim-server/{inst}");
                    let mut other_alive = false;
                    let _ = Node::<ipc::Service>::list(&cfg, |state| {
                        if let NodeState::Alive(v) = &state
                            && v.id() != node.id()
                            && v.details().as_ref().is_some_and(|d| d.name().as_str() == server_name)
                        {
                            other_alive = true;
                        }
                        CallbackProgression::Continue
                    });
                    if other_alive || started.elapsed() >= Duration::from_secs(3) {
                        return Err(ServeError::AlreadyRunning(inst.to_string()));
                    }
                    cleanup_dead_nodes_of(&cfg, inst);
                    std::thread::sleep(Duration::from_millis(20));
                }
                Err(e) => return Err(ServeError::Ipc(format!("creating the control service: {e:?}"))),
            }
        };
        let control = control_service
            .server_builder()
            .initial_max_slice_len(4096)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .create()
            .map_err(ipc("creating the control server"))?;
        // open_or_create: a planner of a crashed server may still hold these services while
        // it waits out its server timeout; it then simply serves the new server
        let session_service = node
            .service_builder(&service_name(&wire::service::session(inst))?)
            .request_response::<[u8], [u8]>()
            .max_servers(1)
            .max_clients(1)
            .open_or_create()
            .map_err(ipc("creating the session service"))?;
        let session = session_service
            .client_builder()
            .initial_max_slice_len(16 * 1024)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .create()
            .map_err(ipc("creating the session client"))?;
        let step_service = node
            .service_builder(&service_name(&wire::service::step(inst))?)
            .request_response::<Snapshot, Action>()
            .max_servers(1)
            .max_clients(1)
            .max_active_requests_per_client(4)
            .open_or_create()
            .map_err(ipc("creating the step service"))?;
        let step = step_service
            .client_builder()
            .create()
            .map_err(ipc("creating the step client"))?;
        let snap_ev = node
            .service_builder(&service_name(&wire::service::snapshot_ready(inst))?)
            .event()
            .open_or_create()
            .map_err(ipc("creating the snapshot event"))?;
        let snapshot_notifier = snap_ev
            .notifier_builder()
            .create()
            .map_err(ipc("creating the snapshot notifier"))?;
        let act_ev = node
            .service_builder(&service_name(&wire::service::action_ready(inst))?)
            .event()
            .open_or_create()
            .map_err(ipc("creating the action event"))?;
        let action_listener = act_ev
            .listener_builder()
            .create()
            .map_err(ipc("creating the action listener"))?;
        tracing::info!(instance = inst, "server ready");
        Ok(Self {
            opts,
            node,
            control_service,
            control,
            session_service,
            session,
            step_service,
            step,
            snapshot_notifier,
            action_listener,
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

    /// True if a planner's ports are on the session and step services and the node that owns
    /// the session port is alive (a SIGKILLed planner's ports stay registered until cleanup).
    fn planner_attached(&self) -> bool {
        if self.session_service.dynamic_config().number_of_servers() == 0
            || self.step_service.dynamic_config().number_of_servers() == 0
        {
            return false;
        }
        let mut nodes = Vec::new();
        self.session_service.dynamic_config().list_servers(|d| {
            nodes.push(d.node_id);
            CallbackProgression::Continue
        });
        nodes.iter().all(|id| {
            matches!(
                Node::<ipc::Service>::state_of(self.node.config(), *id),
                Ok(Some(NodeState::Alive(_)))
            )
        })
    }

    /// Removes dead planner nodes of this instance (safe while requests are held).
    fn cleanup(&self) {
        let name = format!("rulesim-planner/{}", self.opts.instance);
        cleanup_dead_nodes(self.node.config(), &|n| n == name);
    }

    /// Removes every dead node of this instance; only while no control request is held.
    fn cleanup_idle(&self) {
        cleanup_dead_nodes_of(self.node.config(), &self.opts.instance);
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
            match self.control.receive() {
                Ok(Some(req)) => {
                    self.handle_control(req);
                    continue;
                }
                Ok(None) => {}
                Err(e) => tracing::warn!("control receive failed: {e:?}"),
            }
            if last_cleanup.elapsed() >= Duration::from_millis(500) {
                self.cleanup_idle();
                last_cleanup = Instant::now();
                if let Some(parent) = self.opts.parent_pid
                    && std::os::unix::process::parent_id() != parent
                {
                    tracing::warn!("the parent process {parent} is gone: stopping");
                    break ServeStop::Shutdown;
                }
            }
            if let Err(NodeWaitFailure::Interrupt | NodeWaitFailure::TerminationRequest) =
                self.node.wait(Duration::from_millis(1))
            {
                break ServeStop::Signal;
            }
        };
        for req in self.queue.drain(..) {
            reply_to(
                &req,
                &ControlReply::Refused("the server is shutting down".into()),
            );
        }
        if self.planner_attached() {
            let _ = self.session_call(&SessionMsg::Shutdown, Duration::from_millis(500));
        }
        // a reply lives in this process's shared memory: linger (bounded) until the control
        // clients have read it and left, or it may vanish with us
        let linger = Instant::now();
        while self.control_service.dynamic_config().number_of_clients() > 0
            && linger.elapsed() < Duration::from_millis(300)
        {
            std::thread::sleep(Duration::from_millis(2));
        }
        tracing::info!(?stop, "server stops");
        Ok(stop)
    }

    fn handle_control(&mut self, req: ControlRequestPort) {
        let reply = match decode_control(&req) {
            Err(e) => ControlReply::Refused(e.to_string()),
            Ok(env) => match env.request {
                ControlRequest::Status => ControlReply::Status(self.status(None)),
                ControlRequest::Shutdown => {
                    self.shutdown = true;
                    ControlReply::ShuttingDown
                }
                ControlRequest::StartEpisode(r) => match self.episode(&r) {
                    Ok(result) => ControlReply::Episode(result),
                    Err(msg) => ControlReply::Refused(msg),
                },
            },
        };
        reply_to(&req, &reply);
    }

    fn status(&self, running: Option<(u64, u64)>) -> ServerStatus {
        ServerStatus {
            schema_version: WIRE_SCHEMA_VERSION,
            instance: self.opts.instance.clone(),
            pid: std::process::id(),
            planner_attached: self.planner_attached(),
            episodes_served: self.episodes_served,
            running,
        }
    }

    /// Sends a session message and waits for the planner's acknowledgement. If the port that
    /// took the message goes away (a dead planner whose ports were still registered, cleaned
    /// up meanwhile) while another planner is attached, the message is sent again to it.
    fn session_call(&self, msg: &SessionMsg, timeout: Duration) -> Result<SessionAck, String> {
        self.session_call_typed(msg, timeout)
            .map_err(|e| e.to_string())
    }

    fn session_call_typed(
        &self,
        msg: &SessionMsg,
        timeout: Duration,
    ) -> Result<SessionAck, SessionError> {
        let bytes = wire::encode(msg);
        let send = || {
            self.session
                .loan_slice_uninit(bytes.len())
                .map_err(|e| SessionError::Other(format!("session loan failed: {e:?}")))?
                .write_from_slice(&bytes)
                .send()
                .map_err(|e| SessionError::Other(format!("session send failed: {e:?}")))
        };
        let mut pending = send()?;
        let start = Instant::now();
        let mut next_check = Duration::from_millis(5);
        loop {
            match pending.receive() {
                Ok(Some(resp)) => {
                    return wire::decode::<SessionAck>("session ack", resp.payload())
                        .map_err(|e| SessionError::Other(e.to_string()));
                }
                Ok(None) => {}
                Err(e) => {
                    return Err(SessionError::Other(format!(
                        "session receive failed: {e:?}"
                    )));
                }
            }
            let waited = start.elapsed();
            if waited >= timeout {
                return Err(SessionError::Other(format!(
                    "the planner did not acknowledge within {} ms",
                    timeout.as_millis()
                )));
            }
            if waited >= next_check {
                next_check = waited + Duration::from_millis(5);
                self.cleanup();
                if !pending.is_connected() {
                    // an answer may have landed between the receive above and this check
                    if let Ok(Some(resp)) = pending.receive() {
                        return wire::decode::<SessionAck>("session ack", resp.payload())
                            .map_err(|e| SessionError::Other(e.to_string()));
                    }
                    if !self.planner_attached() {
                        return Err(SessionError::Vanished);
                    }
                    tracing::info!("the session message went to a planner that is gone: resending");
                    pending = send()?;
                }
            }
            std::thread::sleep(Duration::from_micros(200));
        }
    }

    fn wait_for_planner(&self, timeout: Duration) -> bool {
        let start = Instant::now();
        loop {
            self.cleanup();
            if self.planner_attached() {
                return true;
            }
            if start.elapsed() >= timeout {
                return false;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// Runs one requested episode. `Err` = refused before it started.
    fn episode(&mut self, r: &EpisodeRequest) -> Result<EpisodeResult, String> {
        let inst = self.opts.instance.clone();
        let _span = tracing::info_span!("episode", scenario = %r.scenario, seed = r.seed).entered();
        let mut loaded = load_scenario(Path::new(&r.scenario)).map_err(|e| e.to_string())?;
        if let Some(ego) = r.ego {
            loaded = loaded.with_ego(ego).map_err(|e| e.to_string())?;
        }
        if let Some(secs) = r.time_limit_s {
            loaded = loaded.with_time_limit(secs).map_err(|e| e.to_string())?;
        }
        let scenario_ego = *loaded.scenario.ego.get_ref();
        let params = SimParams::default();
        let probe = loaded.episode(r.seed, params).map_err(|e| e.to_string())?;
        let book = if r.no_rules {
            None
        } else {
            Some(
                match &r.rules {
                    Some(p) => crate::rules::load_rules(Path::new(p)),
                    None => crate::rules::bundled_rules(),
                }
                .map_err(|e| e.to_string())?,
            )
        };
        if let Some(b) = &book {
            probe
                .clone()
                .with_rules(b.clone())
                .map_err(|e| format!("rule set {}: {e}", b.source().name))?;
        }
        let attach = r.attach_timeout_ms.map_or(self.opts.attach_timeout, |ms| {
            Duration::from_millis(ms.into())
        });
        let attach_deadline = Instant::now() + attach;
        let step_timeout = r.step_timeout_ms.map_or(self.opts.step_timeout, |ms| {
            Duration::from_millis(ms.into())
        });
        let episode_id = self.next_episode;
        self.next_episode += 1;
        let header = EpisodeHeader {
            schema_version: WIRE_SCHEMA_VERSION,
            episode_id,
            scenario_name: loaded.scenario.name.clone(),
            scenario_path: loaded.scenario_src.name.clone(),
            scenario_text: loaded.scenario_src.text.clone(),
            map_path: loaded.map_src.name.clone(),
            map_text: loaded.map_src.text.clone(),
            ego: scenario_ego,
            seed: r.seed,
            step_ms: params.step_ms,
            substeps: params.substeps,
            max_ticks: probe.limits().max_ticks,
            step_timeout_ms: u32::try_from(step_timeout.as_millis()).unwrap_or(u32::MAX),
            wait_mode: self.opts.wait_mode,
            agents: loaded
                .scenario
                .agents
                .iter()
                .map(|a| {
                    let a = a.get_ref();
                    AgentHeader {
                        id: a.id,
                        length: a.length,
                        width: a.width,
                        entry_tick: a.entry_tick,
                        behavior: a.behavior.clone(),
                    }
                })
                .collect(),
            rules_text: book
                .as_ref()
                .map(|b| b.source().text.clone())
                .unwrap_or_default(),
        };
        drop(probe);
        let header = SessionMsg::Header(header);
        let ack = loop {
            let left = attach_deadline.saturating_duration_since(Instant::now());
            if !self.wait_for_planner(left) {
                return Err(format!(
                    "no planner attached to instance '{inst}' within {} ms",
                    attach.as_millis()
                ));
            }
            match self.session_call_typed(&header, self.opts.session_timeout) {
                Ok(ack) => break ack,
                // the planner seen was one that just died: wait for the next one
                Err(SessionError::Vanished) if Instant::now() < attach_deadline => {}
                Err(e) => return Err(format!("the planner did not take the episode header: {e}")),
            }
        };
        if !ack.error.is_empty() {
            return Err(format!(
                "planner '{}' refused the episode: {}",
                ack.planner, ack.error
            ));
        }
        let mut remote = RemotePlanner {
            server: self,
            name: ack.planner.clone(),
            episode_id,
            seed: r.seed,
            timeout: step_timeout,
            min_gap: f64::NAN,
            violations: book
                .as_ref()
                .map(|b| vec![0; b.rules().len()])
                .unwrap_or_default(),
            iterations: 0,
        };
        let record = r.record.as_deref().map(Path::new);
        let result = run_episode(&loaded, r.seed, &mut remote, book.as_ref(), record, None);
        self.cleanup();
        let result = result.map_err(|e| e.to_string())?;
        if self.planner_attached() {
            let end = SessionMsg::End(EpisodeEnd {
                episode_id,
                outcome: result.outcome,
                reason: result.reason.clone(),
                steps: result.steps,
                final_digest: u64::from_str_radix(&result.final_digest, 16).unwrap_or(0),
            });
            if let Err(e) = self.session_call(&end, Duration::from_millis(500)) {
                tracing::warn!("episode end not acknowledged: {e}");
            }
        }
        self.episodes_served += 1;
        tracing::info!(outcome = %result.outcome, steps = result.steps, "episode done");
        Ok(result)
    }

    /// Lock-step round trips with the attached planner on a fixed snapshot, for
    /// `rulesim bench ipc`: sends a bench header (empty scenario) with `mode`, then `steps`
    /// snapshot -> action exchanges; returns each round trip in nanoseconds and the wall time
    /// of the whole loop.
    pub fn bench_lockstep(
        &mut self,
        steps: u64,
        mode: WaitMode,
        snapshot: &Snapshot,
    ) -> Result<(Vec<u64>, Duration), String> {
        if !self.wait_for_planner(self.opts.attach_timeout) {
            return Err(format!(
                "no planner attached to instance '{}' within {} ms",
                self.opts.instance,
                self.opts.attach_timeout.as_millis()
            ));
        }
        self.opts.wait_mode = mode;
        let episode_id = self.next_episode;
        self.next_episode += 1;
        let header = EpisodeHeader {
            schema_version: WIRE_SCHEMA_VERSION,
            episode_id,
            scenario_name: "bench".into(),
            scenario_path: String::new(),
            scenario_text: String::new(),
            map_path: String::new(),
            map_text: String::new(),
            ego: snapshot.ego.id,
            seed: 0,
            step_ms: 200,
            substeps: 2,
            max_ticks: steps,
            step_timeout_ms: u32::try_from(self.opts.step_timeout.as_millis()).unwrap_or(u32::MAX),
            wait_mode: mode,
            agents: Vec::new(),
            rules_text: String::new(),
        };
        let ack = self.session_call(&SessionMsg::Header(header), self.opts.session_timeout)?;
        if !ack.error.is_empty() {
            return Err(ack.error);
        }
        let mut remote = RemotePlanner {
            server: self,
            name: ack.planner,
            episode_id,
            seed: 0,
            timeout: Duration::ZERO,
            min_gap: f64::NAN,
            violations: Vec::new(),
            iterations: 0,
        };
        remote.timeout = remote.server.opts.step_timeout;
        let mut rtts = Vec::with_capacity(steps as usize);
        let t0 = Instant::now();
        for tick in 0..steps {
            let mut snap = *snapshot;
            snap.episode_id = episode_id;
            snap.tick = tick;
            let t = Instant::now();
            remote.exchange(snap).map_err(|e| e.0)?;
            rtts.push(t.elapsed().as_nanos() as u64);
        }
        let wall = t0.elapsed();
        let end = SessionMsg::End(EpisodeEnd {
            episode_id,
            outcome: rulesim_schemas::Outcome::Timeout,
            reason: None,
            steps,
            final_digest: 0,
        });
        self.session_call(&end, Duration::from_millis(500))?;
        Ok((rtts, wall))
    }

    /// Tells an attached planner to exit (as at shutdown).
    pub fn release_planner(&self) {
        if self.planner_attached() {
            let _ = self.session_call(&SessionMsg::Shutdown, Duration::from_millis(500));
        }
    }

    /// While an episode runs: answers status requests, queues new episode requests (one
    /// episode at a time), takes shutdown requests (the running episode is then aborted).
    /// Returns true if the server must stop.
    fn poll_control_busy(&mut self, episode_id: u64, tick: u64) -> bool {
        while let Ok(Some(req)) = self.control.receive() {
            let reply = match decode_control(&req).map(|e| e.request) {
                Err(e) => ControlReply::Refused(e.to_string()),
                Ok(ControlRequest::Status) => {
                    ControlReply::Status(self.status(Some((episode_id, tick))))
                }
                Ok(ControlRequest::Shutdown) => {
                    self.shutdown = true;
                    ControlReply::ShuttingDown
                }
                Ok(ControlRequest::StartEpisode(_)) => {
                    self.queue.push_back(req);
                    continue;
                }
            };
            reply_to(&req, &reply);
        }
        if let Err(NodeWaitFailure::Interrupt | NodeWaitFailure::TerminationRequest) =
            self.node.wait(Duration::ZERO)
        {
            self.shutdown = true;
        }
        self.shutdown
    }
}

fn decode_control(req: &ControlRequestPort) -> Result<ControlEnvelope, wire::DecodeError> {
    wire::decode::<ControlEnvelope>("control", req.payload())
}

/// Replies to a control request, echoing its id (0 if it did not decode).
fn reply_to(req: &ControlRequestPort, reply: &ControlReply) {
    let request_id = decode_control(req).map_or(0, |e| e.request_id);
    let bytes = wire::encode(&ControlReplyEnvelope {
        request_id,
        reply: reply.clone(),
    });
    let sent = req
        .loan_slice_uninit(bytes.len())
        .map_err(|e| format!("{e:?}"))
        .map(|r| r.write_from_slice(&bytes))
        .and_then(|r| r.send().map_err(|e| format!("{e:?}")));
    if let Err(e) = sent {
        // the control client may have gone; the server carries on
        tracing::warn!("control reply not delivered: {e}");
    }
}

/// The planner of the lock-step loop, seen from the world: sends a [`Snapshot`] and waits for
/// the [`Action`] with a timeout, validating episode id, tick and action.
struct RemotePlanner<'a> {
    server: &'a mut SimServer,
    name: String,
    episode_id: u64,
    seed: u64,
    timeout: Duration,
    min_gap: f64,
    /// Violations per rule so far (rule set order), for the snapshots.
    violations: Vec<u32>,
    /// The search iterations the planner reported with its last action (0: none).
    iterations: u32,
}

/// Fills one agent's wire state.
fn agent_state(w: &World, i: usize) -> AgentState {
    let v = &w.vehicles()[i];
    let f = w.frame(i, v.corridor);
    AgentState {
        id: v.id,
        lane: u32::from(w.lane_of(i)),
        corridor: u32::from(v.corridor),
        flags: if v.changing { FLAG_CHANGING } else { 0 },
        x: v.state.x,
        y: v.state.y,
        theta: v.state.theta,
        v: v.state.v,
        accel: v.last_accel,
        steer: v.last_steer,
        length: v.length,
        width: v.width,
        s: f.s,
        d: f.d,
    }
}

/// The snapshot of a world at its current tick (the nearest [`MAX_AGENTS`] others, ascending
/// id; ties in distance go to the lower id).
pub fn snapshot_of(w: &World, episode_id: u64, planner_seed: u64, min_gap: f64) -> Snapshot {
    let ei = w.ego_index();
    let ego = agent_state(w, ei);
    let mut idx: Vec<(f64, u32, usize)> = w
        .vehicles()
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != ei)
        .map(|(i, v)| {
            let dx = v.state.x - ego.x;
            let dy = v.state.y - ego.y;
            (dx * dx + dy * dy, v.id, i)
        })
        .collect();
    let total = idx.len();
    if idx.len() > MAX_AGENTS {
        idx.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        idx.truncate(MAX_AGENTS);
    }
    idx.sort_by_key(|e| e.1);
    let mut s = Snapshot {
        schema_version: WIRE_SCHEMA_VERSION,
        n_others: idx.len() as u32,
        episode_id,
        tick: w.tick(),
        planner_seed,
        sim_time_s: w.time(),
        min_front_gap_m: min_gap,
        others_exited: w.exited(),
        n_others_total: total as u32,
        ego,
        ..Snapshot::default()
    };
    for (k, (_, _, i)) in idx.iter().enumerate() {
        s.others[k] = agent_state(w, *i);
    }
    s
}

impl Planner for RemotePlanner<'_> {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn decide(
        &mut self,
        world: &World,
        seed: u64,
    ) -> Result<rulesim_schemas::EgoAction, PlanError> {
        let tick = world.tick();
        debug_assert_eq!(seed, rulesim_world::episode::planner_seed(self.seed, tick));
        if let Some((_, gap)) = world.leader_on(world.ego_index(), world.ego_corridor()) {
            self.min_gap = if self.min_gap.is_nan() {
                gap
            } else {
                self.min_gap.min(gap)
            };
        }
        let mut snap = snapshot_of(world, self.episode_id, seed, self.min_gap);
        let n = self.violations.len().min(wire::MAX_RULES);
        snap.n_rules = n as u32;
        snap.violations[..n].copy_from_slice(&self.violations[..n]);
        self.exchange(snap)
    }

    fn iterations_per_decision(&self) -> Option<u32> {
        (self.iterations > 0).then_some(self.iterations)
    }

    fn observe(&mut self, e: &rulesim_world::Episode) {
        if let Some(l) = e.ltl() {
            self.violations.clear();
            self.violations.extend(l.tallies().iter().map(|t| t.count));
        }
    }
}

impl RemotePlanner<'_> {
    /// Sends one snapshot and waits for its action (timeout, liveness, validation).
    fn exchange(&mut self, snap: Snapshot) -> Result<rulesim_schemas::EgoAction, PlanError> {
        let tick = snap.tick;
        let srv = &mut *self.server;
        let pending = srv
            .step
            .loan_uninit()
            .map_err(|e| PlanError(format!("cannot loan a snapshot: {e:?}")))?
            .write_payload(snap)
            .send()
            .map_err(|e| PlanError(format!("cannot send the snapshot: {e:?}")))?;
        let event = srv.opts.wait_mode == WaitMode::Event;
        if event {
            let _ = srv.snapshot_notifier.notify();
        }
        let start = Instant::now();
        let mut next_check = Duration::from_millis(20);
        loop {
            match pending.receive() {
                Ok(Some(resp)) => {
                    let a: Action = *resp.payload();
                    if a.episode_id != self.episode_id {
                        return Err(PlanError(format!(
                            "planner answered for episode {} in episode {}",
                            a.episode_id, self.episode_id
                        )));
                    }
                    if a.tick != tick {
                        return Err(PlanError(format!(
                            "planner answered for tick {} at tick {tick}",
                            a.tick
                        )));
                    }
                    self.iterations = a.iterations;
                    return a.to_ego().map_err(|e| PlanError(e.to_string()));
                }
                Ok(None) => {}
                Err(e) => return Err(PlanError(format!("cannot receive the action: {e:?}"))),
            }
            let waited = start.elapsed();
            if waited >= self.timeout {
                return Err(PlanError(format!(
                    "planner timed out after {} ms at tick {tick}",
                    self.timeout.as_millis()
                )));
            }
            if waited >= next_check {
                next_check = waited + Duration::from_millis(20);
                srv.cleanup();
                if !pending.is_connected() || !srv.planner_attached() {
                    // an answer may have landed between the receive above and this check
                    if let Ok(Some(resp)) = pending.receive() {
                        let a: Action = *resp.payload();
                        if a.episode_id == self.episode_id && a.tick == tick {
                            return a.to_ego().map_err(|e| PlanError(e.to_string()));
                        }
                    }
                    return Err(PlanError("planner process vanished".into()));
                }
                if srv.poll_control_busy(self.episode_id, tick) {
                    return Err(PlanError("server shutting down".into()));
                }
            }
            if event {
                let _ = srv
                    .action_listener
                    .timed_wait(|_| {}, Duration::from_millis(5));
            } else {
                std::thread::yield_now();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rulesim_world::synthetic::dense_merge;

    #[test]
    fn snapshots_carry_the_world_and_the_nearest_others_in_id_order() {
        let ep = dense_merge(10, 7);
        let w = ep.world();
        let s = snapshot_of(w, 4, 99, f64::NAN);
        assert_eq!((s.episode_id, s.tick, s.planner_seed), (4, 0, 99));
        assert_eq!(s.schema_version, WIRE_SCHEMA_VERSION);
        assert_eq!(s.ego.id, w.ego_id());
        assert_eq!(s.n_others as usize, w.vehicles().len() - 1);
        assert_eq!(s.n_others_total, s.n_others);
        let ids: Vec<u32> = s.others().iter().map(|a| a.id).collect();
        assert!(ids.windows(2).all(|p| p[0] < p[1]), "{ids:?}");
        assert!(!ids.contains(&s.ego.id));
        assert_eq!((s.n_rules, s.violations), (0, [0; wire::MAX_RULES]));

        // more agents than fit: the nearest ones are kept
        let big = dense_merge(MAX_AGENTS + 8, 7);
        let w = big.world();
        let s = snapshot_of(w, 1, 0, 3.0);
        assert_eq!(s.n_others as usize, MAX_AGENTS);
        assert_eq!(s.n_others_total as usize, w.vehicles().len() - 1);
        let dist = |a: &AgentState| (a.x - s.ego.x).hypot(a.y - s.ego.y);
        let farthest_kept = s.others().iter().map(dist).fold(0.0, f64::max);
        let kept: Vec<u32> = s.others().iter().map(|a| a.id).collect();
        for (i, v) in w.vehicles().iter().enumerate() {
            if v.id != s.ego.id && !kept.contains(&v.id) {
                assert!(dist(&agent_state(w, i)) >= farthest_kept);
            }
        }
    }
}
