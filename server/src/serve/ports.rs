//! The server's iceoryx2 node and ports of one instance, planner liveness and cleanup.

use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;
use rulesim_ipc::services::{
    self, CONTROL_SLICE_LEN, SESSION_REQUEST_SLICE_LEN, SliceClient, SliceServer, SliceService,
    StepClient, StepService,
};
use rulesim_ipc::{Access, Role, names};

use super::{ServeError, ServeOptions};

/// The node and the ports of one instance.
pub(super) struct Ports {
    pub(super) instance: String,
    pub(super) node: Node<ipc::Service>,
    pub(super) control_service: SliceService,
    pub(super) control: SliceServer,
    pub(super) session_service: SliceService,
    pub(super) session: SliceClient,
    pub(super) step_service: StepService,
    pub(super) step: StepClient,
    pub(super) snapshot_notifier: Notifier<ipc::Service>,
    pub(super) action_listener: Listener<ipc::Service>,
}

impl Ports {
    /// Cleans up stale resources of dead processes of the instance and creates the services.
    pub(super) fn open(opts: &ServeOptions) -> Result<Ports, ServeError> {
        let inst = opts.instance.as_str();
        names::check_instance(inst)?;
        let cfg = rulesim_ipc::config(opts.prefix.as_deref())?;
        let stale = rulesim_ipc::cleanup_instance(&cfg, inst);
        if stale > 0 {
            tracing::info!(stale, "removed resources of dead nodes of instance {inst}");
        }
        let node = rulesim_ipc::create_node(&cfg, Role::Server, inst)?;
        // installs the SIGTERM/SIGINT handlers now rather than at the first wait
        let _ = node.wait(Duration::ZERO);
        let control_service = rulesim_ipc::control::create_control_service(&cfg, &node, inst)?
            .ok_or_else(|| ServeError::AlreadyRunning(inst.to_string()))?;
        let control = services::slice_server(&control_service, CONTROL_SLICE_LEN)?;
        // open_or_create: a planner of a crashed server may still hold these services while
        // it waits out its server timeout; it then simply serves the new server
        let session_service = services::session(&node, inst, Access::OpenOrCreate)?;
        let session = services::slice_client(&session_service, SESSION_REQUEST_SLICE_LEN)?;
        let step_service = services::step(&node, inst, Access::OpenOrCreate)?;
        let step = services::step_client(&step_service)?;
        let snapshot_notifier = services::notifier(&services::snapshot_ready(
            &node,
            inst,
            Access::OpenOrCreate,
        )?)?;
        let action_listener =
            services::listener(&services::action_ready(&node, inst, Access::OpenOrCreate)?)?;
        Ok(Ports {
            instance: inst.to_string(),
            node,
            control_service,
            control,
            session_service,
            session,
            step_service,
            step,
            snapshot_notifier,
            action_listener,
        })
    }

    /// True if a planner's ports are on the session and step services and the node that owns
    /// the session port is alive (a SIGKILLed planner's ports stay registered until cleanup).
    pub(super) fn planner_attached(&self) -> bool {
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
        nodes
            .into_iter()
            .all(|id| rulesim_ipc::node_alive(self.node.config(), id))
    }

    /// Removes dead planner nodes of this instance (safe while requests are held).
    pub(super) fn cleanup(&self) {
        rulesim_ipc::cleanup_role(self.node.config(), Role::Planner, &self.instance);
    }

    /// Removes every dead node of this instance; only while no control request is held.
    pub(super) fn cleanup_idle(&self) {
        rulesim_ipc::cleanup_instance(self.node.config(), &self.instance);
    }
}
