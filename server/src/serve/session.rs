//! Session messages to the attached planner (episode header, end, shutdown) and waiting for a
//! planner to attach.

use std::time::{Duration, Instant};

use rulesim_ipc::services::{SlicePending, send_request};
use rulesim_schemas::wire::{self, SessionAck, SessionMsg};

use super::SimServer;

/// Why a session message was not acknowledged.
#[derive(Debug, thiserror::Error)]
pub(super) enum SessionError {
    /// No live planner holds the session service any more.
    #[error("planner process vanished")]
    Vanished,
    /// The message could not be sent or the answer not received.
    #[error(transparent)]
    Ipc(#[from] rulesim_ipc::IpcError),
    /// The planner did not answer in time.
    #[error("the planner did not acknowledge within {0} ms")]
    Timeout(u128),
    /// The answer did not decode.
    #[error(transparent)]
    Decode(#[from] wire::DecodeError),
}

impl SimServer {
    /// Sends a session message and waits for the planner's acknowledgement (errors as text).
    pub(super) fn session_call(
        &self,
        msg: &SessionMsg,
        timeout: Duration,
    ) -> Result<SessionAck, String> {
        self.session_call_typed(msg, timeout)
            .map_err(|e| e.to_string())
    }

    /// Sends a session message and waits for the planner's acknowledgement. If the port that
    /// took the message goes away (a dead planner whose ports were still registered, cleaned
    /// up meanwhile) while another planner is attached, the message is sent again to it.
    pub(super) fn session_call_typed(
        &self,
        msg: &SessionMsg,
        timeout: Duration,
    ) -> Result<SessionAck, SessionError> {
        let bytes = wire::encode(msg);
        let send = || -> Result<SlicePending, SessionError> {
            Ok(send_request(
                &self.ports.session,
                &bytes,
                "session message",
            )?)
        };
        let ack = |payload: &[u8]| -> Result<SessionAck, SessionError> {
            Ok(wire::decode::<SessionAck>("session ack", payload)?)
        };
        let mut pending = send()?;
        let start = Instant::now();
        let mut next_check = Duration::from_millis(5);
        loop {
            match pending.receive() {
                Ok(Some(resp)) => return ack(resp.payload()),
                Ok(None) => {}
                Err(e) => {
                    return Err(rulesim_ipc::services::receive_error("session ack", &e).into());
                }
            }
            let waited = start.elapsed();
            if waited >= timeout {
                return Err(SessionError::Timeout(timeout.as_millis()));
            }
            if waited >= next_check {
                next_check = waited + Duration::from_millis(5);
                self.ports.cleanup();
                if !pending.is_connected() {
                    // an answer may have landed between the receive above and this check
                    if let Ok(Some(resp)) = pending.receive() {
                        return ack(resp.payload());
                    }
                    if !self.ports.planner_attached() {
                        return Err(SessionError::Vanished);
                    }
                    tracing::info!("the session message went to a planner that is gone: resending");
                    pending = send()?;
                }
            }
            std::thread::sleep(Duration::from_micros(200));
        }
    }

    /// Waits up to `timeout` for a planner to attach.
    pub(super) fn wait_for_planner(&self, timeout: Duration) -> bool {
        let start = Instant::now();
        loop {
            self.ports.cleanup();
            if self.ports.planner_attached() {
                return true;
            }
            if start.elapsed() >= timeout {
                return false;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}
