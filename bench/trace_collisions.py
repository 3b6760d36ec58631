"""Why a controller collides: every colliding scenario of a suite, with the last seconds before contact.

For each collision it prints the scenario's geometry (kind of a stress scenario, and of its first obstacle: radius,
the start's and the goal's surface distance, the start heading and the obstacle centre off the start-goal line, in
degrees) and
every fifth step of the last ``--seconds`` before contact: d_obs (units), theta_obs (deg, negative = left),
theta_rep (deg) and phi (deg, positive = left)::

    python bench/trace_collisions.py runs/X/controller.json --suite shipped:scenarios/stress-test.csv
"""

from __future__ import annotations

import argparse
import math
import sys

import torch

from neurofuzzy.fuzzy.controller_file import load_controller
from neurofuzzy.shipped import resolve_path
from neurofuzzy.world.evaluation import run_controller
from neurofuzzy.world.navigation import DEFAULT_CONFIG, wrap_angle
from neurofuzzy.world.scenarios import Scenarios, load_scenarios
from neurofuzzy.world.simulator import Outcome
from neurofuzzy.world.stress_suites import stress_kind


def _deg(angle: float) -> float:
    return math.degrees(float(wrap_angle(torch.tensor(angle))))


def geometry(s: Scenarios, i: int) -> str:
    """One line on scenario ``i``: kind (stress suites), radius, surface gaps, heading and obstacle offsets."""
    sx, sy, heading = float(s.start_x[i]), float(s.start_y[i]), float(s.start_theta[i])
    gx, gy = float(s.goal_x[i]), float(s.goal_y[i])
    ox, oy, r = float(s.obstacle_x[i]), float(s.obstacle_y[i]), float(s.obstacle_r[i])
    line = math.atan2(gy - sy, gx - sx)
    kind = stress_kind(int(s.ids[i][-4:])) if s.ids[i].startswith("stress-") else "-"
    return (f"{s.ids[i]} {kind} r={r:.1f} start gap={math.hypot(sx - ox, sy - oy) - r:.1f} "
            f"goal gap={math.hypot(gx - ox, gy - oy) - r:.1f} heading off={_deg(heading - line):.0f} "
            f"obstacle off={_deg(math.atan2(oy - sy, ox - sx) - line):.1f}")  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python bench/trace_collisions.py", description=__doc__.split("\n")[0])
    ap.add_argument("controller", help="a controller file (controller.json)")
    ap.add_argument("--suite", default="shipped:scenarios/stress-test.csv", help="a scenario CSV (shipped:NAME: the "
                    "shipped data)")
    ap.add_argument("--seconds", type=float, default=6.0, help="how long before contact to print")
    a = ap.parse_args(argv)
    path = resolve_path(a.suite)
    suite = load_scenarios(path).to(dtype=torch.float64)
    layer = load_controller(a.controller).double()
    result = run_controller(layer, suite, DEFAULT_CONFIG, record=True)
    tr = result.trajectory
    hits = torch.nonzero(result.outcome == Outcome.COLLISION).flatten().tolist()
    print(f"{len(hits)} collisions of {len(suite.ids)} ({path})")
    back = int(round(a.seconds / DEFAULT_CONFIG.dt))
    for i in hits:
        end = int(result.steps[i])
        print(geometry(suite, i) + f" contact at step {end}")
        for t in range(max(0, end - back), end + 1, 5):
            print(f"   t={t * DEFAULT_CONFIG.dt:5.1f} s  d_obs={float(tr.d_obs[t, i]):6.2f}  "
                  f"theta_obs={float(tr.theta_obs[t, i]):6.1f}  theta_rep={float(tr.theta_rep[t, i]):6.1f}  "
                  f"phi={math.degrees(float(tr.phi[t, i])):5.1f}")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
