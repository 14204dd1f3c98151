"""Tests of `rulesim_client.env.RulesimEnv` against a real `rulesim serve` ($RULESIM_BIN).

Run by the end-to-end test `tests/tests/python_env.rs` (which builds the binary and installs
this package with its `[gym,dev]` extras into a venv), or by hand after
`pip install "./client-sdk/python[gym,dev]"`:
`RULESIM_BIN=target/debug/rulesim python -m unittest discover -s client-sdk/python/tests`.
Checked by hand with Python 3.9 (gymnasium 1.1.1, numpy 2.0.2), 3.11 and 3.13.
"""

import functools
import gc
import glob
import json
import math
import os
import re
import subprocess
import sys
import sysconfig
import tempfile
import unittest
import warnings
from importlib.metadata import PackageNotFoundError
from pathlib import Path
from unittest import mock

import gymnasium as gym
import numpy as np
from gymnasium.utils.env_checker import check_env

from rulesim_client import ControlClient, EpisodeRefused, wire
from rulesim_client.client import iox_config
from rulesim_client import server as server_module
from rulesim_client.server import ServerProcess, bundled_binary, find_binary
from rulesim_client.env import (
    OBS_EGO,
    OBS_OTHER,
    RulesimEnv,
    observe,
)

ROOT = Path(__file__).resolve().parents[3]
BIN = os.environ.get("RULESIM_BIN", str(ROOT / "target" / "debug" / "rulesim"))
ZIPPER = str(ROOT / "scenarios" / "hand" / "hand_03_zipper.toml")
NOISY = str(ROOT / "scenarios" / "hand" / "hand_10_noisy_drivers.toml")
WAITING = str(ROOT / "scenarios" / "scripted" / "zipper_waiting.toml")
EXAMPLES = ROOT / "client-sdk" / "python" / "examples"
CUT_OFF = ROOT / "scenarios" / "scripted" / "cut_off.txt"
SINGLE_MERGE = str(ROOT / "scenarios" / "hand" / "hand_01_single_merge.toml")
MERGE_RULES = ROOT / "scenarios" / "rules" / "merge.toml"
VARIANTS_HEAD = 'format = "rulesim-variants"\nversion = 1\n'


def shm_entries():
    return set(glob.glob("/dev/shm/rsg*"))


def in_process(scenario, seed, script_lines, extra=()):
    """`rulesim run --in-process --planner script:F --json` for the same actions."""
    with tempfile.NamedTemporaryFile("w", suffix=".txt", delete=False) as f:
        f.write("\n".join(script_lines) + "\n")
    try:
        out = subprocess.run(
            [BIN, "run", "--scenario", scenario, "--seed", str(seed), "--in-process",
             "--planner", f"script:{f.name}", "--json", *extra],
            check=True, capture_output=True, text=True, cwd=ROOT,
        )
        return json.loads(out.stdout)
    finally:
        os.unlink(f.name)


def play(env, seed, policy, limit=10_000):
    """Runs one episode; returns (actions, infos, rewards, terminated, truncated)."""
    obs, info = env.reset(seed=seed)
    actions, infos, rewards = [], [info], []
    for _ in range(limit):
        a = policy(obs, info)
        actions.append(a)
        obs, r, term, trunc, info = env.step(a)
        assert env.observation_space.contains(obs)
        infos.append(info)
        rewards.append(r)
        if term or trunc:
            return actions, infos, rewards, term, trunc
    raise AssertionError("episode did not end")


class EnvTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.shm_before = shm_entries()

    def make(self, **kw):
        env = RulesimEnv(kw.pop("scenario", ZIPPER), server_binary=BIN, **kw)
        self.addCleanup(env.close)
        return env

    def test_passes_the_gymnasium_checker_in_both_action_types(self):
        for action_type in ("discrete", "continuous"):
            env = self.make(action_type=action_type)
            with warnings.catch_warnings(record=True) as w:
                warnings.simplefilter("always")
                check_env(env, skip_render_check=True)
            # the checker's remaining advice is about infinite observation bounds and the
            # physical (unnormalised) units of the continuous action: nothing else
            for m in w:
                text = str(m.message)
                self.assertTrue(
                    "infinity" in text or "symmetric and normalized" in text, text
                )

    def test_seeded_episodes_give_the_in_process_digests(self):
        env = self.make()
        rng = np.random.default_rng(7)
        choices = [wire.KEEP_0, wire.KEEP_PLUS_1, wire.KEEP_MINUS_2, wire.GAP_KEEPING]
        policy = lambda obs, info: int(rng.choice(choices))  # noqa: E731
        for seed in (0, 5):
            actions, infos, _, term, trunc = play(env, seed, policy)
            self.assertGreater(len(actions), 20)
            r = in_process(ZIPPER, seed, [wire.MACRO_NAMES[a] for a in actions])
            res = env.last_result
            for k in ("final_digest", "steps", "outcome", "violations", "ego", "seed"):
                self.assertEqual(res[k], r[k], k)
            self.assertEqual(infos[-1]["state_digest"], r["final_digest"])
            self.assertEqual(infos[-1]["tick"], r["steps"])
            self.assertEqual(infos[-1]["violations"], r["violations"])
            self.assertEqual(term, r["outcome"] in ("goal", "collision", "off_road"))
            self.assertEqual(trunc, r["outcome"] == "timeout")
            # ticks count up by one, every step a new state
            self.assertEqual([i["tick"] for i in infos], list(range(len(infos))))

    def test_raw_controls_give_the_in_process_digests(self):
        env = self.make(action_type="continuous")
        rng = np.random.default_rng(3)
        policy = lambda obs, info: np.array(  # noqa: E731
            [rng.uniform(-2.0, 2.0), rng.uniform(-0.01, 0.01)]
        )
        actions, infos, _, _, _ = play(env, 11, policy)
        lines = [f"raw {float(a[0])!r} {float(a[1])!r}" for a in actions]
        r = in_process(ZIPPER, 11, lines)
        self.assertEqual(env.last_result["final_digest"], r["final_digest"])
        self.assertEqual(env.last_result["steps"], r["steps"])

    def test_digests_repeat_step_by_step_for_the_same_seed_and_actions(self):
        env = self.make()
        seq = [wire.GAP_KEEPING] * 40 + [wire.KEEP_MINUS_2] * 10 + [wire.GAP_KEEPING] * 200
        runs = []
        for _ in range(2):
            it = iter(seq)
            _, infos, rewards, _, _ = play(env, 2, lambda o, i: next(it))
            runs.append(([i["state_digest"] for i in infos], rewards))
        self.assertEqual(runs[0], runs[1])
        self.assertEqual(len(set(runs[0][0])), len(runs[0][0]), "every state differs")

    def test_rewards_are_the_sa_reward_and_the_rule_penalties(self):
        env = self.make(scenario=WAITING, reward_variant="sa-lex-zip-sd")
        script = []
        for line in CUT_OFF.read_text().splitlines():
            line = line.split("#")[0].split()
            if line:
                n = int(line[1][1:]) if len(line) > 1 else 1
                script += [wire.MACRO_NAMES.index(line[0])] * n
        it = iter(script)
        _, infos, rewards, _, _ = play(env, 0, lambda o, i: next(it))
        res = env.last_result
        self.assertEqual(res["violations"]["zipper"], 1, res)
        self.assertEqual(infos[1]["reward_elements"], ["collision", "zipper", "safe_distance", "base"])
        vecs = np.array([i["reward_vector"] for i in infos[1:]])
        # the rule elements pay -1 per violation, at the step it happens
        self.assertEqual(vecs[:, 1].sum(), -res["violations"]["zipper"])
        self.assertEqual(vecs[:, 2].sum(), -res["violations"]["safe_distance"] + infos[0]["violations"]["safe_distance"])
        zip_steps = [k + 1 for k, v in enumerate(vecs[:, 1]) if v]
        self.assertEqual(zip_steps, [res["violation_first_tick"]["zipper"]])
        self.assertTrue(np.all(vecs[:, 0] == 0.0), "no collision")
        # no collision: SA = r_base, the last element
        np.testing.assert_array_equal(np.array(rewards), vecs[:, 3])

    def test_a_variant_of_a_users_file_optimises_a_rule_of_a_users_rule_set(self):
        # issue 25's example as a user writes it: merge.toml plus keep_lane, and a variants
        # file with sa-lex-keep and nothing else
        d = Path(tempfile.mkdtemp())
        rules = d / "keep-rules.toml"
        rules.write_text(
            MERGE_RULES.read_text()
            + '\n[[rules]]\nname = "keep_lane"\nformula = "G !lane_change"\nweight = -1.0\n'
        )
        variants = d / "keep-variants.toml"
        variants.write_text(
            VARIANTS_HEAD
            + '[[variants]]\nname = "sa-lex-keep"\nlabel = "SA-Lex (Keep)"\n'
            'elements = ["collision", "keep_lane", "base"]\n'
        )
        env = self.make(scenario=SINGLE_MERGE, rules=str(rules), variants=str(variants),
                        reward_variant="sa-lex-keep")
        self.assertEqual(env.variant.label, "SA-Lex (Keep)")
        self.assertEqual(env.variant.file, str(variants))
        self.assertFalse(env.variant.bundled)
        self.assertEqual([e.kind for e in env.variant.elements], ["collision", "rule", "base"])
        # the ego on the ending right lane: slow down behind the car on the left, change left,
        # then keep the lane to the goal
        seq = [wire.KEEP_MINUS_2] * 5 + [wire.CHANGE_LEFT] * 30
        it = iter(seq)
        _, infos, rewards, term, _ = play(env, 0, lambda o, i: next(it, wire.GAP_KEEPING))
        res = env.last_result
        self.assertEqual(res["violations"]["keep_lane"], 1, res)
        self.assertTrue(term, res)
        for i in infos:
            self.assertEqual(i["reward_elements"], ["collision", "keep_lane", "base"])
            self.assertEqual(len(i["reward_vector"]), 3)
        vecs = np.array([i["reward_vector"] for i in infos[1:]])
        # keep_lane pays the rule's weight (-1) at the step the ego's centre crosses the lane
        # boundary, and nothing at any other
        changed = [k + 1 for k, v in enumerate(vecs[:, 1]) if v]
        self.assertEqual(changed, [res["violation_first_tick"]["keep_lane"]])
        self.assertEqual(vecs[:, 1].sum(), -1.0)
        self.assertEqual(infos[changed[0]]["violations_step"]["keep_lane"], 1)
        self.assertTrue(5 < changed[0] <= len(seq), f"the crossing comes during the change: {changed}")
        self.assertTrue(np.all(vecs[:, 0] == 0.0), res)
        np.testing.assert_array_equal(np.array(rewards), vecs[:, 2])
        # the same episode's zipper and safe-distance counts are still counted, not rewarded
        self.assertEqual(set(infos[-1]["violations"]), {"zipper", "safe_distance", "collision", "keep_lane"})
        # a rule element pays the rule's weight per violation, as the planner's; an edited rule
        # set is read again at the next reset
        rules.write_text(rules.read_text().replace("weight = -1.0\n", "weight = -2.25\n"))
        it = iter(seq)
        _, again, _, _, _ = play(env, 0, lambda o, i: next(it, wire.GAP_KEEPING))
        self.assertEqual(sum(i["reward_vector"][1] for i in again[1:]), -2.25)
        self.assertEqual([i["state_digest"] for i in again], [i["state_digest"] for i in infos])
        # a reset with the bundled rules (no keep_lane) is refused with the binary's message
        with self.assertRaisesRegex(
            EpisodeRefused,
            re.escape(f"{variants}:6:26: variant 'sa-lex-keep': element 'keep_lane' is neither "
                      "\"collision\", \"base\" nor a rule of rule set 'merge'"),
        ):
            env.reset(seed=0, options={"rules": str(MERGE_RULES)})
        # and the constructor's rule set is checked when the environment is made
        with self.assertRaisesRegex(ValueError, r"keep-variants.toml:6:26: variant 'sa-lex-keep'"):
            RulesimEnv(SINGLE_MERGE, variants=str(variants), reward_variant="sa-lex-keep",
                       server_binary=BIN)

    def test_the_bundled_variants_give_their_elements_from_rulesim(self):
        out = subprocess.run([BIN, "variants", "--json"], check=True, capture_output=True,
                             text=True, cwd=ROOT)
        listed = json.loads(out.stdout)
        bundled = listed["variants"]
        self.assertEqual(len(bundled), 6)
        # the default variant is rulesim's, said once by the binary and read here
        self.assertEqual([v["name"] for v in bundled if v["default"]], [listed["default"]])
        plain = self.make()
        self.assertEqual(plain.variant.name, listed["default"])
        self.assertEqual(plain.reward_variant, listed["default"])
        for v in bundled:
            env = self.make(reward_variant=v["name"])
            env.reset(seed=3)
            info = env.step(wire.GAP_KEEPING)[4]
            self.assertEqual(info["reward_elements"], [e["name"] for e in v["elements"]])
            self.assertEqual(len(info["reward_vector"]), len(v["elements"]))
            env.close()
        sa = self.make(reward_variant="sa")
        sa.reset(seed=3)
        _, r, _, _, info = sa.step(wire.GAP_KEEPING)
        self.assertEqual(info["reward_elements"], ["collision+base"])
        self.assertEqual(info["reward_vector"], [r])

    def test_reward_formula_by_hand(self):
        env = self.make()
        env.reset(seed=0)
        prev, cur = wire.Snapshot(), wire.Snapshot()
        prev.ego.v, cur.ego.v, cur.ego.accel, cur.ego.steer = 10.0, 10.4, 2.0, 0.0
        r, vec = env._reward(prev, cur, None)
        dt = 0.2
        phi = lambda v: -32.0 * abs(v - 14.0) * dt  # noqa: E731
        base = -0.5 * 4.0 * dt - 5.0 * 4.0 * dt + (0.9 * phi(10.4) - phi(10.0))
        self.assertAlmostEqual(r, base, places=12)
        self.assertEqual(vec[0], 0.0)
        r, vec = env._reward(prev, cur, "collision")
        self.assertAlmostEqual(r, base - 400.0, places=12)
        self.assertEqual(vec[0], -1.0)
        # braking at a standstill: no speed change, no acceleration cost (the reference's
        # edge cost); the "step" cost squares the applied -8
        prev.ego.v, cur.ego.v, cur.ego.accel = 0.0, 0.0, -8.0
        still = -5.0 * 14.0 * dt + (0.9 * phi(0.0) - phi(0.0))
        self.assertAlmostEqual(env._reward(prev, cur, None)[0], still, places=12)
        env.reward["accel_cost"] = "step"
        self.assertAlmostEqual(env._reward(prev, cur, None)[0], still - 0.5 * 64.0 * dt, places=12)

    def test_the_observation_is_ego_then_the_nearest_others_relative_and_masked(self):
        s = wire.Snapshot()
        s.ego.x, s.ego.y, s.ego.theta, s.ego.v = 10.0, 0.0, math.pi / 2, 5.0
        s.ego.lane = 1
        s.n_others = 2
        s.others[0].id, s.others[0].x, s.others[0].y, s.others[0].lane = 3, 10.0, 20.0, wire.NO_INDEX
        s.others[1].id, s.others[1].x, s.others[1].y, s.others[1].theta = 4, 12.0, 5.0, math.pi / 2
        s.others[1].flags = wire.FLAG_CHANGING
        o = observe(s, 3)
        self.assertEqual(o.shape, (OBS_EGO + 3 * OBS_OTHER,))
        self.assertEqual(list(o[:4]), [10.0, 0.0, math.pi / 2, 5.0])
        self.assertEqual(o[8], 1.0)
        near = o[OBS_EGO : OBS_EGO + OBS_OTHER]  # id 4: 5 m ahead, 2 m to the right
        self.assertEqual(near[0], 1.0)
        np.testing.assert_allclose(near[1:3], [5.0, -2.0], atol=1e-12)
        self.assertEqual(near[3], 0.0)
        self.assertEqual(near[9], 1.0)
        far = o[OBS_EGO + OBS_OTHER : OBS_EGO + 2 * OBS_OTHER]
        np.testing.assert_allclose(far[1:3], [20.0, 0.0], atol=1e-12)
        self.assertEqual(far[8], -1.0)
        self.assertTrue(np.all(o[OBS_EGO + 2 * OBS_OTHER :] == 0.0), "padding is zero")

    def test_a_vector_of_four_environments_matches_single_ones(self):
        # noisy drivers: every seed gives another episode, so crossed wires would show
        steps = 30
        acts = [wire.GAP_KEEPING] * 4
        # forkserver: a forked child would inherit this process's iceoryx2 state (the other
        # tests' nodes), which iceoryx2 does not support
        venv = gym.vector.AsyncVectorEnv(
            [functools.partial(RulesimEnv, NOISY, server_binary=BIN) for _ in range(4)],
            context="forkserver",
        )
        try:
            _, infos = venv.reset(seed=100)
            digests = [[d] for d in infos["state_digest"]]
            for _ in range(steps):
                _, _, term, trunc, infos = venv.step(np.array(acts))
                self.assertFalse(np.any(term | trunc))
                for k in range(4):
                    digests[k].append(infos["state_digest"][k])
        finally:
            venv.close()
        self.assertEqual(len({d[-1] for d in digests}), 4, "four different episodes")
        env = self.make(scenario=NOISY)
        for k in range(4):
            _, info = env.reset(seed=100 + k)
            single = [info["state_digest"]]
            for _ in range(steps):
                single.append(env.step(acts[k])[4]["state_digest"])
            self.assertEqual(digests[k], single, f"environment {k}")

    def test_a_policy_that_raises_aborts_the_episode_and_the_next_reset_works(self):
        env = self.make()
        obs, info = env.reset(seed=4)
        def policy(obs, info):
            if info["tick"] == 7:
                raise ValueError("no idea at tick 7")
            return wire.GAP_KEEPING
        with self.assertRaises(ValueError) as caught:
            while True:
                obs, _, _, _, info = env.step(policy(obs, info))
        res = env.abort(caught.exception)
        self.assertEqual(res["outcome"], "aborted")
        self.assertEqual(res["steps"], 7)
        self.assertTrue(res["reason"].endswith("planner gave up: ValueError: no idea at tick 7"), res["reason"])
        with self.assertRaises(RuntimeError):
            env.step(0)
        # a reset in the middle of an episode gives it up, then plays the next normally
        env.reset(seed=4)
        env.step(wire.GAP_KEEPING)
        _, _, _, _, _ = play(env, 4, lambda o, i: wire.GAP_KEEPING)
        self.assertEqual(env.last_result["outcome"], in_process(ZIPPER, 4, ["gap_keeping x300"])["outcome"])

    def test_bad_input_gets_clear_errors(self):
        env = self.make()
        with self.assertRaisesRegex(EpisodeRefused, "no_such_scenario.toml"):
            env.reset(options={"scenario": "no_such_scenario.toml"})
        bad_rules = Path(tempfile.mkdtemp()) / "bad.toml"
        bad_rules.write_text('format = "rulesim-rules"\nversion = 1\nname = "x"\n[[rules]]\nname = "r"\nformula = "G ("\n')
        with self.assertRaisesRegex(EpisodeRefused, r"bad.toml:\d+:\d+"):
            env.reset(options={"rules": str(bad_rules)})
        with self.assertRaisesRegex(ValueError, "unknown reset option 'scenery'"):
            env.reset(options={"scenery": ZIPPER})
        with self.assertRaisesRegex(RuntimeError, "call reset"):
            env.step(0)
        env.reset(seed=1)
        for bad in (7, -1, 2.5, "keep_0", True, np.array([1, 2])):
            with self.assertRaisesRegex(ValueError, r"not in the action space Discrete\(7\)"):
                env.step(bad)
        # the episode goes on after a refused action
        self.assertEqual(env.step(np.int64(wire.GAP_KEEPING))[4]["tick"], 1)
        cont = self.make(action_type="continuous")
        cont.reset(seed=1)
        for bad in ([20.0, 0.0], [0.0, 1.0], [math.nan, 0.0], [1.0], "fast"):
            with self.assertRaisesRegex(ValueError, "not in the action space"):
                cont.step(bad)
        with self.assertRaisesRegex(ValueError, "action_type"):
            RulesimEnv(ZIPPER, action_type="steering", server_binary=BIN)
        with self.assertRaisesRegex(
            ValueError,
            "reward_variant 'sa-zip': unknown variant 'sa-zip', expected one of sa, sa-lex, "
            "sa-lex-zip, sa-lex-sd, sa-lex-zip-sd, sa-lex-sd-zip$",
        ):
            RulesimEnv(ZIPPER, reward_variant="sa-zip", server_binary=BIN)
        with self.assertRaisesRegex(ValueError, "reward_params 'zipper_rule' is gone: a variant's elements name its rules"):
            RulesimEnv(ZIPPER, reward_params={"zipper_rule": "zip"}, server_binary=BIN)
        bad_variants = Path(tempfile.mkdtemp()) / "v.toml"
        bad_variants.write_text(VARIANTS_HEAD + '[[variants]]\nname = "sa-lex"\nlabel = "X"\nelements = ["base"]\n')
        with self.assertRaisesRegex(ValueError, re.escape(
            f"{bad_variants}:4:8: variant 'sa-lex' is already defined in scenarios/mcts/variants.toml"
        )):
            RulesimEnv(ZIPPER, variants=bad_variants, server_binary=BIN)
        with self.assertRaisesRegex(ValueError, "nor a rule of rule set '\\(none\\)'"):
            RulesimEnv(ZIPPER, no_rules=True, server_binary=BIN)
        with self.assertRaisesRegex(FileNotFoundError, "not an executable"):
            RulesimEnv(ZIPPER, server_binary="/no/such/rulesim")

    def test_a_server_of_another_wire_version_is_refused_at_attach(self):
        old = wire.WIRE_SCHEMA_VERSION
        wire.WIRE_SCHEMA_VERSION = old + 1
        try:
            with self.assertRaisesRegex(RuntimeError, f"speaks wire schema version {old}, this client {old + 1}"):
                RulesimEnv(ZIPPER, server_binary=BIN)
        finally:
            wire.WIRE_SCHEMA_VERSION = old

    def test_registered_with_gymnasium(self):
        env = gym.make("rulesim/Rulesim-v0", scenario=ZIPPER, server_binary=BIN)
        try:
            obs, _ = env.reset(seed=0)
            self.assertEqual(obs.shape, env.observation_space.shape)
        finally:
            env.close()

    def test_attaches_to_a_running_server_and_leaves_it_running(self):
        server = ServerProcess(BIN)
        try:
            env = RulesimEnv(ZIPPER, instance=server.instance, prefix=server.prefix)
            try:
                play(env, 0, lambda o, i: wire.GAP_KEEPING)
                self.assertEqual(env.last_result["planner"], "gym")
            finally:
                env.close()
            self.assertTrue(server.alive(), "close() leaves a server it did not start")
            # and the next client finds the instance free again
            env = RulesimEnv(ZIPPER, instance=server.instance, prefix=server.prefix)
            try:
                env.reset(seed=1)
                self.assertEqual(env.step(wire.GAP_KEEPING)[4]["tick"], 1)
            finally:
                env.close()
            control = ControlClient(server.instance, iox_config(server.prefix))
            self.assertEqual(control.status()["episodes_served"], 2)
            control.shutdown()
            control.delete()
        finally:
            gc.collect()
            server.stop(shutdown_sent=True)

    def test_a_recorded_episode_replays_with_its_digests(self):
        out = Path(tempfile.mkdtemp())
        env = self.make(data_dir=str(out))
        env.reset(seed=6, options={"record": "ep.rsrec"})
        done = False
        while not done:
            _, _, term, trunc, info = env.step(wire.GAP_KEEPING)
            done = term or trunc
        rec = out / "ep.rsrec"
        self.assertEqual(env.last_result["recording"], str(rec))
        rep = subprocess.run([BIN, "replay", str(rec), "--json"], capture_output=True, text=True, cwd=ROOT)
        self.assertEqual(rep.returncode, 0, rep.stderr)
        self.assertEqual(json.loads(rep.stdout)["final_digest"], info["state_digest"])
        with self.assertRaisesRegex(EpisodeRefused, "outside"):
            env.reset(options={"record": "/elsewhere/ep.rsrec"})

    def test_the_random_policy_example_prints_each_episode(self):
        out = subprocess.run(
            [sys.executable, str(EXAMPLES / "random_policy.py"), "--episodes", "2"],
            capture_output=True, text=True, timeout=300, env=dict(os.environ, RULESIM_BIN=BIN),
        )
        self.assertEqual(out.returncode, 0, out.stderr)
        lines = out.stdout.splitlines()
        self.assertEqual(len(lines), 2, out.stdout)
        for k, line in enumerate(lines):
            self.assertRegex(line, rf"^episode {k}: (goal|collision|off_road|timeout) after \d+ steps, "
                             r"return -?\d+\.\d, violations \{'zipper': \d+, 'safe_distance': \d+, 'collision': \d+\}$")

    def test_the_planner_template_plays_an_episode(self):
        # the template attaches to instance "demo" (under this server's own prefix)
        server = ServerProcess(BIN, instance="demo")
        env = dict(os.environ, RULESIM_IOX_PREFIX=server.prefix)
        planner = None
        control = None
        try:
            planner = subprocess.Popen(
                [sys.executable, str(EXAMPLES / "planner_template.py")], env=env,
                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            )
            control = ControlClient("demo", iox_config(server.prefix))
            try:
                kind, res = control.start_episode(
                    scenario=ZIPPER, seed=3, attach_timeout_ms=30_000
                ).wait(120)
            except Exception as e:
                planner.kill()
                _, err = planner.communicate()
                raise AssertionError(f"{e}; server: {server.output()}; planner: {err}") from e
            self.assertEqual(kind, "episode", res)
            self.assertEqual(res["planner"], "my-planner")
            self.assertIn(res["outcome"], ("goal", "timeout"), res)
            control.shutdown()
            _, err = planner.communicate(timeout=30)
            self.assertEqual(planner.returncode, 0, err)
        finally:
            if planner is not None and planner.poll() is None:
                planner.kill()
                planner.communicate()
            if control is not None:
                control.delete()
                control = None
            gc.collect()
            server.stop(shutdown_sent=True)

    def test_the_installed_package_is_typed_and_passes_mypy_strict(self):
        import rulesim_client

        pkg = Path(rulesim_client.__file__).parent
        self.assertTrue((pkg / "py.typed").is_file(), "py.typed is installed")
        # as a user's checker sees it: the installed package, found through its py.typed
        out = subprocess.run(
            [sys.executable, "-m", "mypy", "--strict", "--ignore-missing-imports",
             "-p", "rulesim_client"],
            capture_output=True, text=True, timeout=600, cwd=tempfile.gettempdir(),
        )
        self.assertEqual(out.returncode, 0, out.stdout + out.stderr)

    @classmethod
    def tearDownClass(cls):
        left = shm_entries() - cls.shm_before
        if left:
            raise AssertionError(f"shared-memory files left behind: {sorted(left)}")


class FindBinaryTest(unittest.TestCase):
    """Which `rulesim` the package starts: `server_binary=`, $RULESIM_BIN, the one installed
    with the package, the PATH, in this order (`server.find_binary`). Run against the installed
    package, as the suite is."""

    def setUp(self):
        self.empty = tempfile.mkdtemp()  # a PATH without any rulesim
        self.addCleanup(os.rmdir, self.empty)

    def test_the_installed_package_brings_its_binary_into_the_scripts_folder(self):
        bundled = bundled_binary()
        self.assertIsNotNone(bundled, "the installed package lists no rulesim binary")
        self.assertEqual(Path(bundled).parent, Path(sysconfig.get_path("scripts")))
        out = subprocess.run([bundled, "--help"], capture_output=True, text=True, timeout=60)
        self.assertEqual(out.returncode, 0, out.stderr)
        self.assertIn("serve", out.stdout)

    def test_rulesim_bin_overrides_the_bundled_binary_and_the_bundled_one_the_path(self):
        with mock.patch.dict(os.environ, {"RULESIM_BIN": BIN, "PATH": self.empty}):
            self.assertEqual(find_binary(), BIN)
            self.assertEqual(find_binary("/bin/sh"), "/bin/sh")
        # a rulesim on the PATH loses to the bundled one
        on_path = Path(self.empty) / "rulesim"
        on_path.symlink_to(BIN)
        self.addCleanup(on_path.unlink)
        env = {k: v for k, v in os.environ.items() if k != "RULESIM_BIN"}
        with mock.patch.dict(os.environ, dict(env, PATH=self.empty), clear=True):
            self.assertEqual(find_binary(), bundled_binary())
            with mock.patch.object(server_module, "_bundled", return_value=(None, "none")):
                self.assertEqual(find_binary(), str(on_path))

    def test_a_missing_binary_names_the_three_places_looked(self):
        env = {k: v for k, v in os.environ.items() if k != "RULESIM_BIN"}
        with mock.patch.dict(os.environ, dict(env, PATH=self.empty), clear=True), \
                mock.patch.object(server_module.importlib.metadata, "distribution",
                                  side_effect=PackageNotFoundError("rulesim-client")):
            with self.assertRaises(FileNotFoundError) as e:
                find_binary()
        msg = str(e.exception)
        self.assertIn("$RULESIM_BIN is not set", msg)
        self.assertIn(f"the rulesim-client package is not installed for {sys.executable}", msg)
        self.assertIn("no 'rulesim' on the PATH", msg)
        with mock.patch.dict(os.environ, {"RULESIM_BIN": self.empty}):
            with self.assertRaisesRegex(FileNotFoundError, r"from \$RULESIM_BIN\) is not an executable"):
                find_binary()


if __name__ == "__main__":
    unittest.main()
