"""The rooms-and-corridors suites: the generator's bounds, its seeds, the shipped files, and their figure."""

from __future__ import annotations

import random

import numpy as np
import pytest
import torch
from matplotlib.figure import Figure
from shapely import wkt
from shapely.geometry import LineString, Point

from neurofuzzy.views.shape_plots import plot_shapes
from neurofuzzy.world.navigation import RobotConfig
from neurofuzzy.world.rooms import BODY_RADIUS, RoomParams, _draw, generate_rooms, load_rooms, save_rooms
from neurofuzzy.world.scenarios import SCENARIO_DIR, load_scenarios
from neurofuzzy.world.visibility_graph import VisibilityGraph

P = RoomParams()
SUITES = [SCENARIO_DIR / f"rooms-{name}.csv" for name in ("train", "validation", "test")]


def _pieces(room) -> list:  # noqa: ANN001
    """Every wall segment on its own, every polygon and every disc."""
    out = []
    for g in room.shapes:
        if g.geom_type == "LineString":
            xy = list(g.coords)
            out += [LineString([a, b]) for a, b in zip(xy[:-1], xy[1:], strict=True)]
        else:
            out.append(g)
    return out + [Point(x, y).buffer(r, quad_segs=64) for x, y, r in room.pillars]


def check_bounds(room, tol: float = 2e-3) -> None:  # noqa: ANN001
    """Every passage (door, baffle gap, lane, obstacle to anything) >= min_passage: every two pieces that do
    not touch are that far apart; start and goal keep min_clearance from every surface."""
    pieces = _pieces(room)
    for i, a in enumerate(pieces):
        for b in pieces[i + 1 :]:
            d = a.distance(b)
            assert d < 1e-9 or d >= P.min_passage - tol, (room, a, b, d)
    for q in (room.start[:2], room.goal):
        assert min(g.distance(Point(*q)) for g in pieces) >= P.min_clearance - tol


def test_drawn_worlds_keep_their_bounds() -> None:
    rng = random.Random(7)
    drawn = [r for r in (_draw(rng, P, corridor=k % 2 == 1) for k in range(30)) if r is not None]
    assert len(drawn) >= 20
    for room in drawn:
        check_bounds(room)
    kinds = {g.geom_type for r in drawn for g in r.shapes}
    assert kinds == {"LineString", "Polygon"}
    assert any(not g.convex_hull.equals(g) for r in drawn for g in r.shapes if g.geom_type == "Polygon")


def test_draws_are_reproducible_from_the_seed() -> None:
    def text(seed: int) -> list[str]:
        rng = random.Random(seed)
        return [repr(r) if r is None else wkt.dumps(r.shapes[-1]) + repr(r.start) for r in
                (_draw(rng, P, corridor=k % 2 == 1) for k in range(4))]  # fmt: skip

    assert text(3) == text(3) and text(3) != text(4)


@pytest.mark.parametrize("path", SUITES, ids=lambda p: p.stem)
def test_shipped_suites(path) -> None:  # noqa: ANN001
    s = load_scenarios(path)  # today's loader reads them (the WKT column is an extra column to it)
    rooms, world = load_rooms(path)
    assert len(rooms) == len(s) >= 40
    for room in rooms:
        check_bounds(room)
    # A plan with the car's body disc and the margin (the generator also drove it), checked on a few worlds.
    few = torch.arange(0, len(rooms), max(1, len(rooms) // 6))
    goal = torch.tensor([rooms[i].goal for i in few], dtype=torch.float64)
    start = torch.tensor([rooms[i].start[:2] for i in few], dtype=torch.float64)
    length = VisibilityGraph(goal, world.select(few), BODY_RADIUS + 2.0).plan(start).length
    assert bool(torch.isfinite(length).all())
    assert float((length / torch.linalg.vector_norm(goal - start, dim=-1)).max()) > 1.3  # real detours


def test_save_and_load_round_trip(tmp_path) -> None:  # noqa: ANN001
    rooms, _ = load_rooms(SUITES[2])
    save_rooms(rooms[:3], tmp_path / "r.csv")
    again, world = load_rooms(tmp_path / "r.csv")
    for a, b in zip(rooms[:3], again, strict=True):
        np.testing.assert_allclose(a.start, b.start, atol=1e-4)
        assert all(g.equals_exact(h, 1e-3) for g, h in zip(a.shapes, b.shapes, strict=True))
    assert world.segments.shape[0] == 3 and bool(world.polygon.max() >= 0)


@pytest.mark.slow
def test_generate_rooms_is_reproducible() -> None:
    fast = RobotConfig(dt=0.5, max_steps=600)  # coarser steps: the same checks in a fifth of the time
    a = generate_rooms(1, seed=5, config=fast)
    b = generate_rooms(1, seed=5, config=fast)
    assert wkt.dumps(a[0].shapes[-1]) == wkt.dumps(b[0].shapes[-1]) and a[0].start == b[0].start


def test_figure_draws_every_shape_and_the_scan() -> None:
    rooms, _ = load_rooms(SUITES[2])
    room = rooms[0]
    ang = np.linspace(-np.pi / 2, np.pi / 2, 181) + room.start[2]
    rng = np.full(181, 5.0)
    rng[::3] = np.inf
    fig = plot_shapes(room.shapes, room.pillars, room.start, room.goal, {"path": np.array([room.start[:2], room.goal])},
                      scan=(room.start[0], room.start[1], ang, rng), title="t")  # fmt: skip
    assert isinstance(fig, Figure)
    ax = fig.axes[0]
    n_poly = sum(g.geom_type == "Polygon" for g in room.shapes)
    assert len(ax.patches) >= n_poly + len(room.pillars)
    labels = [h.get_label() for h in ax.get_legend_handles_labels()[0]]
    assert {"wall", "scan", "path", "goal"} <= set(labels)
