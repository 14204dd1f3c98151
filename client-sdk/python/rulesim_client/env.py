"""`RulesimEnv`: a Gymnasium environment over rulesim's wire.

The Python process is both the control client and the planner of a server instance: the
environment starts its own `rulesim serve` (unique instance and iceoryx2 prefix, stopped and
cleaned up by `close()`), or attaches to a running one with `instance=`. `reset()` asks for an
episode and returns the first snapshot; `step(action)` answers the current snapshot and returns
the next. One `step` is one world step (the scenario's `step_ms`, 200 ms in the bundled ones).
The server is the `rulesim` binary that `pip install "./client-sdk/python[gym]"` built and
installed with the package (found with the venv activated or not); $RULESIM_BIN or
`server_binary=` override it (`rulesim_client.server.find_binary`).

    import gymnasium as gym
    from rulesim_client.env import RulesimEnv

    env = RulesimEnv("scenarios/hand/hand_03_zipper.toml")
    obs, info = env.reset(seed=1)
    done = False
    while not done:
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        done = terminated or truncated
    print(info["outcome"], info["violations"])
    env.close()

Observation (a float64 `Box` of `OBS_EGO + n_others * OBS_OTHER` values):

- ego, 10 values: `x, y` (m, map frame), `theta` (rad), `v` (m/s), `accel` (m/s², applied in
  the last step), `steer` (rad, last step), `s, d` (Frenet coordinates along the ego's corridor,
  m, left positive), `lane` (lane index in map order, -1 unknown), `changing` (1 while changing
  lanes);
- then `n_others` slots of 10 values for the nearest other vehicles (ascending distance of box
  centres, ties to the lower id): `present` (the mask: 1 for a vehicle, 0 for padding, whose
  other values are 0), `dx, dy` (its centre relative to the ego's, in the ego's frame: dx ahead,
  dy to the left, m), `dtheta` (its heading minus the ego's, wrapped to [-pi, pi)), `v` (m/s),
  `accel` (m/s²), `length, width` (m), `lane` (-1 unknown), `changing`.

Actions: `Discrete(7)`, the paper's macro actions by wire index (`wire.MACRO_NAMES`: keep_0,
keep_+1, keep_-2, keep_-8, change_left, change_right, gap_keeping), or with
`action_type="continuous"` a `Box` of (acceleration m/s² in [-10, 10], front-wheel steering rad
in [-0.6, 0.6]).

Reward: the scalar SA reward of the MCTS planner for one edge of one world step (rulesim-mcts's
`DriveModel::step` with `edge_steps = 1`, its default weights): `r_base = -w_a a² dt - w_lat
|v tan(steer) / L| v² dt - w_v |v0 - v_r| dt + (gamma phi(v) - phi(v0))`, `phi(v) = -w_phi |v -
v_r| dt`, plus `sa_collision_weight * r_col` with `r_col = -1` when the ego collides or leaves the
road, where `a` is the step's net speed change over `dt` (`accel_cost = "edge"`, the
reference's and the planner's default) or the applied acceleration (`"step"`, the rulesim
profile's). Weights: `reward_params` (the keys of `DEFAULT_REWARD`; the former `zipper_rule` and
`safe_distance_rule` are refused: a variant's elements name its rules).

Vector reward: `info["reward_vector"]` is the reward vector of the MCTS variant `reward_variant`
(default: the MCTS planner's own default, as `rulesim variants --default` names it), one value per element in the variant's priority order, which
`info["reward_elements"]` names as the variants file writes them. The variants are rulesim's
own: the paper's six bundled with the `rulesim` binary (`scenarios/mcts/variants.toml`) and
those of the files `variants=PATH` (or a list of paths; format `rulesim-variants`, see
rulesim-schemas' `variant` module), read with `rulesim variants --json`
(`rulesim_client.variants`; `env.variant` is the variant read). An element is `collision`
(r_col), `base` (r_base), `collision+base` (SA's one scalar, `sa_collision_weight * r_col +
r_base`) or the name of a rule of the episode's rule set: that rule's weight (-1 in the bundled
rule sets) per violation the server's evaluators count in this step, the final transits
included on the last step. The environment refuses, with the binary's message (file:line:col
for a file), what `rulesim run` refuses: a bad variants file, an unknown variant name (listing
the known ones), a variant naming a rule the rule set does not have (at construction for the
constructor's rule set, as a refused episode for a `reset` option's; so `no_rules=True` needs a
variant without rule elements, such as `sa-lex`). The binary asked is the one that starts the
server (`server_binary`, else $RULESIM_BIN, else the one installed with the package, else
`rulesim` on the PATH: `rulesim_client.server.find_binary`; with `instance=` too),
once per rule set file the environment meets (and again when the file changes). E.g. with the rule set
`scenarios/examples/keep-lane-rules.toml` (the merge rules and `keep_lane = "G !lane_change"`):

    env = RulesimEnv("scenarios/hand/hand_01_single_merge.toml",
                     rules="scenarios/examples/keep-lane-rules.toml",
                     variants="scenarios/examples/keep-lane-variants.toml",
                     reward_variant="sa-lex-keep")
    obs, info = env.reset(seed=0)
    info["reward_elements"]                            # ['collision', 'keep_lane', 'base']

`reward_vector[1]` is then -1 at the step where the ego's centre crosses into the other lane.

`terminated`: goal, collision or off road; `truncated`: the time limit. `info`: `tick`,
`sim_time_s`, `state_digest` (16 hex digits, as in recordings; the last step's is the
result's `final_digest`), `violations` (per rule so far), `violations_step` (this step's),
`evaluators` (`min_front_gap_m`, `others_exited`), `reward_vector`, `reward_elements` (the
server's episode id is `env.episode_id`, outside `info` so that equal seeds give equal infos);
on the last step also `outcome`, `reason` and `result` (the `rulesim run --json`
result of the episode without its wall-clock timings; `env.last_result` has them).
"""

import gc
import math
import os
import time
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

try:
    import gymnasium as gym
    from gymnasium import spaces
except ImportError as e:  # pragma: no cover - the [gym] extra is missing
    raise ImportError(
        "rulesim_client.env needs gymnasium: pip install 'rulesim-client[gym]'"
    ) from e

from . import wire
from .client import Attachment, ServerVanished, iox_config
from .control import ControlClient, EpisodeRefused, Pending
from .server import ServerProcess, find_binary
from .variants import PathLike, Resolved, Variant, VariantError, resolve_variant

OBS_EGO = 10
OBS_OTHER = 10
WHEELBASE = 2.7
RAW_ACCEL = (-10.0, 10.0)
RAW_STEER = (-0.6, 0.6)
PLANNER_NAME = "gym"
#: a request's rule set: (rules file, no_rules, the file's (mtime_ns, size))
RulesKey = Tuple[Optional[str], bool, Optional[Tuple[int, int]]]

#: the MCTS planner's reward weights (rulesim-mcts `MctsConfig` defaults)
DEFAULT_REWARD = {
    "w_accel": 0.5,
    "w_lat": 0.0,
    "w_speed": 5.0,
    "w_potential": 32.0,
    "desired_speed": 14.0,
    "discount": 0.9,
    "sa_collision_weight": 400.0,
    "accel_cost": "edge",
}

#: reward_params keys of earlier versions, and what replaced them
REPLACED_REWARD_PARAMS = {
    "zipper_rule": "a variant's elements name its rules",
    "safe_distance_rule": "a variant's elements name its rules",
}


class EpisodeAborted(RuntimeError):
    """The episode ended `aborted` without this environment asking (cancelled from outside,
    the server shutting down, a step timeout); the message is the server's reason."""


def _copy(snap: wire.Snapshot) -> wire.Snapshot:
    return wire.Snapshot.from_buffer_copy(bytes(memoryview(snap).cast("B")))


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def observe(snap: wire.Snapshot, n_others: int) -> np.ndarray:
    """The observation vector of a snapshot (see the module docs)."""
    out = np.zeros(OBS_EGO + n_others * OBS_OTHER, dtype=np.float64)
    e = snap.ego

    def lane(a: wire.AgentState) -> float:
        return -1.0 if a.lane == wire.NO_INDEX else float(a.lane)

    def changing(a: wire.AgentState) -> float:
        return float(a.flags & wire.FLAG_CHANGING)

    out[:OBS_EGO] = (
        e.x, e.y, e.theta, e.v, e.accel, e.steer, e.s, e.d, lane(e), changing(e)
    )
    others = wire.others(snap)
    others.sort(key=lambda a: ((a.x - e.x) ** 2 + (a.y - e.y) ** 2, a.id))
    c, s = math.cos(e.theta), math.sin(e.theta)
    for k, a in enumerate(others[:n_others]):
        dx, dy = a.x - e.x, a.y - e.y
        base = OBS_EGO + k * OBS_OTHER
        out[base : base + OBS_OTHER] = (
            1.0,
            c * dx + s * dy,
            -s * dx + c * dy,
            _wrap(a.theta - e.theta),
            a.v,
            a.accel,
            a.length,
            a.width,
            lane(a),
            changing(a),
        )
    return out


class RulesimEnv(gym.Env):
    """A rulesim episode as a Gymnasium environment (see the module docs).

    Of the arguments not named in the module docs: `wait` is the own server's waiting
    ("event", the default: no busy core while the policy thinks; "spin": lowest latency for one
    environment with cores to spare), `server_spin_us` how long that server polls for an action
    before it sleeps (0 by default: a policy rarely answers within microseconds, and polling
    costs the other environments of a vector their CPU; `None` = the server's 200 µs), this
    process itself polls 200 µs for the next snapshot before it sleeps. `step_timeout_ms`
    bounds how long the server waits for an action (10 minutes by default: a slow policy is
    not a fault), `timeout_s` how long a reply may take, `data_dir` where recordings go.
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        scenario: Optional[str] = None,
        *,
        rules: Optional[str] = None,
        no_rules: bool = False,
        ego: Optional[int] = None,
        time_limit_s: Optional[float] = None,
        action_type: str = "discrete",
        n_others: int = 8,
        reward_variant: Optional[str] = None,
        variants: Union[None, PathLike, Sequence[PathLike]] = None,
        reward_params: Optional[Dict[str, Any]] = None,
        instance: Optional[str] = None,
        prefix: Optional[str] = None,
        server_binary: Optional[str] = None,
        wait: str = "event",
        step_timeout_ms: int = 600_000,
        server_args: Sequence[str] = (),
        timeout_s: float = 30.0,
        data_dir: Optional[str] = None,
        server_spin_us: Optional[int] = 0,
    ) -> None:
        super().__init__()
        if action_type not in ("discrete", "continuous"):
            raise ValueError(
                f"action_type must be 'discrete' or 'continuous', not {action_type!r}"
            )
        if not isinstance(n_others, int) or not 0 <= n_others <= wire.MAX_AGENTS:
            raise ValueError(f"n_others must be an int in 0..={wire.MAX_AGENTS}, not {n_others!r}")
        for k in sorted(set(reward_params or {}) & set(REPLACED_REWARD_PARAMS)):
            raise ValueError(
                f"reward_params {k!r} is gone: {REPLACED_REWARD_PARAMS[k]} (reward_variant=NAME, "
                "variants=PATH, a 'rulesim-variants' file; see rulesim_client.env)"
            )
        unknown = set(reward_params or {}) - set(DEFAULT_REWARD)
        if unknown:
            raise ValueError(
                f"unknown reward_params {sorted(unknown)}: known are {sorted(DEFAULT_REWARD)}"
            )
        self.defaults = {
            "scenario": scenario,
            "rules": rules,
            "no_rules": no_rules,
            "ego": ego,
            "time_limit_s": time_limit_s,
            "record": None,
        }
        self.action_type = action_type
        self.n_others = n_others
        self.reward_variant = reward_variant
        self.reward = dict(DEFAULT_REWARD, **(reward_params or {}))
        if variants is None:
            variants = []
        elif isinstance(variants, (str, os.PathLike)):
            variants = [variants]
        # absolute: a reset resolves them again, maybe from another working folder
        self._variant_files = [os.path.abspath(os.fspath(f)) for f in variants]
        self._binary = find_binary(server_binary)
        #: the variant resolved per rule set of a request
        self._resolved: Dict[RulesKey, Resolved] = {}
        self._key = self._rules_key(rules, no_rules)
        try:
            self._resolved[self._key] = self._resolve(self._key)
        except VariantError as e:
            raise ValueError(f"reward_variant {reward_variant!r}: {e}") from None
        #: the reward variant as rulesim defines it (`rulesim_client.variants.Variant`)
        self.variant: Variant = self._resolved[self._key].variant
        # the default resolved to its name: later rule sets resolve the same variant
        self.reward_variant = self.variant.name
        self.step_timeout_ms = step_timeout_ms
        self.timeout_s = timeout_s
        if action_type == "discrete":
            self.action_space = spaces.Discrete(len(wire.MACRO_NAMES))
        else:
            self.action_space = spaces.Box(
                low=np.array([RAW_ACCEL[0], RAW_STEER[0]]),
                high=np.array([RAW_ACCEL[1], RAW_STEER[1]]),
                dtype=np.float64,
            )
        self.observation_space = spaces.Box(
            -np.inf, np.inf, shape=(OBS_EGO + n_others * OBS_OTHER,), dtype=np.float64
        )
        self.server: Optional[ServerProcess] = None
        self.control: Optional[ControlClient] = None
        self.attachment: Optional[Attachment] = None
        if instance is None:
            spin = [] if server_spin_us is None else ["--event-spin-us", str(int(server_spin_us))]
            self.server = ServerProcess(
                self._binary,
                wait=wait,
                extra_args=[*spin, *server_args],
                data_dir=None if data_dir is None else os.path.abspath(data_dir),
            )
            instance, prefix = self.server.instance, self.server.prefix
        self.instance = instance
        cfg = iox_config(prefix)
        try:
            self.control = ControlClient(instance, cfg, timeout=timeout_s)
            status = self.control.status()
            if status["schema_version"] != wire.WIRE_SCHEMA_VERSION:
                raise RuntimeError(
                    f"the rulesim server of instance '{instance}' speaks wire schema version "
                    f"{status['schema_version']}, this client {wire.WIRE_SCHEMA_VERSION}: use "
                    "the rulesim-client of the server's version"
                )
            self.attachment = Attachment(instance, prefix, attach_timeout=timeout_s)
        except BaseException as e:
            if self.server is not None:
                out = self.server.output()
                # the ports and nodes go before the server's files
                self.control = self.attachment = None
                gc.collect()
                self.server.stop()
                if out:
                    raise RuntimeError(f"{e}; the server said: {out}") from e
            raise
        self._pending: Optional[Pending] = None
        self._request = None  # the snapshot request being answered
        self._snap: Optional[wire.Snapshot] = None
        self._header: Dict[str, Any] = {}
        self._rules: List[str] = []
        self._weights: Dict[str, float] = {}
        #: the last finished episode's result (the `rulesim run --json` dict)
        self.last_result: Optional[Dict[str, Any]] = None

    # --- the wire ---------------------------------------------------------------------------

    @property
    def _att(self) -> Attachment:
        if self.attachment is None:
            raise RuntimeError("the environment is closed")
        return self.attachment

    @property
    def _ctl(self) -> ControlClient:
        if self.control is None:
            raise RuntimeError("the environment is closed")
        return self.control

    def _alive(self) -> None:
        if self.server is not None and not self.server.alive():
            raise ServerVanished(
                f"the rulesim server exited with {self.server.proc.returncode}: "
                f"{self.server.output()}"
            )

    @staticmethod
    def _rules_key(rules: Any, no_rules: Any) -> RulesKey:
        """The rule set of a request as the server reads it: none, a file (with its
        modification time and size, so that an edited file is read again), or the bundled."""
        if no_rules:
            return None, True, None
        if rules is None:
            return None, False, None
        path = os.path.abspath(os.fspath(rules))
        try:
            st = os.stat(path)
            return path, False, (st.st_mtime_ns, st.st_size)
        except OSError:  # rulesim says what is wrong with it
            return path, False, None

    def _resolve(self, key: RulesKey) -> Resolved:
        rules, no_rules, _ = key
        return resolve_variant(
            self.reward_variant,
            variants=self._variant_files,
            rules=rules,
            no_rules=no_rules,
            binary=self._binary,
        )

    def _begin(self, header: bytes) -> str:
        """Takes an episode's header (the Attachment checked its version): the episode's rule
        set has loaded, so the variant is checked against it here (a refusal refuses the
        episode)."""
        self._header = wire.parse_header(header)
        got = self._resolved.get(self._key)
        if got is None:
            try:
                got = self._resolve(self._key)
            except VariantError as e:
                return f"reward_variant {self.reward_variant!r}: {e}"
            self._resolved[self._key] = got
        self.variant = got.variant
        self._rules = [r.name for r in got.rules]
        self._weights = {r.name: r.weight for r in got.rules}
        return ""

    def _wait(self) -> Tuple[str, Any]:
        """Serves session messages until the next snapshot ("snapshot", Snapshot) or the
        episode's end ("end", (end dict, result dict))."""
        att = self._att
        deadline = time.monotonic() + self.timeout_s + self.step_timeout_ms / 1000.0
        end = None
        last_alive = time.monotonic()
        while True:
            msg = att.take_session(PLANNER_NAME, self._begin)
            if msg is not None:
                kind, buf = msg
                if kind == wire.SESSION_END:
                    end = wire.parse_end(buf)
                elif kind == wire.SESSION_SHUTDOWN:
                    raise ServerVanished(f"the rulesim server of '{self.instance}' shut down")
                continue
            req = att.step.receive()
            if req is not None:
                self._request = req
                self._snap = _copy(req.payload().contents)
                return "snapshot", self._snap
            if self._pending is not None:
                got = self._pending.poll()
                if got is not None:
                    reply, value = got
                    self._pending.delete()
                    self._pending = None
                    if reply == "refused":
                        raise EpisodeRefused(value)
                    if reply != "episode":
                        raise RuntimeError(f"the episode request was answered with {reply}")
                    return "end", (end, value)
            now = time.monotonic()
            if now - last_alive > 0.05:
                last_alive = now
                self._alive()
                if now > deadline:
                    raise TimeoutError(
                        f"the rulesim server of '{self.instance}' sent nothing for "
                        f"{self.timeout_s + self.step_timeout_ms / 1000.0:.0f} s"
                    )
            att.idle()

    def _give_up(self, reason: str) -> Optional[Dict[str, Any]]:
        """Ends the running episode (`aborted`, "planner gave up: REASON"); its result."""
        if self._request is None and self._pending is None:
            return None
        while True:
            if self._request is not None:
                req, self._request = self._request, None
                self._att.answer(req, wire.give_up(self._snap, reason))
            kind, value = self._wait()
            if kind == "end":
                self.last_result = value[1]
                return self.last_result

    # --- the environment ----------------------------------------------------------------------

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None
    ) -> Tuple[np.ndarray, Dict[str, Any]]:
        """Starts an episode: `options` may set `scenario`, `ego`, `rules`, `no_rules`,
        `time_limit_s` (else the constructor's) and `record` (a recording of the episode, for
        `rulesim replay` and the viewer: a path relative to `data_dir`, which an environment's
        own server may write in; without `data_dir` a temporary folder removed by `close()`). The episode seed is `seed`, else drawn from
        the environment's generator. An episode still running is given up first."""
        super().reset(seed=seed)
        if self._request is not None or self._pending is not None:
            self._give_up("reset before the episode ended")
        opts = dict(self.defaults)
        for k, v in (options or {}).items():
            if k not in opts:
                raise ValueError(f"unknown reset option {k!r}: known are {sorted(opts)}")
            opts[k] = v
        if not opts["scenario"]:
            raise ValueError("no scenario: pass RulesimEnv(scenario) or reset(options={'scenario': PATH})")
        if seed is None:
            seed = int(self.np_random.integers(0, 2**63))
        if not isinstance(seed, (int, np.integer)) or not 0 <= int(seed) < 2**64:
            raise ValueError(f"seed must be an int in 0..2**64, not {seed!r}")
        def path(p: Any) -> Optional[str]:
            return None if p is None else os.path.abspath(os.fspath(p))

        # the rule set the variant is checked against when the episode's header comes
        self._key = self._rules_key(opts["rules"], opts["no_rules"])
        self._pending = self._ctl.start_episode(
            scenario=path(opts["scenario"]),
            seed=int(seed),
            ego=opts["ego"],
            time_limit_s=opts["time_limit_s"],
            step_timeout_ms=self.step_timeout_ms,
            attach_timeout_ms=int(self.timeout_s * 1000),
            rules=path(opts["rules"]),
            no_rules=bool(opts["no_rules"]),
            record=self._record_path(opts["record"]),
        )
        kind, value = self._wait()
        if kind != "snapshot":  # an episode without a single decision
            end, result = value
            self.last_result = result
            why = result["reason"] or result["outcome"]
            raise EpisodeAborted(f"the episode ended before its first step: {why}")
        self._dt = self._header["step_ms"] / 1000.0
        return observe(value, self.n_others), self._info(value, value, [])

    def _record_path(self, record: Any) -> Optional[str]:
        """A recording path for the server: relative ones inside its data folder."""
        if record is None:
            return None
        p = str(os.fspath(record))
        if os.path.isabs(p):
            return p
        if self.server is None:
            raise ValueError(
                f"record={p!r}: give an absolute path inside the attached server's --data-dir"
            )
        return os.path.join(self.server.data_dir, p)

    def _action(self, action: Any) -> wire.Action:
        snap = self._snap
        assert snap is not None, "a snapshot is being answered"
        if self.action_type == "discrete":
            if isinstance(action, np.ndarray) and action.shape == ():
                action = action.item()
            if (
                not isinstance(action, (int, np.integer))
                or isinstance(action, bool)
                or not 0 <= int(action) < len(wire.MACRO_NAMES)
            ):
                raise ValueError(
                    f"action {action!r} is not in the action space Discrete(7): an int 0..6 "
                    f"({', '.join(f'{i} {n}' for i, n in enumerate(wire.MACRO_NAMES))})"
                )
            return wire.macro(snap, int(action))
        try:
            a = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError):
            a = np.full(1, np.nan)
        if a.shape != (2,) or not np.all(np.isfinite(a)) or not self.action_space.contains(a):
            raise ValueError(
                f"action {action!r} is not in the action space: (acceleration in "
                f"[{RAW_ACCEL[0]}, {RAW_ACCEL[1]}] m/s², steering in [{RAW_STEER[0]}, "
                f"{RAW_STEER[1]}] rad), finite"
            )
        return wire.raw(snap, float(a[0]), float(a[1]))

    def step(self, action: Any) -> Tuple[np.ndarray, float, bool, bool, Dict[str, Any]]:
        if self._request is None:
            raise RuntimeError("no episode running: call reset() first")
        msg = self._action(action)
        prev = self._snap
        req, self._request = self._request, None
        self._att.answer(req, msg)
        kind, value = self._wait()
        if kind == "snapshot":
            reward, vec = self._reward(prev, value, None)
            info = self._info(value, prev, vec)
            return observe(value, self.n_others), reward, False, False, info
        end, result = value
        self.last_result = result
        if result["outcome"] == "aborted":
            raise EpisodeAborted(result["reason"] or "aborted")
        last = end["final_snapshot"] if end and end["final_snapshot"] is not None else prev
        reward, vec = self._reward(prev, last, result["outcome"])
        info = self._info(last, prev, vec)
        # the wall-clock timings stay out of info (equal seeds give equal infos); they are in
        # last_result
        timing = ("planning_ms_mean", "planning_ms_max", "iterations_per_s")
        stable = {k: v for k, v in result.items() if k not in timing}
        info.update(outcome=result["outcome"], reason=result["reason"], result=stable)
        terminated = result["outcome"] in ("goal", "collision", "off_road")
        return observe(last, self.n_others), reward, terminated, not terminated, info

    def abort(self, reason: Any = "aborted by the user") -> Optional[Dict[str, Any]]:
        """Gives up the running episode: it ends `aborted` with "planner gave up: REASON" (an
        exception gives "ExceptionType: message"); returns its result (None if none ran)."""
        if isinstance(reason, BaseException):
            reason = f"{type(reason).__name__}: {reason}"
        return self._give_up(str(reason))

    def _counts(self, snap: wire.Snapshot) -> List[int]:
        return list(snap.violations[: min(snap.n_rules, len(self._rules))])

    def _reward(
        self, prev: wire.Snapshot, cur: wire.Snapshot, outcome: Optional[str]
    ) -> Tuple[float, List[float]]:
        p, dt = self.reward, self._dt
        v0, v1 = prev.ego.v, cur.ego.v
        if p["accel_cost"] == "edge":
            a = (v1 - v0) / dt
        elif p["accel_cost"] == "step":
            a = cur.ego.accel
        else:
            raise ValueError(f"accel_cost must be 'edge' or 'step', not {p['accel_cost']!r}")
        st = cur.ego.steer
        lat = abs(v1 * math.tan(st) / WHEELBASE) * v1 * v1
        def phi(v: float) -> float:
            return float(-p["w_potential"] * abs(v - p["desired_speed"]) * dt)

        base = (
            -p["w_accel"] * a * a * dt
            - p["w_lat"] * lat * dt
            - p["w_speed"] * abs(v0 - p["desired_speed"]) * dt
            + (p["discount"] * phi(v1) - phi(v0))
        )
        col = -1.0 if outcome in ("collision", "off_road") else 0.0
        sa = p["sa_collision_weight"] * col + base
        step = [c - b for c, b in zip(self._counts(cur), self._counts(prev))]
        by_name = dict(zip(self._rules, step))
        vec = []
        for e in self.variant.elements:
            if e.kind == "collision+base":
                vec.append(sa)
            elif e.kind == "collision":
                vec.append(col)
            elif e.kind == "base":
                vec.append(base)
            else:  # a rule: its weight per violation (rulesim checked it is one of the set)
                n = by_name.get(e.name, 0)
                vec.append(self._weights[e.name] * n if n else 0.0)
        return float(sa), vec

    def _info(self, snap: wire.Snapshot, prev: wire.Snapshot, vec: List[float]) -> Dict[str, Any]:
        now, before = self._counts(snap), self._counts(prev)
        gap = snap.min_front_gap_m
        self.episode_id = int(snap.episode_id)
        return {
            "tick": int(snap.tick),
            "sim_time_s": float(snap.sim_time_s),
            "state_digest": f"{snap.state_digest:016x}",
            "violations": dict(zip(self._rules, now)),
            "violations_step": {r: c - b for r, c, b in zip(self._rules, now, before)},
            "evaluators": {
                "min_front_gap_m": None if math.isnan(gap) else float(gap),
                "others_exited": int(snap.others_exited),
            },
            "reward_vector": [float(x) for x in vec] if vec else [0.0] * len(
                self.variant.elements
            ),
            "reward_elements": [e.name for e in self.variant.elements],
        }

    def close(self) -> None:
        """Gives up a running episode, detaches, and stops the server it started (removing
        its shared-memory files)."""
        att = getattr(self, "attachment", None)
        if att is not None:
            if self.server is None or self.server.alive():
                try:
                    self._give_up("the environment was closed")
                except Exception:  # the server is going away anyway
                    pass
            att.close()
            self.attachment = None
        control = getattr(self, "control", None)
        sent = False
        if self.server is not None and control is not None and self.server.alive():
            try:
                control.shutdown()
                sent = True
            except Exception:  # stop() below terminates it
                pass
        if control is not None:
            control.delete()
            self.control = None
        if self.server is not None:
            # every port and node of this process is gone: the files can go
            gc.collect()
            self.server.stop(shutdown_sent=sent)
            self.server = None
        super().close()


#: `gymnasium.make("rulesim/Rulesim-v0", scenario=PATH, ...)` builds a `RulesimEnv`
ENV_ID = "rulesim/Rulesim-v0"
if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="rulesim_client.env:RulesimEnv")
