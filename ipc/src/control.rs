//! The control plane's request side, shared by every process that serves control requests
//! (the simulator server, the evaluation daemon): bounded decoding of a request envelope and
//! the reply that echoes its id.

use rulesim_schemas::wire::{self, ControlEnvelope, ControlReply, ControlReplyEnvelope};

use crate::services::SliceRequest;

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
