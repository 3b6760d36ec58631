"""Kept controllers on fresh draws of the validation distributions: a larger validation, never the test suites.

    python bench/bench_fresh_validation.py CONTROLLER [CONTROLLER ...] [--stress 6000] [--cluttered 1000]
        [--one 1000] [--seed 700001] [--json out.json]

The shipped validation suites hold 300 scenarios of each kind, and a kept controller collides in 0-4 of them: too
few to tell two settings apart (docs/safety.md, "The safety step, 0.1"). This draws fresh scenarios from the same
generators the shipped suites come from — stress (:func:`~neurofuzzy.world.stress_suites.solvable_stress`, seed
``--seed``), several discs (:func:`~neurofuzzy.world.scenario_generators.generate_cluttered`, ``--seed + 1``) and
one obstacle (:func:`~neurofuzzy.world.scenario_generators.generate_scenarios`, ``--seed + 2``); the default seeds
lie far from the shipped suites' (30-32 and the generators' own), so nothing here is a test scenario. Each
controller drives every suite in float64 on the CPU. Prints per controller and suite: scenarios, collisions,
near misses (no collision, clearance under 0.5 units, the safety margin), timeouts and seconds; ``--json`` writes
them, atomically.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import torch

from neurofuzzy.atomic import write_text_atomic
from neurofuzzy.fuzzy.controller_file import load_controller
from neurofuzzy.learn.safety_phase import SafetySettings, validation_collisions
from neurofuzzy.world.evaluation import run_controller
from neurofuzzy.world.navigation import RobotConfig
from neurofuzzy.world.scenario_generators import generate_cluttered, generate_scenarios
from neurofuzzy.world.scenarios import Scenarios
from neurofuzzy.world.simulator import Outcome
from neurofuzzy.world.stress_suites import solvable_stress

NEAR_MISS = SafetySettings().margin  # units: the safety phase's default margin


def fresh_suites(stress: int, cluttered: int, one: int, seed: int) -> dict[str, Scenarios]:
    """The three fresh suites, seeded ``seed``, ``seed + 1``, ``seed + 2``."""
    return {"stress": solvable_stress(stress, seed=seed, prefix="fs-"),
            "cluttered": generate_cluttered(cluttered, seed=seed + 1),
            "one": generate_scenarios(one, seed=seed + 2)}  # fmt: skip


def drive(controller: torch.nn.Module, scenarios: Scenarios, config: RobotConfig) -> dict[str, float | int]:
    """Counts of one controller on one suite: ``n``, ``coll``, ``near``, ``to`` and ``s`` (wall seconds)."""
    t0 = time.perf_counter()
    with torch.no_grad():
        r = run_controller(controller, scenarios, config)
    counts = validation_collisions(None, scenarios, config, result=r, margin=NEAR_MISS)
    return {"n": len(scenarios), "coll": counts["collisions"], "near": counts["near_misses"],
            "to": int((r.outcome == Outcome.TIMEOUT).sum()), "s": round(time.perf_counter() - t0, 1)}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("controllers", nargs="+", help="controller files (controller.json)")
    ap.add_argument("--stress", type=int, default=6000, help="fresh stress scenarios (default 6000)")
    ap.add_argument("--cluttered", type=int, default=1000, help="fresh several-disc scenarios (default 1000)")
    ap.add_argument("--one", type=int, default=1000, help="fresh one-obstacle scenarios (default 1000)")
    ap.add_argument("--seed", type=int, default=700001)
    ap.add_argument("--json", help="write the counts here")
    a = ap.parse_args(argv)
    torch.set_num_threads(1)
    suites = fresh_suites(a.stress, a.cluttered, a.one, a.seed)
    config = RobotConfig()
    out = {}
    for path in a.controllers:
        layer = load_controller(path, dtype=torch.float64)
        out[path] = {name: drive(layer, scenarios, config) for name, scenarios in suites.items()}
        print(path, json.dumps(out[path]), flush=True)
    if a.json:
        write_text_atomic(a.json, json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
