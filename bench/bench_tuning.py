"""Tuning throughput: candidate controllers scored per second, batched (P × S robots in one simulation) against
one candidate at a time (P simulations of S robots), in the same run, for several populations P and suites S.

    python bench/bench_tuning.py [--populations 1 4 16 32] [--scenarios 30 100 300] [--repeats 1]
                                 [--dtype float32|float64|both] [--threads 1]

The candidates are the paper's table with seeded random moves of its centres and singletons (σ as in tuning,
0.1 in θ units), so that their runs look like those of a tuning generation; the scenarios are the first S of the
training suite. A candidate is "scored" when its S runs are simulated and its task cost computed. Rates are
per wall-clock second and per CPU second of this process (the fairer figure on a busy machine); the table
ends with the batched / one-at-a-time ratio of each cell, both measured in this same run. The simulation runs
single-threaded unless ``--threads`` says otherwise (as in tuning).
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from neurofuzzy.fuzzy.controller_file import paper_controller
from neurofuzzy.learn.parametrisation import PerRuleParametrisation
from neurofuzzy.learn.population import simulate_population
from neurofuzzy.learn.task_cost import TaskCost
from neurofuzzy.world.metrics import optimal_lengths
from neurofuzzy.world.scenarios import TRAIN_PATH, load_scenarios


def candidates(p: int, seed: int = 0) -> tuple[PerRuleParametrisation, torch.Tensor]:
    param = PerRuleParametrisation(paper_controller(dtype=torch.float64))
    g = torch.Generator().manual_seed(seed)
    theta = param.initial() + 0.1 * torch.randn(p, param.dim, generator=g, dtype=torch.float64)
    return param, param.project(theta)


def score(batches, param, scenarios, l_opt, dtype, threads, cost) -> None:
    """Simulate each batch of candidates ``(P_b, D)`` in one simulation and compute its costs."""
    for theta in batches:
        p = theta.shape[0]
        cost(simulate_population(param.population(theta, dtype), p, scenarios, dtype=dtype, threads=threads,
                                 l_opt=l_opt))  # fmt: skip


def timed(fn, repeats: int) -> tuple[float, float]:
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(wall), statistics.median(cpu)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--populations", type=int, nargs="+", default=[1, 4, 16, 32])
    ap.add_argument("--scenarios", type=int, nargs="+", default=[30, 100, 300])
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--dtype", choices=["float32", "float64", "both"], default="float32")
    ap.add_argument("--threads", type=int, default=1)
    a = ap.parse_args()
    suite = load_scenarios(TRAIN_PATH)
    cost = TaskCost()
    dtypes = ["float32", "float64"] if a.dtype == "both" else [a.dtype]
    print(f"torch {torch.__version__}, simulation threads {a.threads}, median of {a.repeats} repeat(s)")
    print(f"{'dtype':8} {'P':>3} {'S':>4} {'robots':>6}  {'batched cand/s':>14} {'per CPU-s':>9}  "
          f"{'one-by-one cand/s':>17} {'per CPU-s':>9}  {'ratio':>5}")  # fmt: skip
    for name in dtypes:
        dtype = getattr(torch, name)
        for s in a.scenarios:
            scenarios = suite.select(range(s))
            l_opt = optimal_lengths(scenarios)
            for p in a.populations:
                param, theta = candidates(p)
                whole = [theta]  # one batch of P candidates
                single = [theta[i : i + 1] for i in range(p)]  # P batches of one candidate
                args = (param, scenarios, l_opt, dtype, a.threads, cost)
                wb, cb = timed(lambda batches=whole, args=args: score(batches, *args), a.repeats)
                ws, cs = timed(lambda batches=single, args=args: score(batches, *args), a.repeats)
                print(f"{name:8} {p:>3} {s:>4} {p * s:>6}  {p / wb:>14.2f} {p / cb:>9.2f}  {p / ws:>17.2f} "
                      f"{p / cs:>9.2f}  {ws / wb:>5.1f}", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
