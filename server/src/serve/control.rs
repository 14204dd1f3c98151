//! Control requests: served between episodes, and while an episode waits for the planner
//! (status answered, episode requests queued, shutdown taken).

use iceoryx2::node::NodeWaitFailure;
use rulesim_ipc::control::{decode_control, reply_to};
use rulesim_ipc::services::SliceRequest;
use rulesim_schemas::wire::{ControlReply, ControlRequest, ServerStatus, WIRE_SCHEMA_VERSION};

use super::SimServer;

/// The refusal of a job request: jobs go to an evaluation daemon.
const NOT_A_DAEMON: &str =
    "this is a simulator server: evaluation jobs go to an evaluation daemon (rulesim evald)";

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
                ControlRequest::SubmitJob(_)
                | ControlRequest::ListJobs
                | ControlRequest::JobStatus(_)
                | ControlRequest::CancelJob(_) => ControlReply::Refused(NOT_A_DAEMON.into()),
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
                Ok(
                    ControlRequest::SubmitJob(_)
                    | ControlRequest::ListJobs
                    | ControlRequest::JobStatus(_)
                    | ControlRequest::CancelJob(_),
                ) => ControlReply::Refused(NOT_A_DAEMON.into()),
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
