"""Parity: our simulator and IR-SIM on the same disc suite, with everything that can be made equal made equal.

IR-SIM side: each scenario as a world (:func:`neurofuzzy.irsim.worlds.scenario_worlds`) with a point-sized body
(a circle of 1e-3), no LiDAR, exact sensing (our own :func:`~neurofuzzy.world.navigation.perceive_scene` of the
world's circles) and the steering lag compensated. What is left differs by design: IR-SIM integrates each step
with explicit Euler (our simulator follows the exact arc), its circles are 64-gons, its collision is the point's
1e-3 circle intersecting one, and its body is checked at the poses only. docs/irsim.md reports the figures.

    python -m neurofuzzy.irsim.parity --scenarios shipped:scenarios/test.csv --controller paper --out parity.csv

Per scenario: both outcomes and step counts, and the largest distance between the two trajectories' positions
at the same step (over the steps both took).
"""

from __future__ import annotations

import argparse
import csv
import sys
import tempfile
from collections.abc import Sequence

import torch

from neurofuzzy.atomic import atomic_path
from neurofuzzy.irsim.bridge import ExpertPolicy, drive_many, load_policy
from neurofuzzy.irsim.conventions import POINT_CAR
from neurofuzzy.irsim.worlds import scenario_worlds, write_worlds
from neurofuzzy.world.evaluation import run_controller
from neurofuzzy.world.navigation import DEFAULT_CONFIG, RobotConfig
from neurofuzzy.world.scenarios import Scenarios
from neurofuzzy.world.simulator import Outcome

#: Columns of :func:`parity_rows`.
PARITY_COLUMNS = ("id", "ours", "irsim", "steps_ours", "steps_irsim", "max_deviation")
#: IR-SIM worlds driven together (lockstep) per batch.
CHUNK = 50


def parity_rows(
    scenarios: Scenarios, spec: str, config: RobotConfig = DEFAULT_CONFIG, chunk: int = CHUNK
) -> list[dict]:
    """Drive ``scenarios`` in both simulators with the controller named ``spec`` (see
    :func:`neurofuzzy.irsim.bridge.load_policy`); one dict per scenario with :data:`PARITY_COLUMNS`
    (``max_deviation`` in units)."""
    policy = load_policy(spec, config)
    ours_ctrl = policy.expert if isinstance(policy, ExpertPolicy) else policy.controller
    s = scenarios.to("cpu", torch.float64)
    ours = run_controller(ours_ctrl, s, config, record=True)
    tr = ours.trajectory
    rows = []
    with tempfile.TemporaryDirectory(prefix="irsim-parity-") as tmp:
        paths = write_worlds(scenario_worlds(s, POINT_CAR, config), tmp)
        for lo in range(0, len(paths), chunk):
            runs = drive_many(paths[lo : lo + chunk], policy, config=config, sensing="exact", lag="compensate",
                              record=True)  # fmt: skip
            for j, run in enumerate(runs):
                i = lo + j
                n = min(int(ours.steps[i]), run.steps) + 1
                dx = tr.x[:n, i] - torch.tensor(run.record["x"][:n], dtype=torch.float64)
                dy = tr.y[:n, i] - torch.tensor(run.record["y"][:n], dtype=torch.float64)
                rows.append({"id": s.ids[i], "ours": Outcome(int(ours.outcome[i])).name.lower(),
                             "irsim": run.outcome, "steps_ours": int(ours.steps[i]), "steps_irsim": run.steps,
                             "max_deviation": float(torch.hypot(dx, dy).max())})  # fmt: skip
    return rows


def parity_summary(rows: Sequence[dict]) -> dict[str, float | int]:
    """How many outcomes agree, and the trajectories' deviation (units): largest, median, 99th percentile."""
    dev = torch.tensor([r["max_deviation"] for r in rows], dtype=torch.float64)
    steps = torch.tensor([abs(r["steps_ours"] - r["steps_irsim"]) for r in rows], dtype=torch.float64)
    return {
        "n": len(rows),
        "same_outcome": sum(r["ours"] == r["irsim"] for r in rows),
        "max_deviation": float(dev.max()),
        "median_deviation": float(dev.median()),
        "p99_deviation": float(torch.quantile(dev, 0.99)),
        "max_step_difference": int(steps.max()),
    }


def main(argv: Sequence[str] | None = None) -> int:
    from neurofuzzy.shipped import resolve_path
    from neurofuzzy.world.scenarios import load_scenarios

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenarios", default="shipped:scenarios/test.csv", help="a disc suite (default: %(default)s)")
    ap.add_argument("--controller", action="append", default=[], help="paper (default), expert, or a file")
    ap.add_argument("--first", type=int, default=None, help="only the first N scenarios")
    ap.add_argument("--out", help="per-scenario CSV (atomically)")
    a = ap.parse_args(argv)
    suite = load_scenarios(resolve_path(a.scenarios))
    if a.first is not None:
        suite = suite.select(slice(0, a.first))
    every = []
    for spec in a.controller or ["paper"]:
        rows = parity_rows(suite, spec)
        every += [{"controller": spec, **r} for r in rows]
        summary = parity_summary(rows)
        print(f"{spec}: " + ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in
                                      summary.items()))  # fmt: skip
        for r in rows:
            if r["ours"] != r["irsim"]:
                print(f"  differs: {r}")
    if a.out:
        with atomic_path(a.out) as tmp, open(tmp, "w", newline="", encoding="utf-8") as f:
            w = csv.DictWriter(f, fieldnames=("controller", *PARITY_COLUMNS), lineterminator="\n")
            w.writeheader()
            w.writerows({k: repr(v) if isinstance(v, float) else v for k, v in r.items()} for r in every)
    return 0


if __name__ == "__main__":
    sys.exit(main())
