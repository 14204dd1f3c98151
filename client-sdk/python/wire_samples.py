#!/usr/bin/env python3
"""Reads one value of every wire type as Rust wrote it (a JSON file: a list of `{"type",
"value", "bytes"}`, `value` the Rust value's serde JSON, `bytes` its wire bytes in hex) and
prints, per sample, what this package makes of it as JSON: for the messages a client reads
(`SessionMsg`, `ControlReplyEnvelope`, `Snapshot`) the value its decoders give, in the
shape of the Rust value's serde JSON; for those it writes (`SessionAck`, `ControlEnvelope`,
`Action`) the bytes its encoders give for the Rust value. The decoders read a message whole
(trailing bytes are refused, as in Rust). The end-to-end test
`python_decodes_and_encodes_one_value_of_every_wire_type` compares both with Rust's.
"""

import ctypes
import json
import os
import sys
from typing import Any, Dict

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from rulesim_client import control, jobs, wire  # noqa: E402


def fields(s: Any) -> Any:
    """A ctypes value as JSON: structures by field, arrays as lists."""
    if isinstance(s, ctypes.Structure):
        return {name: fields(getattr(s, name)) for name, _ in s._fields_}
    if isinstance(s, ctypes.Array):
        return [fields(x) for x in s]
    return s


def header(h: Dict[str, Any]) -> Dict[str, Any]:
    """`parse_header`'s dict as `EpisodeHeader`'s serde JSON (a `WaitMode` is its variant)."""
    return dict(h, wait_mode=h["wait_mode"].capitalize())


def end(e: Dict[str, Any]) -> Dict[str, Any]:
    """`parse_end`'s dict as `EpisodeEnd`'s serde JSON (the digest a number, the final
    snapshot its bytes)."""
    snap = e["final_snapshot"]
    return dict(
        e,
        final_digest=int(e["final_digest"], 16),
        final_snapshot=[] if snap is None else list(bytes(snap)),
    )


def session(buf: bytes) -> Any:
    kind = wire.session_kind(buf)
    if kind == wire.SESSION_HEADER:
        return {"Header": header(wire.parse_header(buf))}
    if kind == wire.SESSION_END:
        return {"End": end(wire.parse_end(buf))}
    return "Shutdown"


REPLIES = {
    "episode": "Episode",
    "refused": "Refused",
    "status": "Status",
    "cancelled": "Cancelled",
    "job": "Job",
    "jobs": "Jobs",
}


def reply(buf: bytes) -> Any:
    rid, kind, value = control.decode_reply(buf)
    if kind == "shutting_down":
        return {"request_id": rid, "reply": "ShuttingDown"}
    return {"request_id": rid, "reply": {REPLIES[kind]: value}}


def request(value: Any) -> bytes:
    """A `ControlRequest`'s bytes by this package's encoders."""
    if isinstance(value, str):
        return {
            "Status": control.STATUS,
            "Shutdown": control.SHUTDOWN,
            "Cancel": control.CANCEL,
            "ListJobs": jobs.LIST_JOBS,
        }[value]
    ((kind, v),) = value.items()
    if kind == "StartEpisode":
        return control.encode_start(**v)
    if kind == "SubmitJob":
        return jobs.encode_submit(**v)
    if kind == "JobStatus":
        return jobs.encode_job_status(v)
    if kind == "CancelJob":
        return jobs.encode_cancel_job(v)
    raise ValueError(f"no encoder for the request {kind}")


def action(v: Dict[str, Any]) -> bytes:
    """An `Action`'s bytes from `wire.macro`, `raw` or `give_up` for the snapshot it echoes."""
    snap = wire.Snapshot(episode_id=v["episode_id"], tick=v["tick"])
    if v["kind"] == wire.ACTION_MACRO:
        a = wire.macro(snap, v["macro_action"])
    elif v["kind"] == wire.ACTION_RAW:
        a = wire.raw(snap, v["accel"], v["steer"])
    else:
        a = wire.give_up(snap, v["reason"])
    return bytes(a)


def one(sample: Dict[str, Any]) -> Dict[str, Any]:
    t, value, buf = sample["type"], sample["value"], bytes.fromhex(sample["bytes"])
    if t == "SessionMsg":
        return {"decoded": session(buf)}
    if t == "ControlReplyEnvelope":
        return {"decoded": reply(buf)}
    if t == "Snapshot":
        return {"decoded": fields(wire.Snapshot.from_buffer_copy(buf))}
    if t == "SessionAck":
        assert value["schema_version"] == wire.WIRE_SCHEMA_VERSION, value
        ack = wire.session_ack(value["planner"], value["error"], value["search_iterations"])
        return {"encoded": ack.hex()}
    if t == "ControlEnvelope":
        body = request(value["request"])
        return {"encoded": control.encode_envelope(value["request_id"], body).hex()}
    if t == "Action":
        return {"encoded": action(value).hex()}
    raise ValueError(f"unknown sample type {t}")


def main() -> None:
    with open(sys.argv[1], encoding="utf-8") as f:
        samples = json.load(f)
    print(json.dumps([dict(one(s), type=s["type"]) for s in samples]))


if __name__ == "__main__":
    main()
