//! The control plane's request side, shared by every process that serves control requests
//! (the simulator server, the evaluation daemon): creating the control service of an
//! instance, bounded decoding of a request envelope and the reply that echoes its id.

// the control service's creation retries for a while: a clock
#![allow(clippy::disallowed_types, clippy::disallowed_methods)]

use std::time::{Duration, Instant};

use iceoryx2::config::Config;
use iceoryx2::prelude::*;
use rulesim_schemas::wire::{self, ControlEnvelope, ControlReply, ControlReplyEnvelope};

use crate::services::{Access, SliceRequest, SliceService};
use crate::{IpcError, names};

/// Creates the control service of `instance` for the node `node` (the instance's server
/// node): `Ok(None)` when a live server node other than `node` holds it. A dead server's
/// service goes with its node, and another process may be cleaning it up right now (a planner
/// that noticed the death): retried for 3 s, cleaning up dead nodes meanwhile.
pub fn create_control_service(
    cfg: &Config,
    node: &Node<ipc::Service>,
    instance: &str,
) -> Result<Option<SliceService>, IpcError> {
    let started = Instant::now();
    loop {
        match crate::services::control(node, instance, Access::Create) {
            Ok(s) => return Ok(Some(s)),
            Err(IpcError::ServiceExists { .. }) => {
                let other_alive =
                    crate::other_live_node(cfg, &names::server_node(instance), node.id());
                if other_alive || started.elapsed() >= Duration::from_secs(3) {
                    return Ok(None);
                }
                crate::cleanup_instance(cfg, instance);
                std::thread::sleep(Duration::from_millis(20));
            }
            Err(e) => return Err(e),
        }
    }
}

/// The largest control message decoded (bytes): a request names a few paths of at most 4096
/// bytes and a few numbers, so anything larger is refused unread (decoding it would allocate
/// its size, which the allocator then keeps).
pub const MAX_CONTROL_BYTES: usize = 64 * 1024;

/// Decodes a received control request, refusing one over [`MAX_CONTROL_BYTES`] unread.
pub fn decode_control(req: &SliceRequest) -> Result<ControlEnvelope, wire::DecodeError> {
    let bytes = req.payload();
    if bytes.len() > MAX_CONTROL_BYTES {
        return Err(wire::DecodeError {
            what: "control",
            message: format!(
                "{} bytes, at most {MAX_CONTROL_BYTES} for a control message",
                bytes.len()
            ),
        });
    }
    wire::decode::<ControlEnvelope>("control", bytes)
}

/// Replies to a control request, echoing its id (its leading varint if it did not decode, 0
/// without one); a reply the client did not wait for is logged, not an error.
pub fn reply_to(req: &SliceRequest, reply: &ControlReply) {
    let request_id = decode_control(req)
        .map(|e| e.request_id)
        .ok()
        .or_else(|| wire::leading_u64(req.payload()))
        .unwrap_or(0);
    let bytes = wire::encode(&ControlReplyEnvelope {
        request_id,
        reply: reply.clone(),
    });
    if let Err(e) = crate::services::reply(req, &bytes, "control reply") {
        tracing::warn!("control reply not delivered: {e}");
    }
}
