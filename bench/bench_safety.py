"""Safety sweep: collisions and timeouts of controllers over many generated scenarios, in chunks, with wall time.

    python bench/bench_safety.py CONTROLLER [CONTROLLER ...] [--n 1000000] [--chunk 50000] [--seed 1000000]
    python bench/bench_safety.py paper runs/NAME/controller.json --n 20000 --json out.json

CONTROLLER is a controller file or ``paper`` (the untrained Table 1). The scenarios come from
:func:`neurofuzzy.world.scenarios.generate_scenarios` with its default :class:`GeneratorParams` — the
distribution the shipped train / validation / test suites were drawn from — chunk k with seed ``--seed + k``
(the default seeds lie far from the shipped suites' and are the same for every controller, so controllers are
compared on the same scenarios). Each chunk is driven in float64 on the CPU through the layer's fast ``infer``
path. Prints per controller: scenarios, collisions, timeouts, their rates, the worst clearance and the wall and
CPU time (on a shared machine the CPU time is the fairer figure); ``--json`` writes them, atomically.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import torch

from neurofuzzy.atomic import write_text_atomic
from neurofuzzy.fuzzy.controller_file import load_controller, paper_controller
from neurofuzzy.world.evaluation import run_controller
from neurofuzzy.world.navigation import RobotConfig
from neurofuzzy.world.scenarios import generate_scenarios
from neurofuzzy.world.simulator import Outcome

N_SCENARIOS = 1_000_000
CHUNK = 50_000
BASE_SEED = 1_000_000


def sweep(controller, n: int, chunk: int, base_seed: int, config: RobotConfig) -> dict[str, float | int]:
    """Drive ``n`` generated scenarios in chunks; counts of each outcome, worst clearance, wall and CPU s."""
    counts = dict.fromkeys(("goal", "collision", "timeout"), 0)
    worst = float("inf")
    wall, cpu = 0.0, 0.0
    for k, start in enumerate(range(0, n, chunk)):
        scenarios = generate_scenarios(min(chunk, n - start), seed=base_seed + k)
        t0, c0 = time.perf_counter(), time.process_time()
        with torch.no_grad():
            result = run_controller(controller, scenarios, config)
        wall += time.perf_counter() - t0
        cpu += time.process_time() - c0
        for name, outcome in (("goal", Outcome.GOAL), ("collision", Outcome.COLLISION), ("timeout", Outcome.TIMEOUT)):
            counts[name] += int((result.outcome == outcome).sum())
        worst = min(worst, float(result.min_clearance.min()))
        print(
            f"  {start + len(scenarios)} scenarios: {counts['collision']} collisions, {counts['timeout']} timeouts, "
            f"{wall:.0f} s",
            file=sys.stderr,
            flush=True,
        )
    return {
        "n": n,
        **counts,
        "collision_rate": counts["collision"] / n,
        "timeout_rate": counts["timeout"] / n,
        "min_clearance": worst,
        "wall_s": wall,
        "cpu_s": cpu,
    }


def main(argv: list[str] | None = None) -> dict[str, dict]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("controllers", nargs="+", metavar="CONTROLLER", help="controller file, or 'paper'")
    ap.add_argument("--n", type=int, default=N_SCENARIOS, help="scenarios per controller (default %(default)s)")
    ap.add_argument("--chunk", type=int, default=CHUNK, help="scenarios per chunk (default %(default)s)")
    ap.add_argument("--seed", type=int, default=BASE_SEED, help="seed of the first chunk (default %(default)s)")
    ap.add_argument("--threads", type=int, default=1, help="torch CPU threads (default %(default)s)")
    ap.add_argument("--json", metavar="OUT", help="write the results as JSON here")
    a = ap.parse_args(argv)
    torch.set_num_threads(a.threads)
    config = RobotConfig()
    results = {}
    for name in a.controllers:
        ctrl = paper_controller(torch.float64) if name == "paper" else load_controller(name, dtype=torch.float64)
        r = sweep(ctrl, a.n, a.chunk, a.seed, config)
        results[name] = r
        print(
            f"{name}: {r['n']} scenarios, {r['collision']} collisions ({r['collision_rate']:.2e}), "
            f"{r['timeout']} timeouts ({r['timeout_rate']:.2e}), worst clearance {r['min_clearance']:.3f}; "
            f"{r['wall_s']:.0f} s wall, {r['cpu_s']:.0f} s CPU",
            flush=True,
        )
    if a.json:
        write_text_atomic(a.json, json.dumps(results, indent=2) + "\n")
    return results


if __name__ == "__main__":
    main()
