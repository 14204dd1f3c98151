#!/usr/bin/env python3
"""Environment steps per second, measured side by side in one run: one `RulesimEnv`, an
`AsyncVectorEnv` of N of them (each with its own server), the same episodes in-process
(`rulesim run --in-process --planner script:`, one process per episode, its start included),
and highway-env's `merge-v0` when it is installed. Prints one JSON object.

    RULESIM_BIN=target/release/rulesim python client-sdk/python/examples/bench_env.py
"""
import argparse
import json
import os
import subprocess
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

from rulesim_client import wire
from rulesim_client.env import RulesimEnv
from rulesim_client.server import find_binary

HERE = Path(__file__).resolve().parent
DEFAULT = HERE.parents[2] / "scenarios" / "hand" / "hand_10_noisy_drivers.toml"

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--scenario", default=str(DEFAULT))
ap.add_argument("--episodes", type=int, default=20)
ap.add_argument("--vector", type=int, default=4)
ap.add_argument("--wait", default="event", choices=["event", "spin"])
ap.add_argument("--server-spin-us", type=int, default=None,
                help="the servers' --event-spin-us (default: the environment's)")
args = ap.parse_args()
binary = find_binary()
SPIN = {} if args.server_spin_us is None else {"server_spin_us": args.server_spin_us}
ACTION = wire.GAP_KEEPING  # full-length episodes; the policy costs nothing


def single():
    env = RulesimEnv(args.scenario, wait=args.wait, **SPIN)
    steps, lengths = 0, []
    t = time.perf_counter()
    for ep in range(args.episodes):
        env.reset(seed=ep)
        n, done = 0, False
        while not done:
            _, _, term, trunc, _ = env.step(ACTION)
            n += 1
            done = term or trunc
        steps += n
        lengths.append(n)
    wall = time.perf_counter() - t
    env.close()
    return {"steps": steps, "wall_s": wall, "steps_per_s": steps / wall}, lengths


def vector(total_steps):
    venv = gym.vector.AsyncVectorEnv(
        [lambda: RulesimEnv(args.scenario, wait=args.wait, **SPIN) for _ in range(args.vector)]
    )
    venv.reset(seed=0)
    actions = np.full(args.vector, ACTION)
    t = time.perf_counter()
    n = 0
    while n < total_steps:
        venv.step(actions)
        n += args.vector
    wall = time.perf_counter() - t
    venv.close()
    return {"envs": args.vector, "steps": n, "wall_s": wall, "steps_per_s": n / wall}


def in_process(lengths):
    steps = 0
    t = time.perf_counter()
    for ep, n in enumerate(lengths):
        with tempfile.NamedTemporaryFile("w", suffix=".txt", delete=False) as f:
            f.write(f"{wire.MACRO_NAMES[ACTION]} x{n}\n")
        subprocess.run(
            [binary, "run", "--scenario", args.scenario, "--seed", str(ep), "--in-process",
             "--planner", f"script:{f.name}", "--json"],
            check=True, capture_output=True,
        )
        os.unlink(f.name)
        steps += n
    wall = time.perf_counter() - t
    return {"steps": steps, "wall_s": wall, "steps_per_s": steps / wall}


def highway(total_steps):
    try:
        import highway_env  # noqa: F401
    except ImportError:
        return None
    env = gym.make("merge-v0")
    env.reset(seed=0)
    env.action_space.seed(0)
    t = time.perf_counter()
    for _ in range(total_steps):
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        if term or trunc:
            env.reset()
    wall = time.perf_counter() - t
    env.close()
    return {"steps": total_steps, "wall_s": wall, "steps_per_s": total_steps / wall}


one, lengths = single()
out = {
    "scenario": os.path.basename(args.scenario),
    "wait": args.wait,
    "cores": os.cpu_count(),
    "rulesim_env": one,
    "rulesim_vector_env": vector(one["steps"]),
    "rulesim_in_process": in_process(lengths),
    "highway_env_merge_v0": highway(min(one["steps"], 500)),
}
print(json.dumps(out, indent=2))
