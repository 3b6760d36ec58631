"""The visibility-graph planner among any shapes: against the tangent graph on discs, against brute force on
small polygon worlds, and its geometry against shapely."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest
import shapely
import torch
from shapely import affinity
from shapely.geometry import LineString, Point, Polygon, box

from neurofuzzy.world.shape_geometry import (
    inside_polygons,
    nearest_surface,
    segment_distance,
    world_from_shapes,
)
from neurofuzzy.world.tangent_graph import TangentGraph
from neurofuzzy.world.visibility_graph import VisibilityGraph, shortest_path_lengths

F64 = torch.float64


def brute_force(start, goal, shapes, discs, delta, quad=32) -> float:
    """Shortest path on the visibility graph of shapely's densely sampled inflated boundaries (chords of the
    arcs, so at most a hair shorter than the true path)."""
    geoms = [g.buffer(delta, quad_segs=quad) if delta > 0 else g for g in shapes]
    geoms += [Point(x, y).buffer(r + delta, quad_segs=quad) for x, y, r in discs]
    infl = shapely.union_all(geoms)
    pts = [start, goal]
    for part in getattr(infl, "geoms", [infl]):
        for ring in [part.exterior, *part.interiors]:
            pts += list(ring.coords)[:-1]
    pts = np.array(pts)
    shrunk = infl.buffer(-1e-7)
    shapely.prepare(shrunk)
    ii, jj = np.triu_indices(len(pts), 1)
    ok = ~shapely.intersects(shapely.linestrings(np.stack([pts[ii], pts[jj]], 1)), shrunk)
    g = nx.Graph()
    g.add_weighted_edges_from(
        (a, b, float(np.hypot(*(pts[a] - pts[b])))) for a, b, o in zip(ii, jj, ok, strict=True) if o
    )
    try:
        return nx.dijkstra_path_length(g, 0, 1)
    except (nx.NetworkXNoPath, nx.NodeNotFound):
        return math.inf


def hand_worlds() -> list[list]:
    """A wall with a door, a U trap facing the start, an L beside a box, a polygon with a hole, a zigzag."""
    door = [LineString([(50, -40), (50, -3)]), LineString([(50, 9), (50, 40)])]
    trap = [Polygon([(30, -15), (45, -15), (45, 15), (30, 15), (30, 10), (40, 10), (40, -10), (30, -10)])]
    ell = [Polygon([(40, -5), (60, -5), (60, 0), (45, 0), (45, 20), (40, 20)]), box(65, -20, 75, 3)]
    ring = [Polygon([(30, -20), (70, -20), (70, 20), (30, 20)], [[(40, -10), (60, -10), (60, 10), (40, 10)]])]
    zig = [LineString([(30, -30), (30, 10)]), LineString([(60, -10), (60, 30)]), LineString([(45, -3), (48, 2)])]
    return [door, trap, ell, ring, zig]


def random_worlds(n: int, seed: int) -> list[list]:
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        shapes = []
        for _ in range(3):
            kind = rng.integers(3)
            if kind == 0:
                g = box(-rng.uniform(3, 8), -rng.uniform(3, 8), rng.uniform(3, 8), rng.uniform(3, 8))
            elif kind == 1:
                g = Polygon([(0, 0), (12, 0), (12, 4), (4, 4), (4, 10), (0, 10)])
            else:
                g = LineString([(0, -rng.uniform(5, 15)), (0, rng.uniform(5, 15))])
            g = affinity.rotate(g, rng.uniform(0, 180))
            shapes.append(affinity.translate(g, rng.uniform(25, 75), rng.uniform(-12, 12)))
        u = shapely.union_all([g.buffer(2.5) for g in shapes])
        if not (u.contains(Point(0, 0)) or u.contains(Point(100, 0))):
            out.append(shapes)
    return out


@pytest.mark.parametrize("delta", [2.0, 0.0])
def test_matches_brute_force_on_polygon_worlds(delta: float) -> None:
    worlds = hand_worlds() + random_worlds(4, seed=1)
    if delta == 0.0:  # walls have no area: brute force cannot see them without an inflation
        worlds = [[g for g in w if g.geom_type == "Polygon"] for w in worlds]
    R = len(worlds)
    start = torch.zeros(R, 2, dtype=F64)
    goal = torch.tensor([[100.0, 0.0]] * R, dtype=F64)
    got = shortest_path_lengths(start, goal, world_from_shapes(worlds), delta)
    want = torch.tensor([brute_force((0, 0), (100, 0), w, [], delta) for w in worlds], dtype=F64)
    assert bool((want > 100.5).sum() >= 4)  # the worlds make real detours
    rel = (got / want - 1).abs()
    assert float(rel.max()) < 1e-3, rel  # the target is 0.5 %; seen 2e-6 with 192 points per circle


def test_walled_off_goal_has_no_path() -> None:
    cage = [LineString([(90, -5), (90, 5), (110, 5), (110, -5), (90, -5)])]
    got = shortest_path_lengths(torch.zeros(1, 2, dtype=F64), torch.tensor([[100.0, 0.0]], dtype=F64),
                                world_from_shapes([cage]), 1.0)  # fmt: skip
    assert math.isinf(float(got[0]))


def test_matches_tangent_graph_on_discs() -> None:
    g = torch.Generator().manual_seed(3)
    R, K = 8, 5
    discs = torch.cat([torch.rand(R, K, 1, generator=g, dtype=F64) * 60 + 20,
                       torch.rand(R, K, 1, generator=g, dtype=F64) * 40 - 20,
                       torch.rand(R, K, 1, generator=g, dtype=F64) * 6 + 2], dim=-1)  # fmt: skip
    goal = torch.tensor([[100.0, 0.0]] * R, dtype=F64)
    vg = VisibilityGraph(goal, world_from_shapes([[] for _ in range(R)], discs.tolist()), 2.0)
    inflated = discs.clone()
    inflated[..., 2] += 2.0
    tg = TangentGraph(goal, inflated)
    # Query from several points per world, kept out of the inflated discs.
    pts = torch.stack([torch.zeros(R, 2, dtype=F64), torch.tensor([[50.0, 30.0]] * R, dtype=F64),
                       torch.tensor([[60.0, -28.0]] * R, dtype=F64)], dim=1).reshape(-1, 2)  # fmt: skip
    rows = torch.arange(R).repeat_interleave(3)
    d = torch.linalg.vector_norm(pts[:, None] - inflated[rows, :, :2], dim=-1) - inflated[rows, :, 2]
    keep = (d > 0).all(-1)
    a = vg.plan(pts[keep], rows[keep])
    b = tg.plan(pts[keep], rows[keep])
    assert int(keep.sum()) >= 2 * R
    assert bool((b.length > torch.linalg.vector_norm(goal[rows[keep]] - pts[keep], dim=-1) + 0.1).any())
    torch.testing.assert_close(a.length, b.length, rtol=1e-7, atol=0.0)
    torch.testing.assert_close(torch.cos(a.direction), torch.cos(b.direction), rtol=0, atol=1e-7)
    torch.testing.assert_close(torch.sin(a.direction), torch.sin(b.direction), rtol=0, atol=1e-7)


def test_inside_an_obstacle_raises() -> None:
    world = world_from_shapes([[box(-5, -5, 5, 5)]])
    with pytest.raises(ValueError, match="start inside an obstacle"):
        shortest_path_lengths(torch.zeros(1, 2, dtype=F64), torch.tensor([[50.0, 0.0]], dtype=F64), world)


def test_geometry_matches_shapely() -> None:
    rng = np.random.default_rng(0)
    shapes = [Polygon([(0, 0), (10, 0), (10, 10), (6, 10), (6, 4), (0, 4)]), LineString([(20, -5), (25, 15)]),
              Polygon([(30, 0), (40, 0), (40, 10), (30, 10)], [[(33, 3), (37, 3), (37, 7), (33, 7)]])]  # fmt: skip
    pillar = [45.0, 5.0, 2.5]
    pts = rng.uniform([-5, -8], [50, 15], size=(400, 2))
    world = world_from_shapes([shapes] * len(pts), [[pillar]] * len(pts))
    p = torch.tensor(pts, dtype=F64)
    solids = [*shapes, Point(*pillar[:2]).buffer(pillar[2], quad_segs=256)]
    polys = shapely.union_all([g for g in shapes if g.geom_type == "Polygon"])
    inside = torch.tensor([polys.contains(Point(*q)) for q in pts])
    assert bool((inside_polygons(p, world) == inside).all()) and 10 < int(inside.sum()) < 390
    near = nearest_surface(p, world)
    edges = shapely.union_all([g if g.geom_type == "LineString" else g.boundary for g in solids])
    want = torch.tensor([edges.distance(Point(*q)) for q in pts], dtype=F64)
    within = torch.tensor([any(g.contains(Point(*q)) for g in solids if g.geom_type == "Polygon") for q in pts])
    want = torch.where(within, -want, want)
    torch.testing.assert_close(near.clearance, want, rtol=0, atol=1e-3)  # 1e-3: the shapely disc is a polygon
    a, b = rng.uniform(-20, 20, size=(300, 2)), rng.uniform(-20, 20, size=(300, 2))
    c, d = rng.uniform(-20, 20, size=(300, 2)), rng.uniform(-20, 20, size=(300, 2))
    got = segment_distance(*(torch.tensor(v, dtype=F64) for v in (a, b, c, d)))
    want = torch.tensor(
        [LineString([p0, p1]).distance(LineString([q0, q1])) for p0, p1, q0, q1 in zip(a, b, c, d, strict=True)],
        dtype=F64,
    )
    torch.testing.assert_close(got, want.to(F64), rtol=0, atol=1e-9)
    assert int((want == 0).sum()) > 20  # some cross


def test_empty_worlds_of_the_obstacles_type() -> None:
    """Issue 20's Obstacles may have no segments (Ks = 0) or no discs: straight to the goal, or round the disc."""
    from neurofuzzy.world.shape_geometry import ShapeWorld

    none = ShapeWorld(torch.zeros(2, 0, 3, dtype=F64), torch.zeros(2, 0, dtype=torch.bool),
                      torch.zeros(2, 0, 4, dtype=F64), torch.zeros(2, 0, dtype=torch.bool),
                      torch.zeros(2, 0, dtype=torch.long))  # fmt: skip
    start, goal = torch.zeros(2, 2, dtype=F64), torch.tensor([[3.0, 4.0], [-6.0, 8.0]], dtype=F64)
    torch.testing.assert_close(shortest_path_lengths(start, goal, none, 1.0), torch.tensor([5.0, 10.0], dtype=F64))
    disc = none._replace(discs=torch.tensor([[[50.0, 0.0, 10.0]]] * 2, dtype=F64),
                         disc_mask=torch.ones(2, 1, dtype=torch.bool))  # fmt: skip
    goal = torch.tensor([[100.0, 0.0]] * 2, dtype=F64)
    # Tangent, arc, tangent round the disc of radius 10 + 1 centred on the line: 2 sqrt(50^2 - 11^2) + 11 (pi - 2
    # acos(11 / 50)).
    want = 2 * math.sqrt(50**2 - 11**2) + 11 * (math.pi - 2 * math.acos(11 / 50))
    torch.testing.assert_close(shortest_path_lengths(start, goal, disc, 1.0), torch.full((2,), want, dtype=F64))
