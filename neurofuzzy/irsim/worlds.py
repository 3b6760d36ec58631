"""Our scenario suites as IR-SIM world YAML, and IR-SIM worlds of static obstacles as our scenarios.

A world file holds one scenario: IR-SIM's ``world`` (bounds around everything, ``step_time`` = our dt,
``collision_mode: stop``), one ``acker`` robot written by :func:`neurofuzzy.irsim.conventions.robot_yaml` and the
obstacles: ``circle`` for a disc, ``polygon`` and ``linestring`` for the polygons and walls of the ``obstacles``
WKT column. Back, a world's static circles become discs and its polygons, rectangles and linestrings the WKT
(each placed by its obstacle's ``state``, as IR-SIM places it); moving or randomly drawn obstacles are refused.
IR-SIM's ``custom`` block carries what IR-SIM does not read: the scenario's ``id`` and the car's ``law_offset`` (so the
start pose of the law's point comes back exactly).

    python -m neurofuzzy.irsim.worlds data/scenarios/test.csv --out worlds/test      # suite -> test/<id>.yaml
    python -m neurofuzzy.irsim.worlds worlds/test --out test-again.csv               # worlds -> suite
    python -m neurofuzzy.irsim.generate --kind rooms --n 100 --seed 7 --out worlds/rooms-train
    python -m neurofuzzy.irsim.worlds worlds/rooms-train --out rooms-train.csv     # train.py can drive these
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import torch

from neurofuzzy.atomic import write_text_atomic
from neurofuzzy.extras import require
from neurofuzzy.irsim.conventions import DEFAULT_CAR, Car, robot_yaml
from neurofuzzy.safe_paths import confined_path, unique_file_names
from neurofuzzy.shipped import resolve_path
from neurofuzzy.world.navigation import DEFAULT_CONFIG, RobotConfig
from neurofuzzy.world.scenarios import COLUMNS, ScenarioFileError, Scenarios, load_scenarios, save_scenarios

yaml = require("yaml", "irsim", "IR-SIM world files")  # PyYAML, which IR-SIM reads its worlds with

#: The ``state`` of a polygon or wall written in world coordinates.
WORLD_FRAME = (0.0, 0.0, 0.0)
#: IR-SIM's ``state`` of an obstacle that gives none (``ObjectFactory.create_object``): it moves the shape by (1, 1).
IRSIM_DEFAULT_STATE = (1.0, 1.0, 0.0)

#: Free space kept around everything in a world's bounds, units.
BOUNDS_MARGIN = 10.0


class WorldFileError(ValueError):
    """An IR-SIM world file that cannot be used here; the message names the file and what was expected."""


def world_dict(
    start: tuple[float, float, float],
    goal: tuple[float, float],
    obstacles: Sequence[dict[str, Any]],
    car: Car = DEFAULT_CAR,
    config: RobotConfig = DEFAULT_CONFIG,
    name: str = "world",
    extra_points: Iterable[tuple[float, float]] = (),
) -> dict[str, Any]:
    """A whole IR-SIM world: ``world`` bounds, one robot from ``start`` (the law's point) to ``goal``, the given
    IR-SIM obstacle entries, and ``custom.neurofuzzy`` (``id``, ``law_offset``)."""
    points = [start[:2], goal, *extra_points]
    for o in obstacles:
        points += _obstacle_points(o)
    xs, ys = [p[0] for p in points], [p[1] for p in points]
    x0, y0 = math.floor(min(xs) - BOUNDS_MARGIN), math.floor(min(ys) - BOUNDS_MARGIN)
    return {
        "world": {"width": math.ceil(max(xs) + BOUNDS_MARGIN) - x0,
                  "height": math.ceil(max(ys) + BOUNDS_MARGIN) - y0, "offset": [x0, y0],
                  "step_time": float(config.dt), "collision_mode": "stop"},
        "robot": [robot_yaml(start, goal, car, config)],
        "obstacle": list(obstacles),
        "custom": {"neurofuzzy": {"id": name, "law_offset": float(car.law_offset)}},
    }  # fmt: skip


def _obstacle_points(o: dict[str, Any]) -> list[tuple[float, float]]:
    shape = o.get("shape", {})
    if shape.get("name") == "circle":
        x, y = o["state"][:2]
        r = shape["radius"]
        return [(x - r, y - r), (x + r, y + r)]
    pts = [tuple(v) for v in shape.get("vertices", [])]
    if "goal" in o:  # a moving obstacle walks to its goal(s)
        goals = o["goal"] if isinstance(o["goal"][0], list) else [o["goal"]]
        pts += [tuple(g[:2]) for g in goals]
    if "state" in o:
        pts.append(tuple(o["state"][:2]))
    return pts


def circle(x: float, y: float, r: float) -> dict[str, Any]:
    """IR-SIM's static circle obstacle."""
    return {"shape": {"name": "circle", "radius": float(r)}, "state": [float(x), float(y), 0.0]}


def polygon(vertices: Sequence[Sequence[float]]) -> dict[str, Any]:
    """IR-SIM's static polygon obstacle, its vertices in world coordinates (an explicit ``state`` of zeros: IR-SIM's
    default would move it by (1, 1))."""
    return {"shape": {"name": "polygon", "vertices": [[float(x), float(y)] for x, y in vertices]},
            "state": list(WORLD_FRAME)}  # fmt: skip


def wall(points: Sequence[Sequence[float]]) -> dict[str, Any]:
    """IR-SIM's static ``linestring`` obstacle (a wall through the points, world coordinates, as :func:`polygon`)."""
    return {"shape": {"name": "linestring", "vertices": [[float(x), float(y)] for x, y in points]},
            "state": list(WORLD_FRAME)}  # fmt: skip


def scenario_worlds(
    scenarios: Scenarios, car: Car = DEFAULT_CAR, config: RobotConfig = DEFAULT_CONFIG
) -> list[dict[str, Any]]:
    """One world dict per scenario: its discs as IR-SIM circles, its polygons and walls (the ``obstacles`` WKT) as
    IR-SIM ``polygon`` and ``linestring`` obstacles.

    Raises:
        ValueError: a polygon with a hole (IR-SIM's polygons have none); the message names the scenario.
    """
    s = scenarios.to("cpu", torch.float64)
    world = s.obstacles()
    obs, mask = world.discs, world.disc_mask
    worlds = []
    for i, name in enumerate(s.ids):
        discs = [circle(*obs[i, k].tolist()) for k in range(obs.shape[1]) if bool(mask[i, k])]
        discs += _shape_entries(s.shapes[i] if s.shapes is not None else "", name)
        start = (float(s.start_x[i]), float(s.start_y[i]), float(s.start_theta[i]))
        worlds.append(world_dict(start, (float(s.goal_x[i]), float(s.goal_y[i])), discs, car, config, name))
    return worlds


def _shape_entries(text: str, name: str) -> list[dict[str, Any]]:
    """IR-SIM obstacle entries of one ``obstacles`` WKT cell (a polygon's ring without its closing vertex)."""
    if not text.strip():
        return []
    import shapely

    entries = []
    for g in _parts(shapely.from_wkt(text)):
        if g.geom_type != "Polygon":  # LineString, LinearRing: a wall
            entries.append(wall(g.coords))
        elif g.interiors:
            raise ValueError(f"scenario {name}: a polygon with a hole has no IR-SIM shape")
        else:
            entries.append(polygon(list(g.exterior.coords)[:-1]))
    return entries


def _parts(geometry):  # noqa: ANN001, ANN202 - shapely geometries in, an iterator of single ones out
    """The non-empty single geometries of a (multi-part, collection, nested) shapely geometry, in order."""
    if hasattr(geometry, "geoms"):
        for part in geometry.geoms:
            yield from _parts(part)
    elif not geometry.is_empty:
        yield geometry


def dump_world(world: dict[str, Any]) -> str:
    """The YAML text of a world (floats written in full: a round trip is exact)."""
    return yaml.safe_dump(world, sort_keys=False, default_flow_style=None, width=120)


def write_worlds(worlds: Sequence[dict[str, Any]], out: str | os.PathLike) -> list[Path]:
    """Write ``<id>.yaml`` per world into the folder ``out`` (created), each atomically; names made safe and unique."""
    Path(out).mkdir(parents=True, exist_ok=True)
    names = unique_file_names(w["custom"]["neurofuzzy"]["id"] for w in worlds)
    paths = []
    for world, name in zip(worlds, names, strict=True):
        path = confined_path(out, name, ".yaml")
        write_text_atomic(path, dump_world(world))
        paths.append(path)
    return paths


def read_world(path: str | os.PathLike) -> dict[str, Any]:
    """A world file as a dict (IR-SIM's optional ``irsim`` nesting removed). Raises :class:`WorldFileError`."""
    try:
        doc = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as e:
        raise WorldFileError(f"{path}: cannot read the world file ({e})") from e
    if isinstance(doc, dict) and isinstance(doc.get("irsim"), dict):
        doc = doc["irsim"]
    if not isinstance(doc, dict) or not doc.get("robot"):
        raise WorldFileError(f"{path}: expected an IR-SIM world with a 'robot' entry")
    return doc


def world_paths(paths: Iterable[str | os.PathLike]) -> list[Path]:
    """World files from files and folders (a folder's ``*.yaml``, in name order)."""
    out = []
    for p in paths:
        p = Path(p)
        out += sorted(p.glob("*.yaml")) if p.is_dir() else [p]
    if not out:
        raise WorldFileError(f"no world files (*.yaml) in {', '.join(map(str, paths))}")
    return out


def _pose(o: dict[str, Any]) -> tuple[float, float, float]:
    """An IR-SIM object's ``state`` as (x, y, theta), the frame its shape is given in (IR-SIM's default when absent)."""
    state = [float(v) for v in (o.get("state") or IRSIM_DEFAULT_STATE)]
    return tuple((state + [0.0, 0.0, 0.0])[:3])


def _placed(points: Sequence[Sequence[float]], pose: tuple[float, float, float]) -> list[tuple[float, float]]:
    """Points of a shape's frame in the world frame (rotated by the pose's theta, then moved to its x, y)."""
    x, y, theta = pose
    c, s = math.cos(theta), math.sin(theta)
    return [(x + c * float(p[0]) - s * float(p[1]), y + s * float(p[0]) + c * float(p[1])) for p in points]


def _static_obstacle(o: dict[str, Any], path: str | os.PathLike, k: int):  # noqa: ANN202 - a disc or a shapely geometry
    """One static IR-SIM obstacle as ``(x, y, r)`` (a circle) or a shapely ``Polygon`` / ``LineString``.

    IR-SIM places a shape's ``center`` / ``vertices`` (``rectangle``: ``length`` x ``width`` round the origin) in
    the frame of the obstacle's ``state``.
    """
    import shapely

    shape = o.get("shape") or {}
    name = shape.get("name")
    if o.get("behavior") or o.get("kinematics") or "number" in o or "distribution" in o:
        raise WorldFileError(f"{path}: obstacle {k} moves or is a random group (a scenario holds static obstacles)")
    if shape.get("random_shape"):
        raise WorldFileError(f"{path}: obstacle {k} has a random shape (IR-SIM draws it anew each time)")
    pose = _pose(o)
    if name == "circle":
        (x, y), = _placed([shape.get("center", [0.0, 0.0])], pose)
        return (x, y, float(shape["radius"]))
    if name == "rectangle":
        a, b = float(shape.get("length", 1.0)) / 2, float(shape.get("width", 1.0)) / 2
        return shapely.Polygon(_placed([(-a, -b), (a, -b), (a, b), (-a, b)], pose))
    if name in ("polygon", "linestring") and len(shape.get("vertices") or []) >= 2:
        points = _placed(shape["vertices"], pose)
        if name == "linestring":
            return shapely.LineString(points)
        if len(points) < 3 or not (poly := shapely.Polygon(points)).is_valid or poly.area <= 0:
            raise WorldFileError(f"{path}: obstacle {k} is not a valid polygon (3 or more vertices, no crossing)")
        return poly
    raise WorldFileError(f"{path}: obstacle {k} is a {name!r} shape; expected circle, rectangle, polygon or "
                         "linestring with its vertices")  # fmt: skip


def world_scenario(doc: dict[str, Any], path: str | os.PathLike = "world") -> dict[str, Any]:
    """One scenario row from a world of static obstacles: circles as discs (``obstacle<k>_*``), polygons,
    rectangles and ``linestring`` walls as one WKT ``GEOMETRYCOLLECTION`` in ``obstacles`` (absent without them).

    Raises:
        WorldFileError: an obstacle moves, is drawn at random or is of another shape, or the robot is not one
            start pose with a goal.
    """
    import shapely

    from neurofuzzy.world.shapes import to_wkt

    robot = doc["robot"][0] if isinstance(doc["robot"], list) else doc["robot"]
    meta = (doc.get("custom") or {}).get("neurofuzzy", {})
    offset = float(meta.get("law_offset", 0.0))
    state = robot.get("state")
    goal = robot.get("goal")
    if not state or len(state) < 3 or not goal:
        raise WorldFileError(f"{path}: the robot needs a state [x, y, theta, ...] and a goal [x, y, ...]")
    if isinstance(goal[0], list):
        goal = goal[-1]
    xr, yr, theta = (float(v) for v in state[:3])
    row: dict[str, Any] = {"id": str(meta.get("id", Path(path).stem)),
                           "start_x": xr + offset * math.cos(theta), "start_y": yr + offset * math.sin(theta),
                           "start_theta": theta, "goal_x": float(goal[0]), "goal_y": float(goal[1])}  # fmt: skip
    discs, shapes = [], []
    for k, o in enumerate(doc.get("obstacle") or [], start=1):
        got = _static_obstacle(o, path, k)
        (discs if isinstance(got, tuple) else shapes).append(got)
    if not discs and not shapes:
        raise WorldFileError(f"{path}: no obstacle (a scenario has at least one)")
    for k, (x, y, r) in enumerate(discs, start=1):
        stem = "obstacle" if k == 1 else f"obstacle{k}"
        row.update({f"{stem}_x": x, f"{stem}_y": y, f"{stem}_r": r})
    if shapes:
        row["obstacles"] = to_wkt(shapely.GeometryCollection(shapes))
    return row


def worlds_scenarios(paths: Sequence[str | os.PathLike]) -> Scenarios:
    """Our :class:`~neurofuzzy.world.scenarios.Scenarios` from worlds of static obstacles (one scenario each,
    float64; NaN discs where a world has fewer, ``shapes`` where any world has polygons or walls)."""
    rows = [world_scenario(read_world(p), p) for p in paths]
    k = max(sum(1 for c in r if c.endswith("_r")) for r in rows)
    nan = math.nan
    tensors = {c: torch.tensor([r.get(c, nan) for r in rows], dtype=torch.float64) for c in COLUMNS}
    extra = None
    if k > 1:
        extra = torch.tensor([[[r.get(f"obstacle{j}_{a}", nan) for a in "xyr"] for j in range(2, k + 1)]
                              for r in rows], dtype=torch.float64)  # fmt: skip
    shapes = [r.get("obstacles", "") for r in rows] if any("obstacles" in r for r in rows) else None
    return Scenarios(**tensors, ids=[r["id"] for r in rows], extra_obstacles=extra, shapes=shapes)


def main(argv: Sequence[str] | None = None) -> int:
    """Convert a suite CSV to world files, or world files / folders to a suite CSV (by the inputs' kind)."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("inputs", nargs="+", help="a scenario CSV (shipped:NAME allowed), or world files / folders")
    ap.add_argument("--out", required=True, help="folder of world files, or the suite CSV to write")
    ap.add_argument("--law-offset", type=float, default=0.0, help="the law's point ahead of the rear axle, units")
    ap.add_argument("--point", action="store_true", help="a point-sized body instead of the 2.6 x 1.2 car")
    a = ap.parse_args(argv)
    try:
        if len(a.inputs) == 1 and str(a.inputs[0]).endswith(".csv"):
            suite = load_scenarios(resolve_path(a.inputs[0]))
            paths = write_worlds(scenario_worlds(suite, Car(point=a.point, law_offset=a.law_offset)), a.out)
            print(f"{len(paths)} worlds written to {a.out}/")
        else:
            suite = worlds_scenarios(world_paths(a.inputs))
            save_scenarios(suite, a.out)
            print(f"{len(suite)} scenarios written to {a.out}")
    except (WorldFileError, ScenarioFileError, OSError, ValueError) as e:
        print(f"neurofuzzy.irsim.worlds: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
