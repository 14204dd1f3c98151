"""The peer's verdicts: CommonRoad's own rule monitor (PyPI `commonroad-stl-monitor` 2025.1.1,
module `crmonitor`, BSD-3) on a CommonRoad scenario, every vehicle of it as the ego, printed as
one JSON document in the shape `rulesim audit --json` prints, for the interstate catalogue's
cross-check (issue 36, items 4 and 5).

usage: python crmonitor_dump.py [--cpu-budget-s S] [--world-cpu-budget-s W] SCENARIO.xml RULE...
       (RULE: a name of crmonitor's `traffic_rules_rtamt.yaml`, e.g. R_G1 R_G2 R_G3 R_I1;
        S: the CPU seconds one vehicle x rule evaluation may take, W: the CPU seconds building
        crmonitor's World may take; no limit by default)

What it does, in crmonitor's own API:
- `CommonRoadFileReader(SCENARIO).open()`, `World.create_from_scenario(scenario)` (the default
  `WorldConfig`: interstate scenario type, the default road network parameters);
- per rule one `OfflineRuleEvaluator.create_for_rule(rule, dt=world.dt)`, and for every dynamic
  obstacle of the scenario, in ascending id order, `evaluate(world, id)` over the vehicle's whole
  lifetime, then `reset()` before the next one;
- `evaluate` gives one robustness value per time step from the vehicle's first step on; the rule
  holds at a step where it is >= 0 (anything else, NaN included, is a violation). Per vehicle and
  rule: `violated` (some step violates), `first_violation_s` (the first violating step's
  scenario time, `time_step * dt`: seconds since the scenario's time step 0, not since the
  vehicle appeared; null when none) and `violating_steps` (how many);
- where crmonitor cannot even build its `World` from the scenario (DEU_A9-3_1, format 2018b:
  positions given as shapes; OSC_Overtake-1_1: 34 lanes of 106 km in all, whose curvilinear
  systems take hours), or not within `--world-cpu-budget-s`, every entry is that error;
- where the peer fails (an exception: a projection outside the curvilinear domain and the
  like, or a dynamic obstacle that crmonitor's `World` leaves out: a pedestrian, a bicycle, one
  with fewer than three states) the entry is `{"error": "<exception type>: <message>"}` instead;
  so it is where one evaluation exceeds `--cpu-budget-s` (a profiling timer, so CPU seconds of
  this process, not wall time: `CpuBudgetExceeded`).

The document: `{"peer": {...}, "vehicles": [{"id": <obstacle id>, "rules": {"R_G1":
{"violated": bool, "first_violation_s": float|null, "violating_steps": int}, ...}}, ...]}`.
`peer` holds the package versions, the rules, the scenario's dt and file name, the time
convention, crmonitor's lanes (`lanes`: each lane's id and its lanelets; a vehicle's reference
lane is the occupied lane with the smallest id, so a reimplementation needs these ids) and the
CPU seconds: reading the scenario and building the world (`cpu_s_world`), each rule's
evaluation over all vehicles (`cpu_s_rules`) and their sum (`cpu_s_evaluation`).
Logging and anything crmonitor prints go to stderr; stdout carries the document alone.

Stand-in modules (`crmonitor_standins/`, appended to the END of `sys.path`, so an installed real
package wins). `crmonitor.evaluation` imports `crmonitor.mpr` (the model-predictive robustness,
Gaussian-process models), which imports torch, gpytorch, shap and scikit-learn while it loads;
the model-free evaluation run here never calls them. Each stand-in has exactly the names touched
at load time, anything more raises (AttributeError, or RuntimeError from a constructor), so a
use outside that is loud, never a silent wrong value:
- `torch`: `torch.device(...)`, `torch.cuda.is_available()` (False), `torch.Tensor` in
  annotations (crmonitor/mpr/learning/exact_gp_model.py:24-36, model_trainer.py:75);
- `gpytorch`: `gpytorch.models.ExactGP` as a base class, `gpytorch.likelihoods.Likelihood` in an
  annotation (exact_gp_model.py:31-36);
- `shap`: the bare module (model_evaluator.py:10; used only under `run_shap = False`);
- `sklearn`: `sklearn.metrics.mean_squared_error`, `sklearn.model_selection.train_test_split`,
  imported by name (model_evaluator.py:12, _split_data.py:5).

Install (tests/oracles/requirements-crmonitor.txt is the complete pinned set, crmonitor's
declared torch/gpytorch/shap left out, so it must be installed without dependency resolution):
    python3.11 -m venv ENV && ENV/bin/pip install --no-deps -r tests/oracles/requirements-crmonitor.txt
crmonitor needs Python >= 3.10, < 3.12.
"""

import contextlib
import json
import logging
import os
import signal
import sys
import time
from importlib import metadata

sys.path.append(os.path.join(os.path.dirname(os.path.abspath(__file__)), "crmonitor_standins"))

from commonroad.common.file_reader import CommonRoadFileReader  # noqa: E402

from crmonitor.common.world import World  # noqa: E402
from crmonitor.evaluation import OfflineRuleEvaluator  # noqa: E402

PACKAGES = [
    "commonroad-stl-monitor",
    "commonroad-io",
    "commonroad-clcs",
    "commonroad-drivability-checker",
    "commonroad-route-planner",
    "commonroad-vehicle-models",
    "numpy",
    "shapely",
]


class CpuBudgetExceeded(Exception):
    """One evaluation took more CPU seconds than `--cpu-budget-s`."""


def _over_budget(_signum, _frame):
    raise CpuBudgetExceeded()


def verdict(robustness, start_time_step, dt):
    """The verdict of one robustness trace whose first value is at `start_time_step`."""
    bad = [i for i, r in enumerate(robustness) if not (r >= 0)]
    return {
        "violated": bool(bad),
        "first_violation_s": round((start_time_step + bad[0]) * dt, 9) if bad else None,
        "violating_steps": len(bad),
    }


def error(e):
    message = " ".join(str(e).split())
    return {"error": f"{type(e).__name__}: {message}" if message else type(e).__name__}


def main():
    args = sys.argv[1:]
    budget = world_budget = None
    while args[:1] in (["--cpu-budget-s"], ["--world-cpu-budget-s"]) and len(args) > 1:
        if args[0] == "--cpu-budget-s":
            budget = float(args[1])
        else:
            world_budget = float(args[1])
        args = args[2:]
    if len(args) < 2:
        sys.exit(
            "usage: python crmonitor_dump.py [--cpu-budget-s S] [--world-cpu-budget-s W] "
            "SCENARIO.xml RULE [RULE ...]"
        )
    path, rules = args[0], args[1:]
    signal.signal(signal.SIGPROF, _over_budget)
    logging.basicConfig(stream=sys.stderr, level=logging.WARNING)
    with contextlib.redirect_stdout(sys.stderr):
        t0 = time.process_time()
        scenario, _ = CommonRoadFileReader(path).open()
        dt = scenario.dt
        ids = sorted(o.obstacle_id for o in scenario.dynamic_obstacles)
        results = {i: {} for i in ids}
        cpu_rules = {}
        try:
            if world_budget is not None:
                signal.setitimer(signal.ITIMER_PROF, world_budget)
            world = World.create_from_scenario(scenario)
            signal.setitimer(signal.ITIMER_PROF, 0)
            world_error = None
        except CpuBudgetExceeded:
            world = None
            world_error = f"CpuBudgetExceeded: more than {world_budget:g} CPU seconds"
        except Exception as e:  # the whole scenario is beyond the peer: every entry says why
            signal.setitimer(signal.ITIMER_PROF, 0)
            world, world_error = None, error(e)["error"]
        cpu_world = time.process_time() - t0
        in_world = {} if world is None else {v.id: v for v in world.vehicles}
        for rule in rules if world is not None else []:
            t0 = time.process_time()
            ev = OfflineRuleEvaluator.create_for_rule(rule, dt=dt)
            for i in ids:
                vehicle = in_world.get(i)
                if vehicle is None:
                    o = scenario.obstacle_by_id(i)
                    results[i][rule] = {
                        "error": f"not a vehicle of crmonitor's World (type {o.obstacle_type.value}, "
                        "or fewer than three states)"
                    }
                    continue
                try:
                    if budget is not None:
                        signal.setitimer(signal.ITIMER_PROF, budget)
                    rob = ev.evaluate(world, i)
                    signal.setitimer(signal.ITIMER_PROF, 0)
                    results[i][rule] = verdict(rob, vehicle.start_time, dt)
                except CpuBudgetExceeded:
                    results[i][rule] = {
                        "error": f"CpuBudgetExceeded: more than {budget:g} CPU seconds"
                    }
                except Exception as e:  # the peer's failures are data here
                    signal.setitimer(signal.ITIMER_PROF, 0)
                    results[i][rule] = error(e)
                finally:
                    ev.reset()
            cpu_rules[rule] = round(time.process_time() - t0, 3)
    doc = {
        "peer": {
            "tool": "commonroad-stl-monitor (crmonitor), OfflineRuleEvaluator",
            "versions": {p: metadata.version(p) for p in PACKAGES},
            "python": sys.version.split()[0],
            "scenario": os.path.basename(path),
            "rules": rules,
            "dt": dt,
            "time": "first_violation_s = time_step * dt (seconds since the scenario's step 0)",
            "holds": "robustness >= 0 at the step",
            "cpu_budget_s": budget,
            "world_cpu_budget_s": world_budget,
            "lanes": []
            if world is None
            else [
                {"id": lane.lane_id, "lanelets": sorted(lane.contained_lanelets)}
                for lane in world.road_network.lanes
            ],
            "cpu_s_world": round(cpu_world, 3),
            "cpu_s_rules": cpu_rules,
            "cpu_s_evaluation": round(sum(cpu_rules.values()), 3),
        },
        "vehicles": [
            {
                "id": i,
                "rules": {r: {"error": f"World.create_from_scenario: {world_error}"} for r in rules}
                if world_error
                else results[i],
            }
            for i in ids
        ],
    }
    json.dump(doc, sys.stdout, indent=1)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
