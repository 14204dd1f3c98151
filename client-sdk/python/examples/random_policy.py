#!/usr/bin/env python3
"""A random policy in the Gymnasium environment for a few episodes, printing each one's outcome
and violation counts. Uses the `rulesim` binary installed with the package ($RULESIM_BIN
overrides it).

    pip install "./client-sdk/python[gym]"
    python client-sdk/python/examples/random_policy.py
"""
import argparse
from pathlib import Path

from rulesim_client.env import RulesimEnv

HERE = Path(__file__).resolve().parent
DEFAULT = HERE.parents[2] / "scenarios" / "hand" / "hand_03_zipper.toml"

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--scenario", default=str(DEFAULT))
ap.add_argument("--episodes", type=int, default=3)
args = ap.parse_args()

env = RulesimEnv(args.scenario)
env.action_space.seed(0)
try:
    for ep in range(args.episodes):
        obs, info = env.reset(seed=ep)
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
            total += reward
            done = terminated or truncated
        print(
            f"episode {ep}: {info['outcome']} after {info['tick']} steps, return {total:.1f}, "
            f"violations {info['violations']}"
        )
finally:
    env.close()
