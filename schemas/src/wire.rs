//! The iceoryx2 wire: fixed-size `#[repr(C)]` messages for the lock-step loop, bincode
//! messages for everything of variable size, and the service names. `schemas/WIRE.md`
//! describes the same layout byte by byte for clients in other languages.
//!
//! Fixed-size messages ([`Snapshot`], [`AgentState`], [`Action`]) derive iceoryx2's
//! `ZeroCopySend` with an explicit `#[type_name]`: a peer in any language must declare the
//! same type name, size and alignment or the service will not open. Variable data
//! ([`SessionMsg`], [`SessionAck`], [`ControlRequest`], [`ControlReply`]) travels as
//! bincode-2 bytes (`standard` config, serde) in `[u8]` slice payloads.
//!
//! The derive expands to `unsafe impl ZeroCopySend`, which the workspace's `unsafe_code`
//! lint would refuse; this module alone allows it (see `schemas/Cargo.toml`). The impls are
//! sound because every type here is `#[repr(C)]`, `Copy`, self-contained (no pointers, no
//! heap) and made only of integers, floats and arrays of them.

#![allow(unsafe_code)]

use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use serde::{Deserialize, Serialize};

use crate::action::{EgoAction, MacroAction};
use crate::result::{EpisodeResult, Outcome};
use crate::scenario::BehaviorSpec;

/// Version of the wire layout; every fixed-size message and every bincode message carries it.
/// Bump it on any change of a layout, a type name or a bincode message.
pub const WIRE_SCHEMA_VERSION: u32 = 1;
/// Maximum number of other agents in a [`Snapshot`] (the nearest ones to the ego).
pub const MAX_AGENTS: usize = 32;
/// Maximum number of rules whose violation counts a [`Snapshot`] carries.
pub const MAX_RULES: usize = 16;

/// iceoryx2 type name of [`Snapshot`].
pub const SNAPSHOT_TYPE_NAME: &str = "rulesim::Snapshot.v1";
/// iceoryx2 type name of [`AgentState`].
pub const AGENT_STATE_TYPE_NAME: &str = "rulesim::AgentState.v1";
/// iceoryx2 type name of [`Action`].
pub const ACTION_TYPE_NAME: &str = "rulesim::Action.v1";

/// `Snapshot::status`: the episode is running.
pub const STATUS_RUNNING: u32 = 0;

/// `AgentState::flags` bit: the agent is changing lanes.
pub const FLAG_CHANGING: u32 = 1;
/// `AgentState::lane` / `corridor` value when unknown.
pub const NO_INDEX: u32 = u32::MAX;

/// One vehicle in a snapshot. 96 bytes, alignment 8.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("rulesim::AgentState.v1")]
#[repr(C)]
pub struct AgentState {
    /// Agent id (as in the scenario).
    pub id: u32,
    /// Index of the lane the box centre is in or nearest to (map order), or [`NO_INDEX`].
    pub lane: u32,
    /// Index of the corridor (lane and successors) the agent follows, or [`NO_INDEX`].
    pub corridor: u32,
    /// Bit set: [`FLAG_CHANGING`].
    pub flags: u32,
    /// x of the box centre (m).
    pub x: f64,
    /// y of the box centre (m).
    pub y: f64,
    /// Heading (rad, in (-pi, pi]).
    pub theta: f64,
    /// Speed (m/s, >= 0).
    pub v: f64,
    /// Acceleration applied in the last step (m/s²).
    pub accel: f64,
    /// Steering angle applied in the last step (rad).
    pub steer: f64,
    /// Box length (m).
    pub length: f64,
    /// Box width (m).
    pub width: f64,
    /// Frenet arc length along `corridor` (m).
    pub s: f64,
    /// Frenet lateral offset from `corridor`'s centerline, left positive (m).
    pub d: f64,
}

/// The per-tick request from the simulator to the planner. 3296 bytes, alignment 8.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("rulesim::Snapshot.v1")]
#[repr(C)]
pub struct Snapshot {
    /// [`WIRE_SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Number of valid entries in `others` (0..=[`MAX_AGENTS`]).
    pub n_others: u32,
    /// The episode this snapshot belongs to (from the episode header).
    pub episode_id: u64,
    /// The tick the action is for.
    pub tick: u64,
    /// This tick's planner seed (`planner_seed(episode seed, tick)`), for planners that sample.
    pub planner_seed: u64,
    /// Simulated time at `tick` (s).
    pub sim_time_s: f64,
    /// Evaluator status: minimum gap to the ego's leader so far (m), NaN if none yet.
    pub min_front_gap_m: f64,
    /// Evaluator status: [`STATUS_RUNNING`] (snapshots are only sent while the episode runs;
    /// the outcome comes with the episode end).
    pub status: u32,
    /// Evaluator status: other vehicles that left at the exit so far.
    pub others_exited: u32,
    /// Number of other active agents in the world (may exceed `n_others`).
    pub n_others_total: u32,
    /// Number of valid entries in `violations` (0 until rule sets land).
    pub n_rules: u32,
    /// Violation count per rule so far (filled once rule sets land; zeros now).
    pub violations: [u32; MAX_RULES],
    /// The ego.
    pub ego: AgentState,
    /// The other agents nearest to the ego, ascending id; entries past `n_others` are zero.
    pub others: [AgentState; MAX_AGENTS],
}

impl Default for Snapshot {
    fn default() -> Self {
        Self {
            schema_version: WIRE_SCHEMA_VERSION,
            n_others: 0,
            episode_id: 0,
            tick: 0,
            planner_seed: 0,
            sim_time_s: 0.0,
            min_front_gap_m: f64::NAN,
            status: STATUS_RUNNING,
            others_exited: 0,
            n_others_total: 0,
            n_rules: 0,
            violations: [0; MAX_RULES],
            ego: AgentState::default(),
            others: [AgentState::default(); MAX_AGENTS],
        }
    }
}

impl Snapshot {
    /// The valid other agents.
    pub fn others(&self) -> &[AgentState] {
        let n = (self.n_others as usize).min(MAX_AGENTS);
        &self.others[..n]
    }
}

/// `Action::kind` of a macro action.
pub const ACTION_MACRO: u32 = 0;
/// `Action::kind` of a raw control.
pub const ACTION_RAW: u32 = 1;

/// The planner's reply to a [`Snapshot`]. 48 bytes, alignment 8.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("rulesim::Action.v1")]
#[repr(C)]
pub struct Action {
    /// [`WIRE_SCHEMA_VERSION`].
    pub schema_version: u32,
    /// [`ACTION_MACRO`] or [`ACTION_RAW`].
    pub kind: u32,
    /// Must echo the snapshot's `episode_id`.
    pub episode_id: u64,
    /// Must echo the snapshot's `tick`.
    pub tick: u64,
    /// For [`ACTION_MACRO`]: the macro action's wire index ([`MacroAction::index`]).
    pub macro_action: u32,
    /// Zero.
    pub reserved: u32,
    /// For [`ACTION_RAW`]: acceleration (m/s²), finite.
    pub accel: f64,
    /// For [`ACTION_RAW`]: steering angle (rad), finite.
    pub steer: f64,
}

/// Why an [`Action`] was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ActionError {
    /// Another schema version.
    #[error("invalid action: schema version {0}, expected {WIRE_SCHEMA_VERSION}")]
    Version(u32),
    /// Neither macro nor raw.
    #[error("invalid action: unknown kind {0} (0 = macro, 1 = raw)")]
    Kind(u32),
    /// A macro index out of range.
    #[error("invalid action: unknown macro primitive {0} (0..=6)")]
    Macro(u32),
    /// A non-finite raw control.
    #[error("invalid action: raw {0} {1}")]
    NotFinite(&'static str, f64),
}

impl Action {
    /// The wire form of an ego action for a snapshot's episode and tick.
    pub fn new(episode_id: u64, tick: u64, action: EgoAction) -> Self {
        let mut a = Action {
            schema_version: WIRE_SCHEMA_VERSION,
            episode_id,
            tick,
            ..Action::default()
        };
        match action {
            EgoAction::Macro(m) => {
                a.kind = ACTION_MACRO;
                a.macro_action = u32::from(m.index());
            }
            EgoAction::Raw { accel, steer } => {
                a.kind = ACTION_RAW;
                a.accel = accel;
                a.steer = steer;
            }
        }
        a
    }

    /// The ego action, checked: known kind and primitive, finite raw controls.
    pub fn to_ego(&self) -> Result<EgoAction, ActionError> {
        if self.schema_version != WIRE_SCHEMA_VERSION {
            return Err(ActionError::Version(self.schema_version));
        }
        match self.kind {
            ACTION_MACRO => u8::try_from(self.macro_action)
                .ok()
                .and_then(MacroAction::from_index)
                .map(EgoAction::Macro)
                .ok_or(ActionError::Macro(self.macro_action)),
            ACTION_RAW => {
                if !self.accel.is_finite() {
                    return Err(ActionError::NotFinite("accel", self.accel));
                }
                if !self.steer.is_finite() {
                    return Err(ActionError::NotFinite("steer", self.steer));
                }
                Ok(EgoAction::Raw {
                    accel: self.accel,
                    steer: self.steer,
                })
            }
            k => Err(ActionError::Kind(k)),
        }
    }
}

/// How the two sides of the lock-step loop wait for each other.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum WaitMode {
    /// Busy polling with `yield_now` (lowest latency, one core per side while an episode runs).
    #[default]
    Spin,
    /// iceoryx2 events: the sender notifies, the receiver sleeps in the listener.
    Event,
}

/// One agent's static description in the episode header.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AgentHeader {
    /// Agent id.
    pub id: u32,
    /// Box length (m).
    pub length: f64,
    /// Box width (m).
    pub width: f64,
    /// The tick the agent appears.
    pub entry_tick: u64,
    /// The scenario's behavior parameter overrides (absent = the paper's defaults).
    pub behavior: BehaviorSpec,
}

/// Everything a planner needs to build its prediction model, sent before the first snapshot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeHeader {
    /// [`WIRE_SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Unique per server run, echoed by every [`Action`].
    pub episode_id: u64,
    /// Scenario name.
    pub scenario_name: String,
    /// Scenario path as the server read it.
    pub scenario_path: String,
    /// Scenario file text.
    pub scenario_text: String,
    /// Map path as the server resolved it.
    pub map_path: String,
    /// Map file text.
    pub map_text: String,
    /// Ego agent id.
    pub ego: u32,
    /// Episode seed.
    pub seed: u64,
    /// World step (ms).
    pub step_ms: u32,
    /// Integration sub-steps per world step.
    pub substeps: u32,
    /// The episode times out at this tick.
    pub max_ticks: u64,
    /// The server's per-step timeout (ms).
    pub step_timeout_ms: u32,
    /// How the server waits in this episode (the planner should wait the same way).
    pub wait_mode: WaitMode,
    /// Every agent with its behavior parameters.
    pub agents: Vec<AgentHeader>,
    /// The rule set's text (filled once rule sets land; empty now).
    pub rules_text: String,
}

/// How an episode ended, sent to the planner after the last step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeEnd {
    /// The episode.
    pub episode_id: u64,
    /// The outcome.
    pub outcome: Outcome,
    /// Why, for aborted episodes.
    pub reason: Option<String>,
    /// Number of world steps.
    pub steps: u64,
    /// Final state digest.
    pub final_digest: u64,
}

/// A request on the session service (simulator -> planner), bincode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum SessionMsg {
    /// A new episode starts (variant index 0).
    Header(EpisodeHeader),
    /// The episode ended (variant index 1).
    End(EpisodeEnd),
    /// The server stops; the planner should exit cleanly (variant index 2).
    Shutdown,
}

/// The planner's reply on the session service, bincode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionAck {
    /// [`WIRE_SCHEMA_VERSION`].
    pub schema_version: u32,
    /// The planner's name (reported in results and recordings).
    pub planner: String,
    /// Empty if the planner accepts the message; else why it cannot play the episode.
    pub error: String,
}

/// What a control client asks for one episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRequest {
    /// Scenario file path (as the server process sees it).
    pub scenario: String,
    /// Episode seed.
    pub seed: u64,
    /// The ego agent; `None` = the scenario's. Must equal the scenario's for now (recordings
    /// store the scenario text, so another ego would not replay).
    pub ego: Option<u32>,
    /// Per-step planner timeout (ms); `None` = the server's default.
    pub step_timeout_ms: Option<u32>,
    /// How long to wait for a planner to attach (ms); `None` = the server's default.
    pub attach_timeout_ms: Option<u32>,
    /// Write the recording here (a path the server process can write).
    pub record: Option<String>,
}

/// A request on the control service, bincode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ControlRequest {
    /// Run one episode with the attached planner and reply with its result.
    StartEpisode(EpisodeRequest),
    /// Reply with the server's status.
    Status,
    /// Stop the server (after the running episode is aborted).
    Shutdown,
}

/// The server's status.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ServerStatus {
    /// [`WIRE_SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Instance name.
    pub instance: String,
    /// Server process id.
    pub pid: u32,
    /// True if a planner is attached.
    pub planner_attached: bool,
    /// Episodes finished since start.
    pub episodes_served: u64,
    /// The running episode's id and tick, if any.
    pub running: Option<(u64, u64)>,
}

/// A reply on the control service, bincode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ControlReply {
    /// The episode's result (also for aborted episodes).
    Episode(EpisodeResult),
    /// The request could not be served (bad scenario, no planner, busy, ...).
    Refused(String),
    /// The status.
    Status(ServerStatus),
    /// The server is shutting down.
    ShuttingDown,
}

/// Service names of an instance: `rulesim/<instance>/<service>`.
pub mod service {
    /// Control: request-response `[u8]` -> `[u8]` ([`super::ControlRequest`] ->
    /// [`super::ControlReply`]); the simulator is the iceoryx2 server.
    pub fn control(instance: &str) -> String {
        format!("rulesim/{instance}/control")
    }
    /// Session: request-response `[u8]` -> `[u8]` ([`super::SessionMsg`] ->
    /// [`super::SessionAck`]); the simulator is the iceoryx2 client, the planner the server.
    pub fn session(instance: &str) -> String {
        format!("rulesim/{instance}/session")
    }
    /// Step: request-response [`super::Snapshot`] -> [`super::Action`], one request in
    /// flight; the simulator is the iceoryx2 client, the planner the server.
    pub fn step(instance: &str) -> String {
        format!("rulesim/{instance}/step")
    }
    /// Event, simulator -> planner: "a snapshot is waiting" (event waiting only).
    pub fn snapshot_ready(instance: &str) -> String {
        format!("rulesim/{instance}/snapshot-ready")
    }
    /// Event, planner -> simulator: "an action is waiting" (event waiting only).
    pub fn action_ready(instance: &str) -> String {
        format!("rulesim/{instance}/action-ready")
    }
}

/// Why bincode bytes did not decode.
#[derive(Debug, Clone, thiserror::Error)]
#[error("undecodable {what} message: {message}")]
pub struct DecodeError {
    /// The message type.
    pub what: &'static str,
    /// The decoder's message.
    pub message: String,
}

/// Encodes a variable-size message (bincode-2 standard config).
pub fn encode<T: Serialize>(msg: &T) -> Vec<u8> {
    // serialising these plain types into a Vec cannot fail
    bincode::serde::encode_to_vec(msg, bincode::config::standard()).unwrap_or_default()
}

/// Decodes a variable-size message; trailing bytes are an error.
pub fn decode<T: for<'de> Deserialize<'de>>(
    what: &'static str,
    bytes: &[u8],
) -> Result<T, DecodeError> {
    match bincode::serde::decode_from_slice(bytes, bincode::config::standard()) {
        Ok((v, n)) if n == bytes.len() => Ok(v),
        Ok((_, n)) => Err(DecodeError {
            what,
            message: format!("{} trailing bytes", bytes.len() - n),
        }),
        Err(e) => Err(DecodeError {
            what,
            message: e.to_string(),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::mem::{align_of, offset_of, size_of};

    #[test]
    fn layouts_are_as_documented() {
        assert_eq!(size_of::<AgentState>(), 96);
        assert_eq!(align_of::<AgentState>(), 8);
        assert_eq!(offset_of!(AgentState, x), 16);
        assert_eq!(offset_of!(AgentState, d), 88);
        assert_eq!(size_of::<Snapshot>(), 3296);
        assert_eq!(align_of::<Snapshot>(), 8);
        assert_eq!(offset_of!(Snapshot, violations), 64);
        assert_eq!(offset_of!(Snapshot, ego), 128);
        assert_eq!(offset_of!(Snapshot, others), 224);
        assert_eq!(size_of::<Action>(), 48);
        assert_eq!(offset_of!(Action, accel), 32);
    }

    #[test]
    fn type_names_match_the_constants() {
        // SAFETY: `type_name` only returns a string literal.
        unsafe {
            assert_eq!(<Snapshot as ZeroCopySend>::type_name(), SNAPSHOT_TYPE_NAME);
            assert_eq!(
                <AgentState as ZeroCopySend>::type_name(),
                AGENT_STATE_TYPE_NAME
            );
            assert_eq!(<Action as ZeroCopySend>::type_name(), ACTION_TYPE_NAME);
        }
    }

    #[test]
    fn actions_round_trip_and_bad_ones_are_refused() {
        for m in MacroAction::ALL {
            let a = Action::new(3, 9, EgoAction::Macro(m));
            assert_eq!(a.to_ego().unwrap(), EgoAction::Macro(m));
        }
        let raw = EgoAction::Raw {
            accel: 1.5,
            steer: -0.1,
        };
        assert_eq!(Action::new(1, 2, raw).to_ego().unwrap(), raw);
        let nan = Action::new(
            1,
            2,
            EgoAction::Raw {
                accel: f64::NAN,
                steer: 0.0,
            },
        );
        assert_eq!(
            nan.to_ego().unwrap_err().to_string(),
            "invalid action: raw accel NaN"
        );
        let mut bad = Action::new(1, 2, EgoAction::Macro(MacroAction::GapKeeping));
        bad.macro_action = 7;
        assert_eq!(
            bad.to_ego().unwrap_err().to_string(),
            "invalid action: unknown macro primitive 7 (0..=6)"
        );
        bad.kind = 5;
        assert!(matches!(bad.to_ego(), Err(ActionError::Kind(5))));
    }

    #[test]
    fn bincode_messages_round_trip() {
        let msg = SessionMsg::End(EpisodeEnd {
            episode_id: 4,
            outcome: Outcome::Aborted,
            reason: Some("x".into()),
            steps: 3,
            final_digest: 7,
        });
        let bytes = encode(&msg);
        assert_eq!(bytes[0], 1, "variant index first");
        assert_eq!(decode::<SessionMsg>("session", &bytes).unwrap(), msg);
        assert!(decode::<SessionMsg>("session", &bytes[..2]).is_err());
        let ack = SessionAck {
            schema_version: WIRE_SCHEMA_VERSION,
            planner: "idm".into(),
            error: String::new(),
        };
        // the layout WIRE.md gives for other languages: varint version, varint len, bytes, ...
        assert_eq!(encode(&ack), vec![1, 3, b'i', b'd', b'm', 0]);
    }
}
