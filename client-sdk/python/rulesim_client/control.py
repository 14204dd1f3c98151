"""The control client: asks a rulesim server for episodes, its status, a cancel or a shutdown
(the `control` service of schemas/WIRE.md; the Python twin of `rulesim episode` / `status`)."""

import ctypes
import itertools
import os
import time
from typing import Any, Dict, Optional, Tuple

import iceoryx2 as _iceoryx2

from . import wire
from .bincode import Reader, Writer
from .client import make_node

# the binding ships no type information: use it untyped
iox2: Any = _iceoryx2

CONTROL_SLICE_LEN = 4096

_ids = itertools.count(1)


class ControlError(RuntimeError):
    """The server could not be reached or answered something unreadable."""


class EpisodeRefused(ValueError):
    """The server refused the request (bad scenario or rule file, limits, ...); the message is
    the server's, e.g. "scenarios/x.toml: cannot read: No such file or directory"."""


def encode_episode_request(
    scenario: str,
    seed: int = 0,
    ego: Optional[int] = None,
    time_limit_s: Optional[float] = None,
    step_timeout_ms: Optional[int] = None,
    attach_timeout_ms: Optional[int] = None,
    record: Optional[str] = None,
    rules: Optional[str] = None,
    no_rules: bool = False,
    behavior: Optional[str] = None,
) -> Writer:
    """An `EpisodeRequest` (WIRE.md) in bincode; `behavior` is an inline TOML table of
    behaviour defaults for every agent, e.g. "{ cut_in_check = true }"."""
    w = Writer().string(scenario).varint(seed)
    w.option(ego, w.varint).option(time_limit_s, w.f64)
    w.option(step_timeout_ms, w.varint).option(attach_timeout_ms, w.varint)
    w.option(record, w.string).option(rules, w.string)
    return w.bool(no_rules).option(behavior, w.string)


#: `ControlRequest`s without data, by their bincode variant index (WIRE.md)
STATUS, SHUTDOWN, CANCEL = bytes([1]), bytes([2]), bytes([3])


def encode_start(**request: Any) -> bytes:
    """A `ControlRequest::StartEpisode` (`encode_episode_request`'s arguments)."""
    return Writer().varint(0).finish() + encode_episode_request(**request).finish()


def encode_envelope(request_id: int, request: bytes) -> bytes:
    """A `ControlEnvelope`: the request id, then the request's bincode."""
    return Writer().varint(request_id).finish() + request


def _evaluators(r: Reader) -> Dict[str, Any]:
    return {
        "collision": r.option(lambda: (r.varint(), r.varint())),
        "off_road_tick": r.option(r.varint),
        "goal_tick": r.option(r.varint),
        "others_collisions": r.seq(lambda: (r.varint(), r.varint(), r.varint())),
        "min_front_gap_m": r.option(r.f64),
        "others_exited": r.varint(),
    }


def _event(r: Reader) -> Dict[str, Any]:
    return {
        "rule": r.string(),
        "tick": r.varint(),
        "agents": r.seq(r.varint),
        "at_end": r.bool(),
    }


def decode_result(r: Reader) -> Dict[str, Any]:
    """An `EpisodeResult` as the dict `rulesim run --json` prints."""
    res: Dict[str, Any] = {
        "scenario": r.string(),
        "ego": r.varint(),
        "seed": r.varint(),
        "planner": r.string(),
        "outcome": wire.OUTCOMES[r.varint()],
        "reason": r.option(r.string),
        "steps": r.varint(),
        "sim_time_s": r.f64(),
        "collided": r.bool(),
        "reached_goal": r.bool(),
        "final_digest": r.string(),
        "recording": r.option(r.string),
        "evaluators": _evaluators(r),
        "rule_set": r.option(r.string),
    }
    res["violations"] = dict(r.seq(lambda: (r.string(), r.varint())))
    res["violation_first_tick"] = dict(r.seq(lambda: (r.string(), r.option(r.varint))))
    res["violation_events"] = r.seq(lambda: _event(r))
    res["planning_ms_mean"] = r.option(r.f64)
    res["planning_ms_max"] = r.option(r.f64)
    res["iterations_per_s"] = r.option(r.f64)
    return res


def decode_status(r: Reader) -> Dict[str, Any]:
    """A `ServerStatus` as a dict."""
    return {
        "schema_version": r.varint(),
        "instance": r.string(),
        "pid": r.varint(),
        "planner_attached": r.bool(),
        "episodes_served": r.varint(),
        "running": r.option(lambda: (r.varint(), r.varint())),
    }


def decode_reply(buf: bytes) -> Tuple[int, str, Any]:
    """A `ControlReplyEnvelope`: (request id, kind, value) with kind one of "episode" (a result
    dict), "refused" (the reason), "status" (a status dict), "shutting_down", "cancelled" (the
    episode id), and an evaluation daemon's "job" (a job dict) and "jobs" (a list of them)."""
    r = Reader(buf)
    rid = r.varint()
    kind = r.varint()
    value: Any = None
    if kind == 0:
        name, value = "episode", decode_result(r)
    elif kind == 1:
        name, value = "refused", r.string()
    elif kind == 2:
        name, value = "status", decode_status(r)
    elif kind == 3:
        name = "shutting_down"
    elif kind == 4:
        name, value = "cancelled", r.varint()
    elif kind in (5, 6):
        from .jobs import decode_job  # the evaluation daemon's replies

        if kind == 5:
            name, value = "job", decode_job(r)
        else:
            name, value = "jobs", r.seq(lambda: decode_job(r))
    else:
        raise ControlError(f"unknown control reply variant {kind}")
    r.end()
    return rid, name, value


class Pending:
    """A control request in flight; `poll()` returns its reply once it arrived."""

    def __init__(self, request_id: int, pending: Any, what: str) -> None:
        self.request_id = request_id
        self.pending = pending
        self.what = what

    def poll(self) -> Optional[Tuple[str, Any]]:
        """(kind, value) of the reply (see `decode_reply`), or None while none came."""
        while True:
            resp = self.pending.receive()
            if resp is None:
                return None
            buf = bytes(resp.payload().as_memory_view())
            resp.delete()
            rid, kind, value = decode_reply(buf)
            if rid == self.request_id:  # replies to a dead client's slot are dropped
                return kind, value

    def is_connected(self) -> bool:
        return bool(self.pending.is_connected())

    def wait(self, timeout: float) -> Tuple[str, Any]:
        deadline = time.monotonic() + timeout
        while True:
            got = self.poll()
            if got is not None:
                return got
            if time.monotonic() > deadline:
                raise ControlError(f"no reply to {self.what} within {timeout:.1f} s")
            time.sleep(0.0005)

    def delete(self) -> None:
        self.pending.delete()


class ControlClient:
    """A control client of a server instance (node `rulesim-control/<instance>`)."""

    def __init__(self, instance: str, cfg: Any, timeout: float = 10.0) -> None:
        self.instance = instance
        self.node = make_node(cfg, f"rulesim-control/{instance}")
        name = iox2.ServiceName.new(f"rulesim/{instance}/control")
        start = time.monotonic()
        self.service = None
        while True:
            why = "its control service has no server port"
            try:
                if self.service is None:
                    self.service = (
                        self.node.service_builder(name)
                        .request_response(
                            iox2.Slice[ctypes.c_uint8], iox2.Slice[ctypes.c_uint8]
                        )
                        .open()
                    )
                # a request sent before the server's port exists would never be delivered
                if self.service.dynamic_config.number_of_servers > 0:
                    break
            except Exception as e:  # the server has not created the service yet
                why = str(e)
            if time.monotonic() - start > timeout:
                raise ControlError(
                    f"no rulesim server for instance '{instance}' within {timeout:.1f} s "
                    f"({why})"
                )
            time.sleep(0.02)
        self.client = (
            self.service.client_builder()
            .initial_max_slice_len(CONTROL_SLICE_LEN)
            .allocation_strategy(iox2.AllocationStrategy.PowerOfTwo)
            .create()
        )

    def send(self, request: bytes, what: str) -> Pending:
        """Sends a `ControlRequest` (its bincode, variant first) with a fresh request id."""
        rid = (os.getpid() << 32) | next(_ids)
        data = encode_envelope(rid, request)
        req = self.client.loan_slice_uninit(len(data))
        ctypes.memmove(req.payload().as_ptr(), data, len(data))
        return Pending(rid, req.assume_init().send(), what)

    def start_episode(self, **request: Any) -> Pending:
        """Asks for an episode (`encode_episode_request`'s arguments); the reply comes when
        the episode ends (or at once when refused)."""
        return self.send(encode_start(**request), "the episode request")

    def status(self, timeout: float = 5.0) -> Dict[str, Any]:
        kind, value = self.send(STATUS, "status").wait(timeout)
        if kind != "status":
            raise ControlError(f"status answered with {kind}: {value}")
        return dict(value)

    def shutdown(self, timeout: float = 5.0) -> None:
        self.send(SHUTDOWN, "shutdown").wait(timeout)

    def cancel(self, timeout: float = 5.0) -> Tuple[str, Any]:
        """Cancels the running episode: ("cancelled", its id), or ("refused", why) when none
        runs."""
        return self.send(CANCEL, "cancel").wait(timeout)

    def delete(self) -> None:
        """Drops the port (the node and service go with the last reference)."""
        self.client.delete()
        self.client = self.service = self.node = None
