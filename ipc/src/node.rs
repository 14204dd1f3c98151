//! The iceoryx2 configuration, node creation, node liveness and targeted dead-node cleanup.
//!
//! Cleanup is always targeted by node name, never `Node::try_cleanup_dead_nodes` while
//! requests are held: once a dead client's port is removed, a new client may reuse its
//! connection slot, and an `ActiveRequest` still held for the dead one would then alias the
//! new client's request (same channel and request id: a reply lands at the wrong client, and
//! dropping the stale request disconnects the new one). Measured with iceoryx2 0.10.0.

use iceoryx2::identifiers::UniqueNodeId;
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;

use crate::error::reason;
use crate::{IpcError, PREFIX_ENV, names};

/// The iceoryx2 configuration for a file prefix (`None`: `$RULESIM_IOX_PREFIX` if set and not
/// empty, else iceoryx2's global configuration).
pub fn config(prefix: Option<&str>) -> Result<Config, IpcError> {
    let mut cfg = Config::global_config().clone();
    let env = std::env::var(PREFIX_ENV).ok();
    if let Some(p) = prefix.or(env.as_deref()).filter(|p| !p.is_empty()) {
        cfg.global.prefix = FileName::new(p.as_bytes()).map_err(|e| IpcError::Prefix {
            prefix: p.to_string(),
            reason: reason(&e),
        })?;
    }
    Ok(cfg)
}

/// The role of a process on an instance, which names its node.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// The simulator server (`rulesim serve`).
    Server,
    /// A planner (`rulesim plan`, a Python planner).
    Planner,
    /// A control client (`rulesim episode`, `status`, `shutdown`, `run`).
    Control,
}

impl Role {
    /// The node name of this role on an instance.
    pub fn node_name(self, instance: &str) -> String {
        match self {
            Role::Server => names::server_node(instance),
            Role::Planner => names::planner_node(instance),
            Role::Control => names::control_node(instance),
        }
    }
}

/// Creates the node of a role on an instance.
pub fn create_node(
    cfg: &Config,
    role: Role,
    instance: &str,
) -> Result<Node<ipc::Service>, IpcError> {
    let name = role.node_name(instance);
    NodeBuilder::new()
        .config(cfg)
        .name(&names::node_name(&name)?)
        .create::<ipc::Service>()
        .map_err(|e| IpcError::Node {
            name,
            reason: reason(&e),
        })
}

/// The state of the node named `name`: `Some(true)` alive, `Some(false)` dead (its resources
/// are then removed), `None` not found.
pub fn node_state(cfg: &Config, name: &str) -> Option<bool> {
    let mut found = None;
    let mut dead = Vec::new();
    let _ = Node::<ipc::Service>::list(cfg, |state| {
        match state {
            NodeState::Alive(v) if named(v.details().as_ref().map(|d| d.name()), name) => {
                found = Some(true);
            }
            NodeState::Dead(v) if named(v.details().as_ref().map(|d| d.name()), name) => {
                dead.push(v);
            }
            _ => {}
        }
        CallbackProgression::Continue
    });
    if !dead.is_empty() && found.is_none() {
        found = Some(false);
    }
    for v in dead {
        let _ = v.try_remove_stale_resources();
    }
    found
}

fn named(node: Option<&NodeName>, name: &str) -> bool {
    node.is_some_and(|n| n.as_str() == name)
}

/// True if a live node named `name` other than `me` exists.
pub fn other_live_node(cfg: &Config, name: &str, me: &UniqueNodeId) -> bool {
    let mut alive = false;
    let _ = Node::<ipc::Service>::list(cfg, |state| {
        if let NodeState::Alive(v) = &state
            && v.id() != me
            && named(v.details().as_ref().map(|d| d.name()), name)
        {
            alive = true;
        }
        CallbackProgression::Continue
    });
    alive
}

/// True if the node with this id is alive.
pub fn node_alive(cfg: &Config, id: UniqueNodeId) -> bool {
    matches!(
        Node::<ipc::Service>::state_of(cfg, id),
        Ok(Some(NodeState::Alive(_)))
    )
}

/// Removes the resources of dead nodes (processes that died without cleaning up) whose name
/// satisfies `select`. Returns how many were removed.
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
    let mut removed = 0;
    for view in dead {
        if view.try_remove_stale_resources().is_ok() {
            removed += 1;
        }
    }
    removed
}

/// Removes the resources of the dead nodes of one role on an instance (safe while requests
/// are held when the role is not [`Role::Control`]).
pub fn cleanup_role(cfg: &Config, role: Role, instance: &str) -> usize {
    let name = role.node_name(instance);
    cleanup_dead_nodes(cfg, &|n| n == name)
}

/// Removes the resources of every dead node of an instance (server, planners, control
/// clients); only while no control request is held.
pub fn cleanup_instance(cfg: &Config, instance: &str) -> usize {
    cleanup_dead_nodes(cfg, &|n| names::is_node_of(n, instance))
}
