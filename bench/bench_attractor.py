"""What ``--attractor plan`` costs: the time to evaluate a suite with the planned attractor against the goal's.

    python bench/bench_attractor.py                                   # rooms-validation, the car, 3 repeats
    python bench/bench_attractor.py --scenarios data/scenarios/test.csv --repeats 5 --point

Each repeat drives the whole suite with the untrained Table 1 twice, under ``--attractor goal`` and ``plan``
(margin, lookahead from the defaults), with the car's body and the noisy scan unless ``--point``; printed: the
median wall time of each (threads pinned to 1), their ratio, the plan's own share (building the graphs and
tracing the paths: :class:`neurofuzzy.world.attractor.PlanAttractor` alone; every plan run builds its
graphs afresh, as one ``evaluate.py`` run does) and the success of each. The
figures are those of a shared machine: compare the ratio, measured in one run.
"""

from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import replace

import torch

from neurofuzzy.fuzzy.controller_file import paper_controller
from neurofuzzy.world.attractor import PlanAttractor, forget_plans
from neurofuzzy.world.evaluation import run_controller
from neurofuzzy.world.navigation import DEFAULT_CONFIG
from neurofuzzy.world.scenarios import load_scenarios
from neurofuzzy.world.simulator import Outcome

CAR = replace(DEFAULT_CONFIG, perception="scan", scan_noise_std=0.05, scan_dropout=0.02, length=2.6, width=1.2,
              rear_overhang=0.3, d_obs_from="body")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenarios", default="data/scenarios/rooms-validation.csv")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--point", action="store_true", help="the point robot with exact geometry instead of the car")
    a = ap.parse_args()
    torch.set_num_threads(1)
    suite = load_scenarios(a.scenarios)
    robot = DEFAULT_CONFIG if a.point else CAR
    table = paper_controller(dtype=torch.float64)
    times: dict[str, list[float]] = {"goal": [], "plan": [], "planning": []}
    success = {}
    for _ in range(a.repeats):
        for law in ("goal", "plan"):
            forget_plans()  # as in one evaluate.py run: the graphs are built, not found kept
            t = time.perf_counter()
            out = run_controller(table, suite, replace(robot, attractor=law))
            times[law].append(time.perf_counter() - t)
            success[law] = float((out.outcome == Outcome.GOAL).double().mean())
        forget_plans()
        t = time.perf_counter()
        PlanAttractor(suite, replace(robot, attractor="plan"))
        times["planning"].append(time.perf_counter() - t)
    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"{a.scenarios} ({len(suite)} scenarios), {'point robot' if a.point else 'car, noisy scan'}, "
          f"median of {a.repeats}, 1 thread")  # fmt: skip
    print(f"  goal: {med['goal']:.2f} s (success {success['goal']:.1%})")
    print(f"  plan: {med['plan']:.2f} s (success {success['plan']:.1%}), of it planning {med['planning']:.2f} s")
    print(f"  plan / goal: {med['plan'] / med['goal']:.2f}x")


if __name__ == "__main__":
    main()
