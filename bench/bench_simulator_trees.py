"""Simulator speed of this tree against another commit's, paired in one run (geometry perception).

    PYTHONPATH=$PWD python bench/bench_simulator_trees.py [--old 73669be] [--repeats 5] [--cases r1,r100,...]

Exports ``--old`` (a commit, default 73669be: the last one before the obstacles became one ``Obstacles``
type) with ``git archive`` into a temporary folder, then starts two worker processes, one per tree, each with
its own ``PYTHONPATH`` and one torch thread (``OMP_NUM_THREADS=1``, ``torch.set_num_threads(1)``). The workers
build the same suites and the paper's controller, warm every case up once, and then time the cases on request.
For each repeat and each case the two trees are asked in turn (the order alternates from repeat to repeat),
so a change of load on a shared machine hits both alike. Each figure is the CPU time (user + system) of the
worker over one run of the case; the printed ratio is ``old CPU / new CPU`` of the medians over ``--repeats``
(above 1: this tree is faster), beside the pairwise ratios' median.

Cases (float64 unless named; goals pushed 10^4 times away so every robot runs every step, as in
``bench_simulator.py``):

=============  ==========================================================================================
``r1``         R = 1, one disc, 400 steps
``r100``       R = 100, one disc, 400 steps
``clutter``    R = 100 scenarios of the cluttered generator (2-6 discs), 400 steps
``r10k32``     R = 10,000, one disc, float32, 200 steps
``r10k``       R = 10,000, one disc, 200 steps
``r10k8``      R = 10,000, K = 8 discs (each tree's ``bench_simulator.with_more_obstacles``), 200 steps
``suite``      a full closed-loop evaluation (``evaluate_controller``) of 1,000 scenarios (seed 1000)
=============  ==========================================================================================
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

CASES = ("r1", "r100", "clutter", "r10k32", "r10k", "r10k8", "suite")
ROOT = Path(__file__).resolve().parent.parent


def _build(case: str):  # noqa: ANN202 - a zero-argument callable running the case, and its check value
    import torch

    from neurofuzzy.fuzzy.controller_file import paper_controller
    from neurofuzzy.world.evaluation import evaluate_controller, run_controller
    from neurofuzzy.world.navigation import RobotConfig
    from neurofuzzy.world.scenarios import generate_cluttered, generate_scenarios

    dtype = torch.float32 if case == "r10k32" else torch.float64
    ctrl = paper_controller(dtype=dtype)
    if case == "suite":
        s = generate_scenarios(1000, seed=1000)
        return lambda: evaluate_controller(ctrl, s, RobotConfig())["success_rate"]
    r = 1 if case == "r1" else 100 if case in ("r100", "clutter") else 10_000
    steps = 400 if r <= 100 else 200
    s = generate_cluttered(r, seed=r) if case == "clutter" else generate_scenarios(r, seed=r)
    if case == "r10k8":
        # each tree's own bench_simulator (the worker's cwd is its tree): the same function in both trees, and it
        # imports that tree's neurofuzzy
        sys.path.insert(0, str(Path.cwd() / "bench"))
        from bench_simulator import with_more_obstacles

        s = with_more_obstacles(s, 8)
    s = s.to(dtype=dtype)
    s.goal_x, s.goal_y = s.goal_x * 1e4, s.goal_y * 1e4
    cfg = replace(RobotConfig(), max_steps=steps)

    def run() -> float:
        res = run_controller(ctrl, s, cfg, threads=1)
        return float(res.min_clearance.double().sum()) + int(res.steps.sum())

    return run


def worker() -> None:
    """Read case names from stdin, answer ``{"cpu": seconds, "check": value}`` lines (first call: warm-up)."""
    import torch

    torch.set_num_threads(1)
    runs: dict = {}
    for line in sys.stdin:
        case = line.strip()
        if case not in runs:
            runs[case] = _build(case)
            runs[case]()
        c0 = time.process_time()
        check = runs[case]()
        cpu = time.process_time() - c0
        print(json.dumps({"cpu": cpu, "check": check}), flush=True)


class Tree:
    """A worker process importing ``neurofuzzy`` from ``root``."""

    def __init__(self, root: Path) -> None:
        env = {**os.environ, "PYTHONPATH": str(root), "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
        self.proc = subprocess.Popen(
            [sys.executable, str(Path(__file__).resolve()), "--worker"], env=env, cwd=root,
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
        )  # fmt: skip

    def run(self, case: str) -> dict:
        self.proc.stdin.write(case + "\n")
        self.proc.stdin.flush()
        return json.loads(self.proc.stdout.readline())

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--old", default="73669be", help="the commit to compare with (default 73669be)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--cases", default=",".join(CASES), help=f"comma-separated, of {', '.join(CASES)}")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker:
        worker()
        return
    cases = [c for c in a.cases.split(",") if c]
    if unknown := set(cases) - set(CASES):
        ap.error(f"unknown cases {sorted(unknown)}; expected some of {', '.join(CASES)}")
    with tempfile.TemporaryDirectory(prefix="bench-old-") as old_root:
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", a.old], check=True, capture_output=True)
        subprocess.run(["tar", "-x", "-C", old_root], input=archive.stdout, check=True)
        trees = {"old": Tree(Path(old_root)), "new": Tree(ROOT)}
        cpu: dict = {c: {"old": [], "new": []} for c in cases}
        print(f"old = {a.old}, new = this tree; 1 thread each; load average {os.getloadavg()[0]:.2f} at the start")
        try:
            for rep in range(a.repeats):
                for case in cases:
                    order = ("old", "new") if rep % 2 == 0 else ("new", "old")
                    got = {name: trees[name].run(case) for name in order}
                    if not math.isclose(got["old"]["check"], got["new"]["check"], rel_tol=1e-9, abs_tol=1e-9):
                        print(f"warning: {case} results differ: {got['old']['check']} vs {got['new']['check']}")
                    for name in order:
                        cpu[case][name].append(got[name]["cpu"])
        finally:
            for t in trees.values():
                t.close()
    print(
        f"median of {a.repeats} paired repeats, CPU seconds per run; load average {os.getloadavg()[0]:.2f} at the end"
    )
    print(f"{'case':>8}  {'old CPU-s':>10}  {'new CPU-s':>10}  {'old/new':>8}  {'pairwise':>8}")
    for case in cases:
        o, n = cpu[case]["old"], cpu[case]["new"]
        pair = statistics.median(x / y for x, y in zip(o, n, strict=True))
        print(f"{case:>8}  {statistics.median(o):10.3f}  {statistics.median(n):10.3f}  "
              f"{statistics.median(o) / statistics.median(n):8.2f}  {pair:8.2f}")  # fmt: skip
    print("old/new above 1: this tree is faster (the same work in less CPU time)")


if __name__ == "__main__":
    main()
