//! The names of an instance's nodes and services: the only place they are spelled.
//!
//! Services are `rulesim/<instance>/<service>`; nodes `rulesim-<role>/<instance>`. Node names
//! matter for liveness (a planner looks for the live node [`server_node`]) and for cleanup,
//! which is always targeted by name (`schemas/WIRE.md`, "Processes and services").

use iceoryx2::prelude::{NodeName, ServiceName};

use crate::IpcError;

/// Checks that an instance name can name services: non-empty, no `/`.
pub fn check_instance(instance: &str) -> Result<(), IpcError> {
    if instance.is_empty() || instance.contains('/') {
        return Err(IpcError::Instance(instance.to_string()));
    }
    Ok(())
}

/// The simulator server's node: `rulesim-server/<instance>`.
pub fn server_node(instance: &str) -> String {
    format!("rulesim-server/{instance}")
}

/// A planner's node: `rulesim-planner/<instance>`.
pub fn planner_node(instance: &str) -> String {
    format!("rulesim-planner/{instance}")
}

/// A control client's node: `rulesim-control/<instance>`.
pub fn control_node(instance: &str) -> String {
    format!("rulesim-control/{instance}")
}

/// True if `node` is one of an instance's nodes (any role): `rulesim-*/<instance>`.
pub fn is_node_of(node: &str, instance: &str) -> bool {
    node.starts_with("rulesim-")
        && node
            .strip_suffix(instance)
            .is_some_and(|rest| rest.ends_with('/'))
}

/// Control: request-response `[u8]` -> `[u8]` (`ControlEnvelope` -> `ControlReplyEnvelope`);
/// the simulator is the iceoryx2 server.
pub fn control_service(instance: &str) -> String {
    format!("rulesim/{instance}/control")
}

/// Session: request-response `[u8]` -> `[u8]` (`SessionMsg` -> `SessionAck`); the simulator
/// is the iceoryx2 client, the planner the server.
pub fn session_service(instance: &str) -> String {
    format!("rulesim/{instance}/session")
}

/// Step: request-response `Snapshot` -> `Action`, one request in flight; the simulator is
/// the iceoryx2 client, the planner the server.
pub fn step_service(instance: &str) -> String {
    format!("rulesim/{instance}/step")
}

/// Event, simulator -> planner: "a snapshot is waiting" (event waiting only).
pub fn snapshot_ready_service(instance: &str) -> String {
    format!("rulesim/{instance}/snapshot-ready")
}

/// Event, planner -> simulator: "an action is waiting" (event waiting only).
pub fn action_ready_service(instance: &str) -> String {
    format!("rulesim/{instance}/action-ready")
}

/// A node name as iceoryx2 takes it.
pub fn node_name(name: &str) -> Result<NodeName, IpcError> {
    NodeName::new(name).map_err(|e| IpcError::Name {
        what: "node",
        name: name.to_string(),
        reason: crate::error::reason(&e),
    })
}

/// A service name as iceoryx2 takes it.
pub fn service_name(name: &str) -> Result<ServiceName, IpcError> {
    ServiceName::new(name).map_err(|e| IpcError::Name {
        what: "service",
        name: name.to_string(),
        reason: crate::error::reason(&e),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_of_an_instance() {
        assert_eq!(server_node("a"), "rulesim-server/a");
        assert_eq!(session_service("a"), "rulesim/a/session");
        assert!(is_node_of(&planner_node("demo"), "demo"));
        assert!(is_node_of(&control_node("demo"), "demo"));
        assert!(!is_node_of("rulesim-server/xdemo", "demo"));
        assert!(!is_node_of("other/demo", "demo"));
        assert!(check_instance("a/b").is_err());
        assert!(check_instance("").is_err());
        assert!(check_instance("run-1").is_ok());
    }
}
