"""The *stress* family of one-obstacle scenario suites: the hard cases the ordinary suites rarely draw.

Beside the one-obstacle suites (:func:`neurofuzzy.world.scenarios.generate_scenarios`: start and goal at least 15
units from the surface, radii 3–15, start headings 20–60° off the goal) and the cluttered ones, a stress suite
draws, seeded (lengths in units, angles in degrees; :class:`StressParams`):

======================  ==========================================================================================
kind (share)            what is drawn
======================  ==========================================================================================
``close`` (1/3)         start and goal between 5 and 15 units from the surface, the obstacle on the line or off it
                        by up to ±(r + 3)
``on_line`` (1/3)       the obstacle's centre exactly on the start–goal line, start and goal at least 5 units from
                        its surface
``behind`` (1/3)        the goal just behind the obstacle: on the line, 5–10 units beyond the far surface
======================  ==========================================================================================

every kind with radii uniform in 3–20 and the start heading up to ±90° off the goal direction (uniform in
0–90°, to a random side). The three suites ``stress-train``, ``stress-validation`` and ``stress-test`` are
drawn with seeds 30, 31 and 32 (300 each; draws the scripted expert cannot drive to the goal are left out,
:func:`solvable_stress`) and shipped as ``data/scenarios/stress-*.csv``. ``stress-train-large`` is the same
draw as ``stress-train`` continued to 1,500 scenarios (its first 300 are ``stress-train``'s): a bigger tuning
suite for the safety phase when a controller from foreign drives still collides (docs/safety.md)::

    python -m neurofuzzy.world.stress_suites --out data/scenarios     # rewrites the three files
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import torch

from neurofuzzy.world.navigation import DEFAULT_CONFIG, wrap_angle
from neurofuzzy.world.scenarios import Scenarios, save_scenarios

#: Seeds and size of the shipped stress suites.
STRESS_SUITES = {"stress-train": 30, "stress-validation": 31, "stress-test": 32}
STRESS_SIZE = 300
#: The larger training suite: (name, seed of the suite it continues, size).
STRESS_TRAIN_LARGE = ("stress-train-large", STRESS_SUITES["stress-train"], 1500)
KINDS = ("close", "on_line", "behind")


@dataclass(frozen=True)
class StressParams:
    """The distribution of :func:`generate_stress` (lengths in units, angles in degrees)."""

    radius: tuple[float, float] = (3.0, 20.0)
    heading_offset_deg: tuple[float, float] = (0.0, 90.0)
    min_surface_distance: float = 5.0  # start and goal never closer to the surface than this
    close_surface_distance: tuple[float, float] = (5.0, 15.0)  # "close": start and goal surface distance
    close_offset: float = 3.0  # "close": the centre off the line by up to +-(r + close_offset)
    on_line_distance: tuple[float, float] = (5.0, 40.0)  # "on_line": start and goal surface distance
    behind_distance: tuple[float, float] = (5.0, 10.0)  # "behind": goal beyond the far surface by this
    start_distance: tuple[float, float] = (10.0, 40.0)  # "behind": start before the near surface by this
    turn_radius: float = DEFAULT_CONFIG.min_turn_radius  # the robot's tightest circle (units)
    escape_margin: float = 1.0  # a full-lock circle on one side at least clears the surface by this


def generate_stress(n: int, seed: int, params: StressParams | None = None, prefix: str = "stress-") -> Scenarios:
    """``n`` stress scenarios (float64, CPU), reproducible from ``seed``; kinds cycle close, on_line, behind.

    Every scenario is built along a random direction from a random start in [-50, 50]^2: the obstacle centre at
    the start's surface distance + r along it (plus the offset of a ``close`` one), the goal beyond. Draws
    whose start or goal would be closer than ``min_surface_distance`` to the surface (a ``close`` offset) are
    redrawn, and so are those where neither full-lock circle from the start pose clears the disc by
    ``escape_margin`` (no room to turn away, whatever the controller).
    """
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    g = torch.Generator().manual_seed(seed)
    p = params if params is not None else StressParams()
    f64 = torch.float64

    def u(lo: float, hi: float) -> float:
        return lo + (hi - lo) * float(torch.rand((), generator=g, dtype=f64))

    rows: list[list[float]] = []
    while len(rows) < n:
        kind = KINDS[len(rows) % len(KINDS)]
        sx, sy, direction = u(-50.0, 50.0), u(-50.0, 50.0), u(-math.pi, math.pi)
        r = u(*p.radius)
        offset = 0.0
        if kind == "close":
            near, far = u(*p.close_surface_distance), u(*p.close_surface_distance)
            offset = u(-1.0, 1.0) * (r + p.close_offset)
        elif kind == "on_line":
            near, far = u(*p.on_line_distance), u(*p.on_line_distance)
        else:
            near, far = u(*p.start_distance), u(*p.behind_distance)
        along = near + r  # the centre's distance from the start along the line
        dist = near + 2 * r + far
        cx, cy = math.cos(direction), math.sin(direction)
        gx, gy = sx + dist * cx, sy + dist * cy
        ox, oy = sx + along * cx - offset * cy, sy + along * cy + offset * cx
        side = 1.0 if float(torch.rand((), generator=g)) < 0.5 else -1.0
        heading = direction + side * math.radians(u(*p.heading_offset_deg))
        start_gap = math.hypot(sx - ox, sy - oy) - r
        goal_gap = math.hypot(gx - ox, gy - oy) - r
        if min(start_gap, goal_gap) < p.min_surface_distance or not _can_escape(sx, sy, heading, ox, oy, r, p):
            continue
        rows.append([sx, sy, heading, gx, gy, ox, oy, r])
    table = torch.tensor(rows, dtype=f64)
    table[:, 2] = wrap_angle(table[:, 2])
    return Scenarios(*(c.clone() for c in table.T.contiguous()), ids=[f"{prefix}{i:04d}" for i in range(n)])


def _can_escape(sx: float, sy: float, heading: float, ox: float, oy: float, r: float, p: StressParams) -> bool:
    """Whether a full-lock circle (``turn_radius``) to the left or to the right from the start pose clears the
    disc by ``escape_margin``: the start leaves the robot room to turn away, whatever it faces."""
    for side in (1.0, -1.0):
        cx = sx - side * p.turn_radius * math.sin(heading)
        cy = sy + side * p.turn_radius * math.cos(heading)
        if math.hypot(cx - ox, cy - oy) - p.turn_radius - r >= p.escape_margin:
            return True
    return False


def stress_kind(index: int) -> str:
    """The kind of the ``index``-th scenario of a stress suite (``close``, ``on_line`` or ``behind``)."""
    return KINDS[index % len(KINDS)]


def solvable_stress(n: int, seed: int, prefix: str = "stress-") -> Scenarios:
    """The first ``n`` scenarios of :func:`generate_stress` (``seed``) that the scripted expert (margin 2, the
    default robot) drives to the goal: a suite that asks nothing the teacher cannot do (about 1 draw in 300
    is dropped: the expert turning back to a goal beside a disc it starts 5–7 units from)."""
    from neurofuzzy.world.expert import ScriptedExpert, drive
    from neurofuzzy.world.simulator import Outcome

    drawn = generate_stress(n + n // 10 + 5, seed, prefix=prefix)
    result = drive(ScriptedExpert(DEFAULT_CONFIG), drawn, DEFAULT_CONFIG)
    ok = torch.nonzero(result.outcome == Outcome.GOAL).flatten()[:n]
    if len(ok) < n:
        raise RuntimeError(f"only {len(ok)} of {len(drawn)} stress draws are solvable by the expert")
    kept = drawn.select(ok.tolist())
    kept.ids = [f"{prefix}{i:04d}" for i in range(n)]
    return kept


def write_stress_suites(folder: str | Path, n: int = STRESS_SIZE) -> list[Path]:
    """Write ``stress-train.csv``, ``stress-validation.csv`` and ``stress-test.csv`` into ``folder``
    (:func:`solvable_stress` with the seeds of :data:`STRESS_SUITES`), and ``stress-train-large.csv``
    (:data:`STRESS_TRAIN_LARGE`, five times ``n``; its ids keep the ``stress-train-`` prefix, so its first ``n``
    rows are ``stress-train.csv``'s)."""
    paths = []
    for name, seed in STRESS_SUITES.items():
        path = Path(folder) / f"{name}.csv"
        save_scenarios(solvable_stress(n, seed, prefix=f"{name}-"), path)
        paths.append(path)
    large, seed, _ = STRESS_TRAIN_LARGE
    path = Path(folder) / f"{large}.csv"
    save_scenarios(solvable_stress(5 * n, seed, prefix="stress-train-"), path)
    return [*paths, path]


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m neurofuzzy.world.stress_suites", description=__doc__.split("\n")[0])
    ap.add_argument("--out", required=True, help="folder for stress-train/validation/test.csv")
    ap.add_argument("--n", type=int, default=STRESS_SIZE, help=f"scenarios per suite (default {STRESS_SIZE})")
    a = ap.parse_args(argv)
    for path in write_stress_suites(a.out, a.n):
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
