"""The client of an evaluation daemon (`rulesim evald`): submit batch grids as jobs, list
them, follow, wait for and cancel them, over the daemon's control service (schemas/WIRE.md,
"Evaluation jobs"); the Python twin of `rulesim jobs`.

    from rulesim_client.jobs import JobsClient
    jobs = JobsClient("evald")
    job = jobs.submit("grids/paper.toml", sets=["monitor=edge"])
    done = jobs.wait(job["id"])          # {"state": "done", "done": 540, "results": ...}
"""

import os
import time
from typing import Any, Dict, List, Optional, Sequence

from .bincode import Reader, Writer
from .client import iox_config
from .control import ControlClient, ControlError

#: `JobState` by its bincode index
STATES = ("queued", "running", "done", "cancelled", "failed")

# `ControlRequest` variant indexes (WIRE.md)
_SUBMIT_JOB, _LIST_JOBS, _JOB_STATUS, _CANCEL_JOB = 4, 5, 6, 7


class JobRefused(ValueError):
    """The daemon refused the request; the message is the daemon's (a grid's problem with
    file:line:col, an unknown job, a job already finished)."""


def decode_job(r: Reader) -> Dict[str, Any]:
    """A `JobInfo` as a dict (its `state` by name)."""
    job: Dict[str, Any] = {"id": r.varint()}
    state = r.varint()
    job["state"] = STATES[state] if state < len(STATES) else f"unknown({state})"
    job["grid"] = r.string()
    job["folder"] = r.string()
    job["episodes"] = r.varint()
    job["done"] = r.varint()
    job["failed"] = r.varint()
    job["rate_per_min"] = r.option(r.f64)
    job["eta_s"] = r.option(r.f64)
    job["results"] = r.string()
    job["report"] = r.option(r.string)
    job["error"] = r.option(r.string)
    return job


def _strings(w: Writer, items: Sequence[str]) -> Writer:
    w.varint(len(items))
    for s in items:
        w.string(s)
    return w


def encode_submit(grid: str, cwd: str, sets: Sequence[str] = (), variants: Sequence[str] = (),
                  threads: int = 1, shard: Optional[str] = None) -> bytes:
    """A `ControlRequest::SubmitJob(JobSubmission)`."""
    w = Writer().varint(_SUBMIT_JOB).string(grid).string(cwd)
    _strings(_strings(w, list(sets)), list(variants)).varint(threads)
    return w.option(shard, w.string).finish()


#: `ControlRequest::ListJobs`
LIST_JOBS = bytes([_LIST_JOBS])


def encode_job_status(job_id: int) -> bytes:
    """A `ControlRequest::JobStatus(id)`."""
    return Writer().varint(_JOB_STATUS).varint(job_id).finish()


def encode_cancel_job(job_id: int) -> bytes:
    """A `ControlRequest::CancelJob(id)`."""
    return Writer().varint(_CANCEL_JOB).varint(job_id).finish()


class JobsClient:
    """A client of the evaluation daemon `instance` (iceoryx2 prefix `prefix`, default
    `$RULESIM_IOX_PREFIX`); raises `ControlError` when no daemon answers within `timeout`."""

    def __init__(self, instance: str = "evald", prefix: Optional[str] = None,
                 timeout: float = 5.0) -> None:
        self.control = ControlClient(instance, iox_config(prefix), timeout=timeout)

    def _ask(self, body: bytes, what: str, timeout: float = 30.0) -> Any:
        kind, value = self.control.send(body, what).wait(timeout)
        if kind == "refused":
            raise JobRefused(value)
        return kind, value

    def _job(self, body: bytes, what: str) -> Dict[str, Any]:
        kind, value = self._ask(body, what)
        if kind != "job":
            raise ControlError(f"{what} answered with {kind}")
        return dict(value)

    def submit(self, grid: str, sets: Sequence[str] = (), variants: Sequence[str] = (),
               threads: int = 1, cwd: Optional[str] = None,
               shard: Optional[str] = None) -> Dict[str, Any]:
        """Queues a grid file (checked and copied by the daemon now; `shard` "i/n" runs a
        slice of it); the new job."""
        body = encode_submit(grid, cwd or os.getcwd(), sets, variants, threads, shard)
        return self._job(body, "the job submission")

    def list(self) -> List[Dict[str, Any]]:
        """Every job, oldest first."""
        kind, value = self._ask(LIST_JOBS, "the job list")
        if kind != "jobs":
            raise ControlError(f"the job list answered with {kind}")
        return list(value)

    def status(self, job_id: int) -> Dict[str, Any]:
        """One job: state, episodes done of all, rate, ETA, where its results are."""
        return self._job(encode_job_status(job_id), "job status")

    def cancel(self, job_id: int) -> Dict[str, Any]:
        """Cancels a queued or running job (its rows are kept)."""
        return self._job(encode_cancel_job(job_id), "job cancel")

    def wait(self, job_id: int, timeout: Optional[float] = None,
             poll: float = 0.5) -> Dict[str, Any]:
        """Waits until the job is done, cancelled or failed; returns it."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            job = self.status(job_id)
            if job["state"] in ("done", "cancelled", "failed"):
                return job
            if deadline is not None and time.monotonic() > deadline:
                raise TimeoutError(f"job {job_id} is still {job['state']} after {timeout} s")
            time.sleep(poll)

    def delete(self) -> None:
        self.control.delete()
