"""Seeded IR-SIM worlds of each benchmark kind, written as world YAML.

Every world starts the car's law point at the origin, heading within +-0.3 rad of the goal, which lies L = 40-60
units ahead on the x axis. Obstacles of size s = 3-9 (a circle's radius, a polygon's circumradius) are placed
near the start-goal line (centre within s of it, between 25 % and 75 % of the way), their surface at least 10
units from the start (:data:`START_CLEARANCE`) and 4 from the goal, leaving 4 units between obstacles.

==================  ===================================================================================
kind                world
==================  ===================================================================================
``open-circles``    1-3 circles in an open field (the scripted expert and L_opt apply)
``open``            1-3 obstacles, each a circle or a convex polygon (3-6 vertices), open field
``rooms``           ``open``'s obstacles in a walled room (4 ``linestring`` walls) 30-40 units wide,
                    each obstacle leaving a passage of at least 9 units to one wall
``corridors``       a corridor 12-16 units wide (two walls and end caps), 1-2 boxes on alternate walls
                    leaving a gap of at least 9 units
``moving``          one static obstacle as in ``open`` and 1-2 pedestrians (circles of radius 0.5-1) walking
                    back and forth across the start-goal line at 0.4-1 units/s, ``behavior: dash`` or ``rvo``
==================  ===================================================================================

Nothing here checks that a polygon world is solvable by the car (no planner among polygons yet); the gaps above
are wider than the car's turning diameter (6.9) plus its width.

    python -m neurofuzzy.irsim.generate --kind rooms --n 100 --seed 0 --out worlds/rooms
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from neurofuzzy.irsim.conventions import DEFAULT_CAR, Car
from neurofuzzy.irsim.worlds import circle, polygon, wall, world_dict, write_worlds
from neurofuzzy.world.navigation import DEFAULT_CONFIG, RobotConfig

KINDS = ("open-circles", "open", "rooms", "corridors", "moving")
#: Placement tries before a world is drawn again.
TRIES = 200
#: An obstacle's surface is at least this far from the start's rear axle, units: the car's nose (2.3 ahead) plus
#: its turning radius (3.46) and some room; closer, no controller could turn away in time.
START_CLEARANCE = 10.0


def _convex(rng: np.random.Generator, x: float, y: float, s: float) -> dict[str, Any]:
    k = int(rng.integers(3, 7))
    angles = np.sort(rng.uniform(0, 2 * math.pi, k))
    radii = rng.uniform(0.7 * s, s, k)
    pts = [(x + r * math.cos(a), y + r * math.sin(a)) for a, r in zip(angles, radii, strict=True)]
    from shapely import MultiPoint

    hull = MultiPoint(pts).convex_hull
    if hull.geom_type != "Polygon" or hull.area < 0.5 * s * s:  # a sliver: draw a triangle of the circumradius
        pts = [(x + s * math.cos(a), y + s * math.sin(a)) for a in (0.3, 2.4, 4.4)]
        hull = MultiPoint(pts).convex_hull
    return polygon(list(hull.exterior.coords)[:-1])


def _obstacles(rng, length: float, count: int, circles_only: bool, half_width: float | None) -> list[tuple]:  # noqa: ANN001
    """``count`` placements ``(x, y, s)`` near the line (None when they do not fit after :data:`TRIES`)."""
    placed: list[tuple[float, float, float]] = []
    for _ in range(TRIES):
        if len(placed) == count:
            break
        s = float(rng.uniform(3, 9))
        x, y = float(rng.uniform(0.25, 0.75) * length), float(rng.uniform(-s, s))
        if math.hypot(x, y) < s + START_CLEARANCE or math.hypot(x - length, y) < s + 4:
            continue
        if any(math.hypot(x - a, y - b) < s + c + 4 for a, b, c in placed):
            continue
        if half_width is not None and max(half_width - (y + s), (y - s) + half_width) < 9:
            continue
        placed.append((x, y, s))
    return placed if len(placed) == count else []


def _shapes(rng, placed, circles_only: bool) -> list[dict[str, Any]]:  # noqa: ANN001
    return [circle(x, y, s) if circles_only or rng.random() < 0.5 else _convex(rng, x, y, s) for x, y, s in placed]


def pedestrian(rng: np.random.Generator, x: float, side: float, behavior: str) -> dict[str, Any]:  # noqa: ANN001
    """A pedestrian walking across the x axis at ``x`` from ``side`` (+-1) and back (``loop``)."""
    r, speed = float(rng.uniform(0.5, 1.0)), float(rng.uniform(0.4, 1.0))
    y0, y1 = side * float(rng.uniform(8, 14)), -side * float(rng.uniform(8, 14))
    kin = "omni" if behavior == "dash" else "diff"
    entry: dict[str, Any] = {
        "shape": {"name": "circle", "radius": r},
        "kinematics": {"name": kin},
        "state": [x, y0, -side * math.pi / 2],
        "goal": [[x, y1, 0.0], [x, y0, 0.0]],
        "vel_max": [speed, speed] if kin == "omni" else [speed, 1.0],
        "vel_min": [-speed, -speed] if kin == "omni" else [-speed, -1.0],
        "behavior": {"name": behavior, "loop": True},
        "goal_threshold": 0.3,
    }
    if behavior == "rvo":
        entry["behavior"].update({"vxmax": speed, "vymax": speed, "neighbor_threshold": 6.0})
    return entry


def make_world(kind: str, rng: np.random.Generator, name: str, car: Car = DEFAULT_CAR,
               config: RobotConfig = DEFAULT_CONFIG) -> dict[str, Any]:  # fmt: skip
    """One world dict of ``kind`` (see the module table) drawn from ``rng``."""
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    while True:
        length = float(rng.uniform(40, 60))
        start = (0.0, 0.0, float(rng.uniform(-0.3, 0.3)))
        goal = (length, 0.0)
        if kind in ("open-circles", "open"):
            placed = _obstacles(rng, length, int(rng.integers(1, 4)), kind == "open-circles", None)
            obstacles = _shapes(rng, placed, kind == "open-circles")
        elif kind == "rooms":
            half = float(rng.uniform(15, 20))
            placed = _obstacles(rng, length, int(rng.integers(1, 4)), False, half)
            x0, x1 = -float(rng.uniform(6, 10)), length + float(rng.uniform(6, 10))
            corners = [(x0, -half), (x1, -half), (x1, half), (x0, half)]
            obstacles = _shapes(rng, placed, False) + [wall([corners[i], corners[(i + 1) % 4]]) for i in range(4)]
        elif kind == "corridors":
            half = float(rng.uniform(6, 8))
            x0, x1 = -6.0, length + 6.0
            obstacles = [wall([(x0, -half), (x1, -half)]), wall([(x0, half), (x1, half)]),
                         wall([(x0, -half), (x0, half)]), wall([(x1, -half), (x1, half)])]  # fmt: skip
            side = float(rng.choice([-1.0, 1.0]))
            for frac in (0.35, 0.7)[: int(rng.integers(1, 3))]:
                depth = float(rng.uniform(2.0, 2 * half - 9.0))
                xc, w = frac * length, float(rng.uniform(3, 6))
                y_wall, y_in = side * half, side * (half - depth)
                obstacles.append(polygon([(xc - w / 2, y_wall), (xc + w / 2, y_wall), (xc + w / 2, y_in),
                                          (xc - w / 2, y_in)]))  # fmt: skip
                side = -side
            placed = [None]
        else:  # moving
            placed = _obstacles(rng, length, 1, False, None)
            obstacles = _shapes(rng, placed, False)
            for _ in range(int(rng.integers(1, 3))):
                behavior = "dash" if rng.random() < 0.5 else "rvo"
                x = float(rng.uniform(0.3, 0.85) * length)
                obstacles.append(pedestrian(rng, x, float(rng.choice([-1.0, 1.0])), behavior))
        if placed:
            return world_dict(start, goal, obstacles, car, config, name)


def make_worlds(kind: str, n: int, seed: int = 0, car: Car = DEFAULT_CAR,
                config: RobotConfig = DEFAULT_CONFIG) -> list[dict[str, Any]]:  # fmt: skip
    """``n`` worlds of ``kind``, named ``<kind>-0000`` ..., reproducible from ``seed``."""
    rng = np.random.default_rng([seed, KINDS.index(kind)])
    return [make_world(kind, rng, f"{kind}-{i:04d}", car, config) for i in range(n)]


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--kind", choices=KINDS, required=True)
    ap.add_argument("--n", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", required=True, help="folder for the world files")
    ap.add_argument("--law-offset", type=float, default=0.0, help="the law's point ahead of the rear axle, units")
    a = ap.parse_args(argv)
    paths = write_worlds(make_worlds(a.kind, a.n, a.seed, Car(law_offset=a.law_offset)), Path(a.out))
    print(f"{len(paths)} {a.kind} worlds written to {a.out}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
