"""ctypes mirrors of rulesim's wire types (schemas/src/wire.rs, layout in schemas/WIRE.md).

Every fixed-size type declares the same iceoryx2 type name as the Rust type; size, alignment
and field offsets must agree too (the end-to-end test `python_layouts_match_rust` checks it),
and every message decodes to and encodes from Rust's values (`tests/tests/python_wire.rs`).
"""

import ctypes
from typing import Any, Optional

from .bincode import Reader, Writer

WIRE_SCHEMA_VERSION = 9
MAX_AGENTS = 32
MAX_RULES = 16

FLAG_CHANGING = 1
NO_INDEX = 0xFFFFFFFF
STATUS_RUNNING = 0
STATUS_ENDED = 1

ACTION_MACRO = 0
ACTION_RAW = 1
ACTION_GIVE_UP = 2
REASON_BYTES = 200

# macro action wire indices (schemas/src/action.rs)
KEEP_0, KEEP_PLUS_1, KEEP_MINUS_2, KEEP_MINUS_8, CHANGE_LEFT, CHANGE_RIGHT, GAP_KEEPING = range(7)
#: the macro actions' names by wire index (as in action scripts)
MACRO_NAMES = (
    "keep_0",
    "keep_+1",
    "keep_-2",
    "keep_-8",
    "change_left",
    "change_right",
    "gap_keeping",
)
#: outcomes by bincode variant index
OUTCOMES = ("goal", "collision", "off_road", "timeout", "aborted")


class AgentState(ctypes.Structure):
    """One vehicle in a snapshot (96 bytes, alignment 8)."""

    _fields_ = [
        ("id", ctypes.c_uint32),
        ("lane", ctypes.c_uint32),
        ("corridor", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
        ("x", ctypes.c_double),
        ("y", ctypes.c_double),
        ("theta", ctypes.c_double),
        ("v", ctypes.c_double),
        ("accel", ctypes.c_double),
        ("steer", ctypes.c_double),
        ("length", ctypes.c_double),
        ("width", ctypes.c_double),
        ("s", ctypes.c_double),
        ("d", ctypes.c_double),
    ]

    @staticmethod
    def type_name() -> str:
        """The iceoryx2 type name shared with Rust."""
        return "rulesim::AgentState.v9"


class Snapshot(ctypes.Structure):
    """The per-tick request from the simulator (3304 bytes, alignment 8)."""

    _fields_ = [
        ("schema_version", ctypes.c_uint32),
        ("n_others", ctypes.c_uint32),
        ("episode_id", ctypes.c_uint64),
        ("tick", ctypes.c_uint64),
        ("planner_seed", ctypes.c_uint64),
        ("state_digest", ctypes.c_uint64),
        ("sim_time_s", ctypes.c_double),
        ("min_front_gap_m", ctypes.c_double),
        ("status", ctypes.c_uint32),
        ("others_exited", ctypes.c_uint32),
        ("n_others_total", ctypes.c_uint32),
        ("n_rules", ctypes.c_uint32),
        ("violations", ctypes.c_uint32 * MAX_RULES),
        ("ego", AgentState),
        ("others", AgentState * MAX_AGENTS),
    ]

    @staticmethod
    def type_name() -> str:
        """The iceoryx2 type name shared with Rust."""
        return "rulesim::Snapshot.v9"


class Action(ctypes.Structure):
    """The planner's reply (248 bytes, alignment 8)."""

    _fields_ = [
        ("schema_version", ctypes.c_uint32),
        ("kind", ctypes.c_uint32),
        ("episode_id", ctypes.c_uint64),
        ("tick", ctypes.c_uint64),
        ("macro_action", ctypes.c_uint32),
        ("reason_len", ctypes.c_uint32),
        ("accel", ctypes.c_double),
        ("steer", ctypes.c_double),
        ("reason", ctypes.c_uint8 * REASON_BYTES),
    ]

    @staticmethod
    def type_name() -> str:
        """The iceoryx2 type name shared with Rust."""
        return "rulesim::Action.v9"


def others(snapshot: Snapshot) -> "list[AgentState]":
    """The valid entries of `snapshot.others` (the first `n_others`, ascending id)."""
    return [snapshot.others[k] for k in range(min(snapshot.n_others, MAX_AGENTS))]


def macro(snapshot: Snapshot, index: int) -> Action:
    """A macro action answering a snapshot."""
    return Action(
        schema_version=WIRE_SCHEMA_VERSION,
        kind=ACTION_MACRO,
        episode_id=snapshot.episode_id,
        tick=snapshot.tick,
        macro_action=index,
    )


def give_up(snapshot: Snapshot, reason: str) -> Action:
    """Gives up on the episode: it ends `aborted` with "planner gave up: REASON" (the reason is
    cut to 200 bytes of UTF-8 at a character boundary)."""
    data = reason.encode("utf-8")[:REASON_BYTES].decode("utf-8", "ignore").encode("utf-8")
    a = Action(
        schema_version=WIRE_SCHEMA_VERSION,
        kind=ACTION_GIVE_UP,
        episode_id=snapshot.episode_id,
        tick=snapshot.tick,
        reason_len=len(data),
    )
    ctypes.memmove(ctypes.addressof(a) + Action.reason.offset, data, len(data))
    return a


def raw(snapshot: Snapshot, accel: float, steer: float) -> Action:
    """A raw control answering a snapshot."""
    return Action(
        schema_version=WIRE_SCHEMA_VERSION,
        kind=ACTION_RAW,
        episode_id=snapshot.episode_id,
        tick=snapshot.tick,
        accel=accel,
        steer=steer,
    )


# --- the few bincode-2 pieces a planner needs (standard config: varint integers) ---

SESSION_HEADER, SESSION_END, SESSION_SHUTDOWN = 0, 1, 2


def read_varint(buf: bytes, pos: int = 0) -> "tuple[int, int]":
    """Decodes one bincode-2 varint at `pos`; returns (value, next position)."""
    r = Reader(buf)
    r.pos = pos
    return r.varint(), r.pos


def write_varint(v: int) -> bytes:
    """Encodes an unsigned integer as a bincode-2 varint."""
    return Writer().varint(v).finish()


def write_string(s: str) -> bytes:
    """Encodes a string: varint byte length, then UTF-8."""
    return Writer().string(s).finish()


def session_kind(buf: bytes) -> int:
    """The variant index of a SessionMsg (0 header, 1 end, 2 shutdown)."""
    return read_varint(buf)[0]


#: `BehaviorSpec`'s fields in order (WIRE.md): a name and how it reads, enums by their
#: variant names in declaration order (the names the scenario files write)
BEHAVIOR_FIELDS: "tuple[tuple[str, Any], ...]" = (
    *((k, "f64") for k in (
        "v0", "a_max", "headway", "b_comf", "s0", "delta", "politeness", "b_safe", "a_thr",
        "min_rear_gap", "min_front_gap", "time_gap", "accel_noise_std",
    )),
    ("lane_change_gaps", ("bumper", "centre")),
    ("cut_in_check", "bool"),
    ("lane_end", ("bark", "bumper")),
    ("lane_end_stop_m", "f64"),
    ("lane_end_brake_within_m", "f64"),
    ("ego_lane_change", ("hold", "revert")),
    ("idm_leader", ("centre", "overlap")),
    ("lane_change_targets", ("bark", "longer")),
    ("lane_change_min_remaining_m", "f64"),
    ("tracking", ("stanley", "pursuit")),
    ("tracking_gain", "f64"),
)
#: `WaitMode` by its bincode index
WAIT_MODES = ("spin", "event")


def _behavior(r: Reader) -> "dict[str, Any]":
    """A `BehaviorSpec`: every field, None where the scenario leaves the default."""
    out: "dict[str, Any]" = {}
    for name, kind in BEHAVIOR_FIELDS:
        if kind == "f64":
            out[name] = r.option(r.f64)
        elif kind == "bool":
            out[name] = r.option(r.bool)
        else:
            index = r.option(r.varint)
            out[name] = None if index is None else kind[index]
    return out


def parse_header(buf: bytes) -> "dict[str, Any]":
    """A SessionMsg::Header as a dict of every `EpisodeHeader` field (WIRE.md), `wait_mode`
    by name ("spin", "event"), each agent's `behavior` as a dict."""
    r = Reader(buf)
    if r.varint() != SESSION_HEADER:
        raise ValueError("not an episode header")
    h = {
        "schema_version": r.varint(),
        "episode_id": r.varint(),
        "scenario_name": r.string(),
        "scenario_path": r.string(),
        "scenario_text": r.string(),
        "map_path": r.string(),
        "map_text": r.string(),
        "ego": r.varint(),
        "seed": r.varint(),
        "step_ms": r.varint(),
        "substeps": r.varint(),
        "max_ticks": r.varint(),
        "step_timeout_ms": r.varint(),
        "wait_mode": WAIT_MODES[r.varint()],
    }
    h["agents"] = r.seq(lambda: {
        "id": r.varint(),
        "length": r.f64(),
        "width": r.f64(),
        "entry_tick": r.varint(),
        "behavior": _behavior(r),
    })
    h["rules_text"] = r.string()
    r.end()
    return h


def parse_end(buf: bytes) -> "dict[str, Any]":
    """A SessionMsg::End as a dict: episode_id, outcome (name), reason, steps, final_digest
    (16 hex digits), final_snapshot (a Snapshot, or None after an abort)."""
    r = Reader(buf)
    if r.varint() != SESSION_END:
        raise ValueError("not an episode end")
    end = {
        "episode_id": r.varint(),
        "outcome": OUTCOMES[r.varint()],
        "reason": r.option(r.string),
        "steps": r.varint(),
        "final_digest": f"{r.varint():016x}",
    }
    raw = r.bytes()
    r.end()
    end["final_snapshot"] = (
        Snapshot.from_buffer_copy(raw) if len(raw) == ctypes.sizeof(Snapshot) else None
    )
    return end


def session_ack(planner: str, error: str = "", search_iterations: Optional[int] = None) -> bytes:
    """A SessionAck { schema_version, planner, error, search_iterations } (the search
    iterations behind each decision, for a planner that searches; the server computes
    `iterations_per_s` from them)."""
    w = Writer().varint(WIRE_SCHEMA_VERSION).string(planner).string(error)
    return w.option(search_iterations, w.varint).finish()


def layout() -> "dict[str, Any]":
    """Sizes, alignments, offsets and type names of the mirrors (for the layout test)."""
    out = {}
    for t in (AgentState, Snapshot, Action):
        out[t.type_name()] = {
            "size": ctypes.sizeof(t),
            "align": ctypes.alignment(t),
            "offsets": {f[0]: getattr(t, f[0]).offset for f in t._fields_},
        }
    return out
