//! The services of an instance with the limits every side declares, their ports with the loan
//! sizes, and sending slices.
//!
//! The simulator creates every service; planners and control clients open them. Both declare
//! the same limits (the constants below; iceoryx2 checks on open that an existing service
//! offers at least what the opener declares), so a service created by another build with
//! smaller limits is refused with a readable error instead of failing later. The values are
//! listed in `schemas/WIRE.md` ("Service limits").

use iceoryx2::active_request::ActiveRequest;
use iceoryx2::pending_response::PendingResponse;
use iceoryx2::port::client::Client;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::server::Server;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::event::EventCreateError;
use iceoryx2::service::builder::request_response::RequestResponseCreateError;
use iceoryx2::service::port_factory::{event, request_response};
use rulesim_schemas::wire::{Action, Snapshot};

use crate::error::reason;
use crate::{IpcError, names};

/// A `[u8]` -> `[u8]` request-response service (control, session).
pub type SliceService = request_response::PortFactory<ipc::Service, [u8], (), [u8], ()>;
/// The step service, `Snapshot` -> `Action`.
pub type StepService = request_response::PortFactory<ipc::Service, Snapshot, (), Action, ()>;
/// An event service (snapshot-ready, action-ready).
pub type EventService = event::PortFactory<ipc::Service>;
/// The iceoryx2 server port of a slice service.
pub type SliceServer = Server<ipc::Service, [u8], (), [u8], ()>;
/// The iceoryx2 client port of a slice service.
pub type SliceClient = Client<ipc::Service, [u8], (), [u8], ()>;
/// The iceoryx2 server port of the step service (the planner's).
pub type StepServer = Server<ipc::Service, Snapshot, (), Action, ()>;
/// The iceoryx2 client port of the step service (the simulator's).
pub type StepClient = Client<ipc::Service, Snapshot, (), Action, ()>;
/// A received slice request, to be answered.
pub type SliceRequest = ActiveRequest<ipc::Service, [u8], (), [u8], ()>;
/// A sent slice request, waiting for its response.
pub type SlicePending = PendingResponse<ipc::Service, [u8], (), [u8], ()>;

/// How a process gets to a service.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    /// Create it; an existing one is [`IpcError::ServiceExists`] (the simulator's `control`:
    /// a second live server of an instance is refused).
    Create,
    /// Open it, or create it if missing (the simulator's other services: a planner of a
    /// crashed server may still hold them and then serves the restarted server).
    OpenOrCreate,
    /// Open an existing one (planners and control clients).
    Open,
}

/// The limits of a request-response service.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// iceoryx2 server ports (who answers).
    pub max_servers: usize,
    /// iceoryx2 client ports (who asks).
    pub max_clients: usize,
    /// Requests one client may have in flight.
    pub max_active_requests_per_client: usize,
    /// Responses buffered per request.
    pub max_response_buffer_size: usize,
    /// Requests one client may have loaned and not yet sent.
    pub max_loaned_requests: usize,
    /// Responses one pending request may hold at once.
    pub max_borrowed_responses_per_pending_response: usize,
}

/// `control`: one simulator answers, up to 16 control clients ask at a time (iceoryx2's
/// default buffers).
pub const CONTROL_LIMITS: Limits = Limits {
    max_servers: 1,
    max_clients: 16,
    max_active_requests_per_client: 4,
    max_response_buffer_size: 2,
    max_loaned_requests: 2,
    max_borrowed_responses_per_pending_response: 2,
};

/// `session`: one planner answers (the attach: a second planner's server port is refused),
/// the simulator is the one client.
pub const SESSION_LIMITS: Limits = Limits {
    max_servers: 1,
    max_clients: 1,
    ..CONTROL_LIMITS
};

/// `step`: one planner, one simulator; lock-step has one request in flight, 4 leave room for
/// requests the simulator gave up on (timeouts) that the planner still answers.
pub const STEP_LIMITS: Limits = SESSION_LIMITS;

/// Notifiers and listeners of each event service (iceoryx2's defaults): one each in use, the
/// rest for planners and servers that died and are not cleaned up yet.
pub const EVENT_MAX_NOTIFIERS: usize = 16;
/// See [`EVENT_MAX_NOTIFIERS`].
pub const EVENT_MAX_LISTENERS: usize = 16;

/// With event waiting, how long a side polls (yielding the CPU between polls) after it sent
/// before it sleeps on its listener: an answer that comes within this window skips the
/// scheduler round trip of a wake-up (9-80 µs on the VM), a slow planner still gets the CPU
/// after it. A reading of the time, never part of the simulation.
pub const EVENT_SPIN: std::time::Duration = std::time::Duration::from_micros(200);

/// Initial largest control message (bytes) of both control ports; larger ones grow the port's
/// memory by powers of two.
pub const CONTROL_SLICE_LEN: usize = 4096;
/// Initial largest session message of the simulator's port (bytes): an episode header carries
/// the scenario, map and rule set texts. Grows by powers of two.
pub const SESSION_REQUEST_SLICE_LEN: usize = 16 * 1024;
/// Initial largest session acknowledgement of the planner's port (bytes). Grows by powers of
/// two.
pub const SESSION_ACK_SLICE_LEN: usize = 4096;

macro_rules! limited {
    ($builder:expr, $l:expr) => {
        $builder
            .max_servers($l.max_servers)
            .max_clients($l.max_clients)
            .max_active_requests_per_client($l.max_active_requests_per_client)
            .max_response_buffer_size($l.max_response_buffer_size)
            .max_loaned_requests($l.max_loaned_requests)
            .max_borrowed_responses_per_pending_response(
                $l.max_borrowed_responses_per_pending_response,
            )
    };
}

macro_rules! get {
    ($builder:expr, $name:expr, $access:expr, $exists:path) => {
        match $access {
            Access::Create => $builder.create().map_err(|e| match e {
                $exists => IpcError::ServiceExists {
                    service: $name.to_string(),
                },
                e => service_error("create", $name, &e),
            }),
            Access::OpenOrCreate => $builder
                .open_or_create()
                .map_err(|e| service_error("open or create", $name, &e)),
            Access::Open => $builder
                .open()
                .map_err(|e| service_error("open", $name, &e)),
        }
    };
}

fn service_error(access: &'static str, service: &str, e: &impl std::fmt::Debug) -> IpcError {
    IpcError::Service {
        access,
        service: service.to_string(),
        reason: reason(e),
    }
}

fn slice_service(
    node: &Node<ipc::Service>,
    name: &str,
    limits: &Limits,
    access: Access,
) -> Result<SliceService, IpcError> {
    let b = limited!(
        node.service_builder(&names::service_name(name)?)
            .request_response::<[u8], [u8]>(),
        limits
    );
    get!(b, name, access, RequestResponseCreateError::AlreadyExists)
}

fn event_service(
    node: &Node<ipc::Service>,
    name: &str,
    access: Access,
) -> Result<EventService, IpcError> {
    let b = node
        .service_builder(&names::service_name(name)?)
        .event()
        .max_notifiers(EVENT_MAX_NOTIFIERS)
        .max_listeners(EVENT_MAX_LISTENERS);
    get!(b, name, access, EventCreateError::AlreadyExists)
}

/// The `control` service of an instance.
pub fn control(
    node: &Node<ipc::Service>,
    instance: &str,
    access: Access,
) -> Result<SliceService, IpcError> {
    slice_service(
        node,
        &names::control_service(instance),
        &CONTROL_LIMITS,
        access,
    )
}

/// The `session` service of an instance.
pub fn session(
    node: &Node<ipc::Service>,
    instance: &str,
    access: Access,
) -> Result<SliceService, IpcError> {
    slice_service(
        node,
        &names::session_service(instance),
        &SESSION_LIMITS,
        access,
    )
}

/// The `step` service of an instance.
pub fn step(
    node: &Node<ipc::Service>,
    instance: &str,
    access: Access,
) -> Result<StepService, IpcError> {
    let name = names::step_service(instance);
    let b = limited!(
        node.service_builder(&names::service_name(&name)?)
            .request_response::<Snapshot, Action>(),
        &STEP_LIMITS
    );
    get!(b, &name, access, RequestResponseCreateError::AlreadyExists)
}

/// The `snapshot-ready` event service of an instance.
pub fn snapshot_ready(
    node: &Node<ipc::Service>,
    instance: &str,
    access: Access,
) -> Result<EventService, IpcError> {
    event_service(node, &names::snapshot_ready_service(instance), access)
}

/// The `action-ready` event service of an instance.
pub fn action_ready(
    node: &Node<ipc::Service>,
    instance: &str,
    access: Access,
) -> Result<EventService, IpcError> {
    event_service(node, &names::action_ready_service(instance), access)
}

fn port_error(
    port: &'static str,
    service: &impl PortFactory,
    e: &impl std::fmt::Debug,
) -> IpcError {
    IpcError::Port {
        port,
        service: service.name().as_str().to_string(),
        reason: reason(e),
    }
}

/// The iceoryx2 server port of a slice service, answering with slices of up to
/// `initial_len` bytes at first ([`CONTROL_SLICE_LEN`], [`SESSION_ACK_SLICE_LEN`]).
pub fn slice_server(service: &SliceService, initial_len: usize) -> Result<SliceServer, IpcError> {
    service
        .server_builder()
        .initial_max_slice_len(initial_len)
        .allocation_strategy(AllocationStrategy::PowerOfTwo)
        .create()
        .map_err(|e| port_error("server", service, &e))
}

/// The iceoryx2 client port of a slice service, asking with slices of up to `initial_len`
/// bytes at first ([`CONTROL_SLICE_LEN`], [`SESSION_REQUEST_SLICE_LEN`]).
pub fn slice_client(service: &SliceService, initial_len: usize) -> Result<SliceClient, IpcError> {
    service
        .client_builder()
        .initial_max_slice_len(initial_len)
        .allocation_strategy(AllocationStrategy::PowerOfTwo)
        .create()
        .map_err(|e| port_error("client", service, &e))
}

/// The planner's port of the step service.
pub fn step_server(service: &StepService) -> Result<StepServer, IpcError> {
    service
        .server_builder()
        .create()
        .map_err(|e| port_error("server", service, &e))
}

/// The simulator's port of the step service.
pub fn step_client(service: &StepService) -> Result<StepClient, IpcError> {
    service
        .client_builder()
        .create()
        .map_err(|e| port_error("client", service, &e))
}

/// A notifier of an event service.
pub fn notifier(service: &EventService) -> Result<Notifier<ipc::Service>, IpcError> {
    service
        .notifier_builder()
        .create()
        .map_err(|e| port_error("notifier", service, &e))
}

/// A listener of an event service.
pub fn listener(service: &EventService) -> Result<Listener<ipc::Service>, IpcError> {
    service
        .listener_builder()
        .create()
        .map_err(|e| port_error("listener", service, &e))
}

/// Sends `bytes` as one request (`what` names the message in errors).
pub fn send_request(
    client: &SliceClient,
    bytes: &[u8],
    what: &'static str,
) -> Result<SlicePending, IpcError> {
    let send_error = |e: &dyn std::fmt::Debug| IpcError::Send {
        what,
        reason: reason(&e),
    };
    client
        .loan_slice_uninit(bytes.len())
        .map_err(|e| send_error(&e))?
        .write_from_slice(bytes)
        .send()
        .map_err(|e| send_error(&e))
}

/// Answers a request with `bytes` (`what` names the message in errors).
pub fn reply(request: &SliceRequest, bytes: &[u8], what: &'static str) -> Result<(), IpcError> {
    let send_error = |e: &dyn std::fmt::Debug| IpcError::Send {
        what,
        reason: reason(&e),
    };
    request
        .loan_slice_uninit(bytes.len())
        .map_err(|e| send_error(&e))?
        .write_from_slice(bytes)
        .send()
        .map_err(|e| send_error(&e))
}

/// A receive failure as an error (`what` names the message).
pub fn receive_error(what: &'static str, e: &impl std::fmt::Debug) -> IpcError {
    IpcError::Receive {
        what,
        reason: reason(e),
    }
}

/// A send failure as an error (`what` names the message).
pub fn send_error(what: &'static str, e: &impl std::fmt::Debug) -> IpcError {
    IpcError::Send {
        what,
        reason: reason(e),
    }
}
