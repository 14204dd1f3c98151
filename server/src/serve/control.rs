//! Control requests: served between episodes, and while an episode waits for the planner
//! (status answered, episode requests queued, shutdown taken).

use iceoryx2::node::NodeWaitFailure;
use rulesim_ipc::services::SliceRequest;
use rulesim_schemas::wire::{
    self, ControlEnvelope, ControlReply, ControlReplyEnvelope, ControlRequest, ServerStatus,
    WIRE_SCHEMA_VERSION,
};

use super::SimServer;

/// A received control request, held until it is answered.
pub(super) type ControlRequestPort = SliceRequest;

impl SimServer {
    /// Serves one control request between episodes.
    pub(super) fn handle_control(&mut self, req: ControlRequestPort) {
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
                ControlRequest::Cancel => {
                    ControlReply::Refused("no episode is running: nothing to cancel".into())
                }
            },
        };
        reply_to(&req, &reply);
    }

    pub(super) fn status(&self, running: Option<(u64, u64)>) -> ServerStatus {
        ServerStatus {
            schema_version: WIRE_SCHEMA_VERSION,
            instance: self.opts.instance.clone(),
            pid: std::process::id(),
            planner_attached: self.ports.planner_attached(),
            episodes_served: self.episodes_served,
            running,
        }
    }

    /// While an episode runs: answers status requests, queues new episode requests (one
    /// episode at a time), takes shutdown requests (the running episode is then aborted) and
    /// cancel requests. Returns what the running episode must do.
    pub(super) fn poll_control_busy(&mut self, episode_id: u64, tick: u64) -> Busy {
        let mut cancel = false;
        while let Ok(Some(req)) = self.ports.control.receive() {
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
                Ok(ControlRequest::Cancel) => {
                    cancel = true;
                    ControlReply::Cancelled(episode_id)
                }
            };
            reply_to(&req, &reply);
        }
        if let Err(NodeWaitFailure::Interrupt | NodeWaitFailure::TerminationRequest) =
            self.ports.node.wait(std::time::Duration::ZERO)
        {
            self.shutdown = true;
        }
        if self.shutdown {
            Busy::Shutdown
        } else if cancel {
            Busy::Cancel
        } else {
            Busy::Continue
        }
    }
}

/// What a running episode does after [`SimServer::poll_control_busy`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Busy {
    /// Go on.
    Continue,
    /// Abort: the server stops.
    Shutdown,
    /// Abort with the reason `cancelled`.
    Cancel,
}

/// The largest control message the server decodes (bytes): a request names at most three paths
/// of at most 4096 bytes and a few numbers, so anything larger is refused unread (decoding it
/// would allocate its size, which the allocator then keeps).
pub(super) const MAX_CONTROL_BYTES: usize = 64 * 1024;

fn decode_control(req: &ControlRequestPort) -> Result<ControlEnvelope, wire::DecodeError> {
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

/// Replies to a control request, echoing its id (0 if it did not decode).
pub(super) fn reply_to(req: &ControlRequestPort, reply: &ControlReply) {
    let request_id = decode_control(req)
        .map(|e| e.request_id)
        .ok()
        .or_else(|| wire::leading_u64(req.payload()))
        .unwrap_or(0);
    let bytes = wire::encode(&ControlReplyEnvelope {
        request_id,
        reply: reply.clone(),
    });
    if let Err(e) = rulesim_ipc::services::reply(req, &bytes, "control reply") {
        // the control client may have gone; the server carries on
        tracing::warn!("control reply not delivered: {e}");
    }
}
