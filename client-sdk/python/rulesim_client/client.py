"""The planner session loop over iceoryx2 (the Python twin of the Rust `rulesim-client`)."""

import ctypes
import os
import time
from typing import Any, Callable, Optional, Tuple

import iceoryx2 as _iceoryx2

from . import wire

# the binding ships no type information: use it untyped
iox2: Any = _iceoryx2

PREFIX_ENV = "RULESIM_IOX_PREFIX"
#: with event waiting, how long to poll after an action before sleeping (rulesim-ipc's
#: `EVENT_SPIN`, schemas/WIRE.md "Waiting and its cost")
EVENT_SPIN_S = 200e-6


class ServerVanished(RuntimeError):
    """The server went away without a shutdown message."""


def iox_config(prefix: Optional[str] = None) -> Any:
    """The iceoryx2 config for a file prefix (default: $RULESIM_IOX_PREFIX or iceoryx2's)."""
    cfg = iox2.config.default()
    prefix = prefix or os.environ.get(PREFIX_ENV)
    if prefix:
        cfg.global_cfg.prefix = iox2.FileName.new(prefix)
    return cfg


def make_node(cfg: Any, name: str) -> Any:
    """An iceoryx2 node of the `ipc` service type named `name` with the config `cfg`."""
    builder: Any = iox2.NodeBuilder.new()
    return builder.config(cfg).name(iox2.NodeName.new(name)).create(iox2.ServiceType.Ipc)


def node_state(cfg: Any, name: str) -> Optional[bool]:
    """True if a node of that name is alive, False if only dead ones exist, None if none."""
    found = None
    for state in iox2.Node.list(iox2.ServiceType.Ipc, cfg):
        view = state._0
        details = getattr(view, "details", None)
        if details is None or details.name.as_str() != name:
            continue
        if isinstance(state, iox2.NodeState.Alive):
            return True
        if isinstance(state, iox2.NodeState.Dead):
            found = False
            try:
                view.try_remove_stale_resources()
            except Exception:  # another process may be cleaning it up
                pass
    return found


class Attachment:
    """A planner attached to a server of an instance.

    A planner object has a `name` attribute and an `act(snapshot) -> wire.Action` method;
    optional `begin(header_bytes)` and `end(end_bytes)` see the bincode messages. An exception
    raised by `act` gives up the episode (it ends `aborted` with "planner gave up:
    ExceptionType: message") and the planner goes on with the next one; to give up on purpose,
    return `wire.give_up(snapshot, reason)`.
    """

    def __init__(
        self,
        instance: str,
        prefix: Optional[str] = None,
        attach_timeout: float = 10.0,
        server_timeout: float = 2.0,
    ) -> None:
        self.instance = instance
        self.server_timeout = server_timeout
        self.cfg = iox_config(prefix)
        self.server_name = f"rulesim-server/{instance}"
        self.node = make_node(self.cfg, f"rulesim-planner/{instance}")
        start = time.monotonic()
        while True:
            try:
                self._open()
                return
            except Exception as e:  # service missing or another planner attached
                node_state(self.cfg, self.server_name)
                node_state(self.cfg, f"rulesim-planner/{instance}")
                if time.monotonic() - start > attach_timeout:
                    raise RuntimeError(
                        f"no rulesim server for instance '{instance}' within "
                        f"{attach_timeout:.1f} s ({e})"
                    ) from e
                time.sleep(0.02)

    def _open(self) -> None:
        def name(s: str) -> Any:
            return iox2.ServiceName.new(f"rulesim/{self.instance}/{s}")
        self.session_service = (
            self.node.service_builder(name("session"))
            .request_response(iox2.Slice[ctypes.c_uint8], iox2.Slice[ctypes.c_uint8])
            .open()
        )
        self.session = (
            self.session_service.server_builder()
            .initial_max_slice_len(4096)
            .allocation_strategy(iox2.AllocationStrategy.PowerOfTwo)
            .create()
        )
        step_service = (
            self.node.service_builder(name("step"))
            .request_response(wire.Snapshot, wire.Action)
            .open()
        )
        self.step = step_service.server_builder().create()
        action_ev = self.node.service_builder(name("action-ready")).event().open()
        self.action_notifier = action_ev.notifier_builder().create()
        snapshot_ev = self.node.service_builder(name("snapshot-ready")).event().open()
        self.snapshot_listener = snapshot_ev.listener_builder().create()
        #: how the server of the current episode waits (from its header): "spin" or "event"
        self.wait_mode = "spin"
        self.last_sent = 0.0

    def idle(self, timeout: float = 0.001) -> None:
        """Waits a little for the next message: with event waiting, yields the CPU for the
        first `EVENT_SPIN_S` after the last action and then sleeps on `snapshot-ready` (up to
        `timeout` seconds); with spin waiting, yields once."""
        if self.wait_mode == "event" and time.monotonic() - self.last_sent >= EVENT_SPIN_S:
            self.snapshot_listener.timed_wait(iox2.Duration.from_secs_f64(timeout))
        else:
            os.sched_yield()

    def answer(self, req: Any, action: wire.Action) -> None:
        """Sends `action` for the snapshot request `req` and wakes an event-waiting server."""
        req.send_copy(action)
        req.delete()
        self.action_notifier.notify()
        self.last_sent = time.monotonic()

    def close(self) -> None:
        """Detaches: drops the ports (the server sees the planner leave), then the service
        and the node, so that nothing of iceoryx2 outlives this call through a reference
        someone still holds to this object."""
        for port in ("session", "step", "action_notifier", "snapshot_listener"):
            p = getattr(self, port, None)
            if p is not None:
                p.delete()
                setattr(self, port, None)
        self.session_service = None
        self.node = None

    def _server_present(self) -> bool:
        return (
            node_state(self.cfg, self.server_name) is True
            and self.session_service.dynamic_config.number_of_clients > 0
        )

    def _ack(self, req: Any, planner: str, error: str = "") -> None:
        data = wire.session_ack(planner, error)
        resp = req.loan_slice_uninit(len(data))
        ctypes.memmove(resp.payload().as_ptr(), data, len(data))
        resp.assume_init().send()

    def take_session(
        self,
        name: str,
        begin: Optional[Callable[[bytes], Optional[str]]] = None,
        end: Optional[Callable[[bytes], Any]] = None,
    ) -> Optional[Tuple[int, bytes]]:
        """Receives one session message if one is there and acknowledges it as planner
        `name`: a header of another wire version is refused, else its wait mode is taken and
        `begin(bytes)` may refuse it by returning an error text; `end(bytes)` sees an end.
        Returns (kind, bytes), None when nothing came."""
        req = self.session.receive()
        if req is None:
            return None
        buf = bytes(req.payload().as_memory_view())
        kind = wire.session_kind(buf)
        error = ""
        if kind == wire.SESSION_HEADER:
            version = wire.read_varint(buf, wire.read_varint(buf)[1])[0]
            if version != wire.WIRE_SCHEMA_VERSION:
                error = (
                    f"wire schema version {version} but this planner speaks "
                    f"{wire.WIRE_SCHEMA_VERSION}"
                )
            else:
                self.wait_mode = wire.parse_header(buf)["wait_mode"]
                if begin is not None:
                    error = begin(buf) or ""
        elif kind == wire.SESSION_END and end is not None:
            end(buf)
        self._ack(req, name, error)
        req.delete()
        return kind, buf

    def run(self, planner: Any, max_episodes: Optional[int] = None) -> int:
        """Answers snapshots until the server shuts down (returns) or vanishes (raises)."""
        episodes = 0
        last_check = time.monotonic()
        gone_since = None
        while True:
            got = self.take_session(
                planner.name, getattr(planner, "begin", None), getattr(planner, "end", None)
            )
            if got is not None:
                kind = got[0]
                if kind == wire.SESSION_SHUTDOWN:
                    return episodes
                if kind == wire.SESSION_END:
                    episodes += 1
                    if max_episodes and episodes >= max_episodes:
                        return episodes
                continue
            req = self.step.receive()
            if req is not None:
                snapshot = req.payload().contents
                try:
                    action = planner.act(snapshot)
                except Exception as e:  # the episode ends aborted with the error, not the loop
                    action = wire.give_up(snapshot, f"{type(e).__name__}: {e}")
                # wakes a server that waits on events; a spinning one does not care
                self.answer(req, action)
                continue
            now = time.monotonic()
            if now - last_check > 0.05:
                last_check = now
                if self._server_present():
                    gone_since = None
                elif gone_since is None:
                    gone_since = now
                elif now - gone_since > self.server_timeout:
                    raise ServerVanished(
                        f"the rulesim server of instance '{self.instance}' vanished"
                    )
            self.idle()
