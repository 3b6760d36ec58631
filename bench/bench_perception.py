"""Perception throughput: robot-steps per second with the simulated scan against exact geometry, and geometry
against today's code (another checkout), all in one run.

    python bench/bench_perception.py [--repeats 5] [--steps 100] [--robots 10000] [--baseline /work/main]

One thread (``torch.set_num_threads(1)``, the simulator's default), float32, the paper's table in the loop,
R = 10,000 robots that never arrive (goals pushed far away), 8 primitives each: (a) 8 discs (the scenarios of
``bench_simulator.py --obstacles``), (b) 4 discs and a square box (4 segments). Each figure is the median of
``--repeats`` runs of ``--steps`` steps; the variants are interleaved repeat by repeat so that a busy machine
slows them alike. ``--baseline`` names a checkout whose code is timed on (a) in a subprocess per repeat (the
same script, ``--only-geometry``), for the geometry-vs-today ratio.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import torch

from neurofuzzy.fuzzy.controller_file import paper_controller
from neurofuzzy.world.evaluation import run_controller
from neurofuzzy.world.navigation import RobotConfig
from neurofuzzy.world.scenarios import generate_scenarios

HERE = Path(__file__).resolve()


def discs_suite(r: int, k: int = 8):
    """R one-obstacle scenarios plus k - 1 discs scattered around each start (as bench_simulator.py)."""
    s = generate_scenarios(r, seed=r)
    s.goal_x, s.goal_y = s.goal_x * 1e4, s.goal_y * 1e4
    g = torch.Generator().manual_seed(0)
    extra = torch.empty(r, k - 1, 3, dtype=s.start_x.dtype)
    for j in range(k - 1):
        ang = torch.rand(r, generator=g, dtype=s.start_x.dtype) * 2 * math.pi
        dist = 20.0 + 40.0 * torch.rand(r, generator=g, dtype=s.start_x.dtype)
        extra[:, j, 0] = s.start_x + dist * torch.cos(ang)
        extra[:, j, 1] = s.start_y + dist * torch.sin(ang)
        extra[:, j, 2] = 2.0 + 4.0 * torch.rand(r, generator=g, dtype=s.start_x.dtype)
    s.extra_obstacles = extra
    return s


def box_suite(r: int):
    """(b): the first 4 discs of (a) and a 6 x 6 box 25 units ahead of each start (4 segments)."""
    s = discs_suite(r, 4)
    cx = s.start_x + 25 * torch.cos(s.start_theta)
    cy = s.start_y + 25 * torch.sin(s.start_theta)
    s.shapes = [
        f"POLYGON (({x - 3} {y - 3}, {x + 3} {y - 3}, {x + 3} {y + 3}, {x - 3} {y + 3}, {x - 3} {y - 3}))"
        for x, y in zip(cx.tolist(), cy.tolist(), strict=True)
    ]
    return s


def rate(suite, config: RobotConfig) -> float:
    ctrl = paper_controller(dtype=torch.float32)
    t0 = time.perf_counter()
    res = run_controller(ctrl, suite, config, threads=1)
    return int(res.steps.sum()) / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--robots", type=int, default=10_000)
    ap.add_argument("--baseline", default=None, help="a checkout of today's code to time geometry with")
    ap.add_argument("--only-geometry", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    torch.set_num_threads(1)
    geometry = replace(RobotConfig(), max_steps=a.steps)
    discs = discs_suite(a.robots).to(dtype=torch.float32)
    if a.only_geometry:  # one timed run for the parent process (warm-up first)
        rate(discs.select(slice(0, 100)), geometry)
        print(json.dumps(rate(discs, geometry)))
        return
    scan = replace(geometry, perception="scan")
    noisy = replace(scan, scan_noise_std=0.05, scan_dropout=0.02)
    box = box_suite(a.robots).to(dtype=torch.float32)
    runs = {
        "geometry, 8 discs": (discs, geometry),
        "scan, 8 discs": (discs, scan),
        "scan noisy, 8 discs": (discs, noisy),
        "geometry, 4 discs + box": (box, geometry),
        "scan, 4 discs + box": (box, scan),
        "scan noisy, 4 discs + box": (box, noisy),
    }
    times: dict[str, list[float]] = {k: [] for k in runs}
    if a.baseline:
        times["today's code, geometry, 8 discs"] = []
    for suite, cfg in runs.values():
        rate(suite, replace(cfg, max_steps=1))  # warm-up (and the shapes parsed once: a suite's one-time cost)
    for _ in range(a.repeats):
        for name, (suite, cfg) in runs.items():
            times[name].append(rate(suite, cfg))
        if a.baseline:
            env = {**os.environ, "PYTHONPATH": str(Path(a.baseline).resolve()), "OMP_NUM_THREADS": "1"}
            cmd = [sys.executable, str(HERE), "--only-geometry", "--steps", str(a.steps), "--robots", str(a.robots)]
            out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True, cwd=a.baseline)
            times["today's code, geometry, 8 discs"].append(float(out.stdout.strip().splitlines()[-1]))
    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"torch {torch.__version__}, 1 thread, float32, R = {a.robots:,d}, {a.steps} steps, median of {a.repeats}")
    for k, v in med.items():
        print(f"{k:34s} {v / 1e6:8.3f} M robot-steps/s")
    for world in ("8 discs", "4 discs + box"):
        g = med[f"geometry, {world}"]
        print(f"scan / geometry, {world}: {med[f'scan, {world}'] / g:.2f} (noise off), "
              f"{med[f'scan noisy, {world}'] / g:.2f} (noisy)   target >= 0.3")  # fmt: skip
    if a.baseline:
        print(f"geometry / today's code, 8 discs: {med['geometry, 8 discs'] / med[next(reversed(med))]:.2f}"
              "   target >= 1 (no slower)")  # fmt: skip


if __name__ == "__main__":
    main()
