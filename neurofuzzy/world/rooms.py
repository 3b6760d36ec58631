"""Seeded suites of rooms and corridors: walls, boxes, L-shaped and non-convex obstacles, and pillars.

Two layouts, half of each suite apiece (lengths in units):

* **rooms** — a rectangle of walls split by one or two partition walls, each with a door; in each room up to two
  obstacles (a box, an L, a U or a T, any rotation) and pillars; start in the first room, goal in the last.
* **corridor** — a rectangle with one or two baffle walls from alternate sides: a serpentine corridor; boxes and
  pillars in its lanes; start in the bottom lane, goal in the top one.

Every passage (door, baffle gap, lane, the gap between two obstacles or an obstacle and a wall) is at least
``min_passage`` wide: twice the turning radius (wheelbase 2 / tan 30 deg = 3.46) plus a car's body (2.6 x 1.2)
and slack. Starts and goals keep ``min_clearance`` from every surface. A world is kept only when the scripted
expert (:class:`~neurofuzzy.world.shape_expert.ShapeExpert`) has a plan and drives it closed-loop to the goal
without touching anything, both as the point robot (margin 2) and as a disc covering the car's body round its
rear axle (:data:`BODY_RADIUS`, margin 2); the rest are redrawn.

**Files**: today's scenario columns (start, heading, goal; the pillars as the disc columns ``obstacle_x, _y, _r``
and ``obstacle<k>_*``, so today's loader reads them) plus an ``obstacles`` column: the walls and polygons as one
WKT ``GEOMETRYCOLLECTION`` of ``LINESTRING`` and ``POLYGON`` (shapely writes and reads it, to 1e-3 units).
Regenerate the shipped suites with::

    python -m neurofuzzy.world.rooms --n 80 --seed 21 --out data/scenarios/rooms-train.csv
    python -m neurofuzzy.world.rooms --n 40 --seed 22 --out data/scenarios/rooms-validation.csv
    python -m neurofuzzy.world.rooms --n 40 --seed 23 --out data/scenarios/rooms-test.csv
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import random
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import shapely
import torch
from shapely import affinity, wkt
from shapely.geometry import GeometryCollection, LineString, Point, Polygon, box

from neurofuzzy.atomic import atomic_path
from neurofuzzy.world.navigation import DEFAULT_CONFIG, RobotConfig
from neurofuzzy.world.scenarios import COLUMNS, load_scenarios, obstacle_columns
from neurofuzzy.world.shape_expert import ShapeExpert, drive
from neurofuzzy.world.shape_geometry import ShapeWorld, world_from_shapes

#: Units: a disc round the rear axle covering the 2.6 x 1.2 body with 0.3 rear overhang, sqrt(2.3^2 + 0.6^2).
BODY_RADIUS = math.hypot(2.3, 0.6)
#: The WKT column's name.
WKT_COLUMN = "obstacles"


@dataclass(frozen=True)
class RoomParams:
    """The distribution of :func:`generate_rooms` (units; angles in degrees).

    ======================  ========================================================================
    parameter               meaning
    ======================  ========================================================================
    ``width``, ``height``   the outer rectangle, uniform
    ``door``                door and baffle-gap width, uniform (>= ``min_passage``)
    ``size``                an obstacle's extent, uniform
    ``on_route``            share of polygons placed beside the route start -> openings -> goal ...
    ``route_offset``        ... within +- this in x and y of it (the others anywhere in the rectangle)
    ``pillar_radius``       disc radius, uniform
    ``min_passage``         every passage at least this wide: 2 x 3.46 + 2.6 + slack
    ``min_clearance``       start and goal at least this far from every surface
    ``heading_offset_deg``  start heading = the plan's first leg +- uniform in this range
    ======================  ========================================================================
    """

    width: tuple[float, float] = (80.0, 120.0)
    height: tuple[float, float] = (50.0, 75.0)
    door: tuple[float, float] = (12.0, 16.0)
    size: tuple[float, float] = (6.0, 14.0)
    on_route: float = 0.6
    route_offset: float = 6.0
    pillar_radius: tuple[float, float] = (1.5, 3.5)
    min_passage: float = 12.0
    min_clearance: float = 6.0
    heading_offset_deg: tuple[float, float] = (0.0, 45.0)


class Room(NamedTuple):
    """One world: start ``(x, y, theta)``, goal ``(x, y)``, pillars ``[[x, y, r], ...]``, walls and polygons."""

    start: tuple[float, float, float]
    goal: tuple[float, float]
    pillars: list[list[float]]
    shapes: list


def _shape(kind: str, s: float) -> Polygon:
    """A polygon of extent about ``s`` centred near the origin."""
    t = s / 3
    if kind == "box":
        return box(-s / 2, -s / 4, s / 2, s / 4)
    if kind == "L":
        return Polygon([(0, 0), (s, 0), (s, t), (t, t), (t, s), (0, s)])
    if kind == "U":
        return Polygon([(0, 0), (s, 0), (s, s), (s - t, s), (s - t, t), (t, t), (t, s), (0, s)])
    tee = Polygon([(0, s - t), (s, s - t), (s, s), (0, s)]).union(box(s / 2 - t / 2, 0, s / 2 + t / 2, s))
    return tee.simplify(1e-9)  # the union's collinear points would only add circles to the plan


def _frame(w: float, h: float) -> LineString:
    return LineString([(0, 0), (w, 0), (w, h), (0, h), (0, 0)])


def _layout(rng: random.Random, p: RoomParams, corridor: bool) -> tuple[list, list[Polygon], Polygon, Polygon]:
    """Walls, the keep-out zones of the openings, and the start's and the goal's areas."""
    w, h = rng.uniform(*p.width), rng.uniform(*p.height)
    walls = [_frame(w, h)]
    openings: list[Polygon] = []
    if corridor:
        n = rng.choice([1, 2])
        ys = [h * (k + 1) / (n + 1) for k in range(n)]
        for k, yk in enumerate(ys):
            gap = rng.uniform(*p.door)
            left = k % 2 == 0
            walls.append(LineString([(0, yk), (w - gap, yk)] if left else [(gap, yk), (w, yk)]))
            x0, x1 = (w - gap, w) if left else (0, gap)
            openings.append(box(x0, yk - p.min_passage, x1, yk + p.min_passage))
        return walls, openings, box(0, 0, w, ys[0]), box(0, ys[-1], w, h)
    n = rng.choice([1, 2])
    xs = [w * (k + 1) / (n + 1) + rng.uniform(-0.08, 0.08) * w for k in range(n)]
    for xk in xs:
        door = rng.uniform(*p.door)
        y0 = rng.uniform(3.0, h - 3.0 - door)
        walls += [LineString([(xk, 0), (xk, y0)]), LineString([(xk, y0 + door), (xk, h)])]
        openings.append(box(xk - p.min_passage, y0, xk + p.min_passage, y0 + door))
    return walls, openings, box(0, 0, xs[0], h), box(xs[-1], 0, w, h)


def _point_in(rng: random.Random, area: Polygon, keep: list, margin: float) -> tuple[float, float] | None:
    x0, y0, x1, y1 = area.bounds
    for _ in range(200):
        pt = Point(rng.uniform(x0, x1), rng.uniform(y0, y1))
        if area.contains(pt) and all(g.distance(pt) >= margin for g in keep):
            return pt.x, pt.y
    return None


def _near(rng: random.Random, route: LineString, offset: float) -> tuple[float, float]:
    """A point beside the route from the start through the openings to the goal."""
    q = route.interpolate(rng.uniform(0.0, route.length))
    return q.x + rng.uniform(-offset, offset), q.y + rng.uniform(-offset, offset)


def _draw(rng: random.Random, p: RoomParams, corridor: bool) -> Room | None:
    walls, openings, start_area, goal_area = _layout(rng, p, corridor)
    sx_sy = _point_in(rng, start_area, walls, p.min_clearance)
    g_xy = _point_in(rng, goal_area, walls, p.min_clearance)
    if sx_sy is None or g_xy is None:
        return None
    ends = [Point(*sx_sy).buffer(p.min_clearance), Point(*g_xy).buffer(p.min_clearance)]
    inner = shapely.union_all([Polygon(walls[0].coords)]).buffer(-p.min_passage)
    placed: list = []
    polys: list[Polygon] = []
    pillars: list[list[float]] = []
    kinds = ["box", "L", "U", "T"]
    route = LineString([sx_sy, *(o.centroid.coords[0] for o in openings), g_xy])
    for _ in range(rng.randint(2, 4)):  # polygons
        for _ in range(50):
            poly = _shape(rng.choice(kinds), rng.uniform(*p.size))
            poly = affinity.rotate(poly, rng.uniform(0, 360), origin="centroid")
            c = _near(rng, route, p.route_offset) if rng.random() < p.on_route else _point_in(rng, inner, [], 0.0)
            if c is None:
                break
            poly = affinity.translate(poly, c[0] - poly.centroid.x, c[1] - poly.centroid.y)
            if (inner.contains(poly) and all(poly.distance(g) >= p.min_passage for g in walls + placed)
                    and not any(poly.intersects(o) for o in openings + ends)):  # fmt: skip
                placed.append(poly)
                polys.append(poly)
                break
    for _ in range(rng.randint(1, 2)):  # pillars
        for _ in range(50):
            r = rng.uniform(*p.pillar_radius)
            c = _point_in(rng, inner, [], 0.0)
            if c is None:
                break
            disc = Point(*c).buffer(r, quad_segs=32)
            if (all(disc.distance(g) >= p.min_passage for g in walls + placed)
                    and not any(disc.intersects(o) for o in openings + ends)):  # fmt: skip
                placed.append(disc)
                pillars.append([c[0], c[1], r])
                break
    if not pillars:
        return None
    return Room((sx_sy[0], sx_sy[1], 0.0), g_xy, pillars, [*walls, *polys])


def _world(rooms: Sequence[Room]) -> ShapeWorld:
    return world_from_shapes([r.shapes for r in rooms], [r.pillars for r in rooms])


def _solved(rooms: list[Room], rng: random.Random, p: RoomParams, config: RobotConfig) -> list[Room]:
    """The rooms the expert solves closed-loop as the point robot and with the body disc, headings set."""
    world = _world(rooms)
    goal = torch.tensor([r.goal for r in rooms], dtype=torch.float64)
    start = torch.tensor([r.start[:2] for r in rooms], dtype=torch.float64)
    point = ShapeExpert(config)
    graph = point.plan(goal, world)
    first = graph.plan(start)
    ok = torch.isfinite(first.length)
    offsets = [math.radians(rng.uniform(*p.heading_offset_deg)) * rng.choice([-1, 1]) for _ in rooms]
    theta = first.direction + torch.tensor(offsets, dtype=torch.float64)
    theta = torch.remainder(theta + math.pi, 2 * math.pi) - math.pi
    poses = torch.cat([start, theta[:, None]], dim=-1)
    for ex in (point, ShapeExpert(config, body_radius=BODY_RADIUS)):
        out, _ = drive(ex, poses, goal, world, graph if ex is point else None)
        ok &= out.goal & ~out.collision
    return [r._replace(start=(r.start[0], r.start[1], float(theta[i]))) for i, r in enumerate(rooms) if ok[i]]


def generate_rooms(n: int, seed: int, params: RoomParams | None = None,
                   config: RobotConfig = DEFAULT_CONFIG) -> list[Room]:  # fmt: skip
    """``n`` worlds, half rooms and half corridors (alternating), reproducible from ``seed``; only worlds the
    expert solves (see the module docstring). Drawn in batches of 1.25 n + 2, checked together."""
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    rng = random.Random(seed)
    p = params if params is not None else RoomParams()
    kept: list[Room] = []
    while len(kept) < n:
        batch = []
        while len(batch) < math.ceil(1.25 * (n - len(kept))) + 2:
            room = _draw(rng, p, corridor=(len(kept) + len(batch)) % 2 == 1)
            if room is not None:
                batch.append(room)
        kept += _solved(batch, rng, p, config)
    return kept[:n]


def save_rooms(rooms: Sequence[Room], path: str | os.PathLike, prefix: str = "room") -> None:
    """Write a scenario CSV (atomically) with today's columns and the WKT ``obstacles`` column."""
    k = max(len(r.pillars) for r in rooms)
    head = ["id", *COLUMNS, *(c for j in range(2, k + 1) for c in obstacle_columns(j)), WKT_COLUMN]
    with atomic_path(path) as tmp, open(tmp, "w", newline="", encoding="utf-8") as f:
        out = csv.writer(f, lineterminator="\n")
        out.writerow(head)
        for i, r in enumerate(rooms):
            discs = [f"{v:.4f}" for d in r.pillars for v in d] + [""] * 3 * (k - len(r.pillars))
            shapes = wkt.dumps(GeometryCollection(r.shapes), rounding_precision=3)
            pose = [
                f"{r.start[0]:.4f}",
                f"{r.start[1]:.4f}",
                f"{r.start[2]:.6f}",
                f"{r.goal[0]:.4f}",
                f"{r.goal[1]:.4f}",
            ]
            out.writerow([f"{prefix}{i:04d}", *pose, *discs, shapes])


def load_rooms(path: str | os.PathLike) -> tuple[list[Room], ShapeWorld]:
    """Read a rooms CSV: today's loader for the poses and discs, shapely for the ``obstacles`` column."""
    s = load_scenarios(path)
    world = s.obstacles()
    obs, mask = world.discs, world.disc_mask
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    rooms = []
    for i, row in enumerate(rows):
        try:
            geom = wkt.loads(row.get(WKT_COLUMN) or "GEOMETRYCOLLECTION EMPTY")
        except shapely.errors.ShapelyError as e:
            raise ValueError(f"{path}, row {i + 1}, column {WKT_COLUMN!r}: not WKT ({e})") from e
        pillars = [[float(v) for v in o] for o, m in zip(obs[i], mask[i], strict=True) if m]
        start = (float(s.start_x[i]), float(s.start_y[i]), float(s.start_theta[i]))
        goal = (float(s.goal_x[i]), float(s.goal_y[i]))
        rooms.append(Room(start, goal, pillars, list(getattr(geom, "geoms", [geom]))))
    return rooms, _world(rooms)


def main(argv: Sequence[str] | None = None) -> None:
    """Command line: write a seeded rooms-and-corridors suite."""
    ap = argparse.ArgumentParser(prog="python -m neurofuzzy.world.rooms", description=__doc__.split("\n")[0])
    ap.add_argument("--out", required=True, help="CSV to write (atomically)")
    ap.add_argument("--n", type=int, default=100, help="number of worlds (default 100)")
    ap.add_argument("--seed", type=int, default=0, help="random seed")
    ap.add_argument("--prefix", default=None, help="id prefix (default: the output file's stem + '-')")
    a = ap.parse_args(argv)
    rooms = generate_rooms(a.n, a.seed)
    save_rooms(rooms, a.out, a.prefix if a.prefix is not None else Path(a.out).stem + "-")
    print(f"wrote {len(rooms)} world(s) to {a.out}")


if __name__ == "__main__":
    main()
