"""Obstacles of any shape (neurofuzzy.world.obstacles, rays, shapes): distances, rays, inside tests and swept
collision against shapely and hand examples; world files with WKT shapes."""

import math
import re

import pytest
import shapely
import torch
from shapely.geometry import LineString, Point, Polygon

from neurofuzzy.world.navigation import RobotConfig
from neurofuzzy.world.obstacles import Obstacles, chord_hits, clearance, inside_polygon, segment_segment_distance
from neurofuzzy.world.rays import nearest_in_wedge, ray_distances
from neurofuzzy.world.scenarios import (
    CLUTTERED_TEST_PATH,
    TEST_PATH,
    ScenarioFileError,
    Scenarios,
    load_scenarios,
    save_scenarios,
)
from neurofuzzy.world.shapes import shapes_tensor, to_wkt
from neurofuzzy.world.simulator import Outcome, simulate

F64 = torch.float64
#: An L-shaped polygon with a square hole, a wall and a disc: every kind of primitive.
L_SHAPE = Polygon(
    [(10, -10), (30, -10), (30, 0), (20, 0), (20, 10), (10, 10)], [[(12, -8), (14, -8), (14, -6), (12, -6)]]
)
WALL = LineString([(-5, 15), (25, 25), (40, 15)])
DISC = (-10.0, -5.0, 4.0)


def world(geoms=(L_SHAPE, WALL), discs=(DISC,), rows=1) -> Obstacles:
    text = to_wkt(shapely.GeometryCollection(list(geoms)))
    seg, pid = shapes_tensor([text] * rows)
    d = torch.tensor([list(discs)] * rows, dtype=F64)
    from neurofuzzy.world.obstacles import segments_from_padded

    return Obstacles.from_discs(d).with_segments(*segments_from_padded(seg, pid))


def shapely_ray(ox, oy, angle, geoms, far=1e4):
    ray = LineString([(ox, oy), (ox + far * math.cos(angle), oy + far * math.sin(angle))])
    best = math.inf
    for g in geoms:
        hit = ray.intersection(g.boundary if g.geom_type == "Polygon" else g)
        if not hit.is_empty:
            best = min(best, Point(ox, oy).distance(hit))
    return best


def test_rays_against_discs_segments_and_polygons_match_shapely():
    g = torch.Generator().manual_seed(1)
    n = 200
    ox = -20 + 60 * torch.rand(n, generator=g, dtype=F64)
    oy = -20 + 50 * torch.rand(n, generator=g, dtype=F64)
    ang = 2 * math.pi * torch.rand(n, 3, generator=g, dtype=F64)
    w = world(rows=n)
    got = ray_distances(w, ox, oy, ang)
    disc = Point(DISC[0], DISC[1]).buffer(DISC[2], quad_segs=4096)
    checked = 0
    for i in range(n):
        inside_disc = math.hypot(ox[i] - DISC[0], oy[i] - DISC[1]) < DISC[2]
        for j in range(3):
            want = (
                0.0 if inside_disc else shapely_ray(float(ox[i]), float(oy[i]), float(ang[i, j]), [L_SHAPE, WALL, disc])
            )
            if math.isinf(want):
                assert math.isinf(float(got[i, j]))
            else:
                assert float(got[i, j]) == pytest.approx(want, abs=2e-3)  # the disc is a 16384-gon in shapely
                checked += math.isfinite(want)
    assert checked > 100


def test_ray_by_hand():
    w = world(geoms=[LineString([(5, -1), (5, 1)])], discs=[(0.0, 10.0, 2.0)])
    o = torch.zeros(1, dtype=F64)
    got = ray_distances(w, o, o, torch.tensor([[0.0, math.pi / 2, math.pi, math.atan2(1, 5)]], dtype=F64))
    assert got[0].tolist() == pytest.approx([5.0, 8.0, math.inf, math.hypot(5, 1)])


def test_clearance_and_inside_polygon_match_shapely_with_holes():
    g = torch.Generator().manual_seed(2)
    n = 400
    px = 5 + 30 * torch.rand(n, generator=g, dtype=F64)
    py = -15 + 30 * torch.rand(n, generator=g, dtype=F64)
    w = world(rows=n)
    inside = inside_polygon(w, px, py)
    c = clearance(w, px, py)
    disc = Point(DISC[0], DISC[1])
    for i in range(n):
        p = Point(float(px[i]), float(py[i]))
        assert bool(inside[i]) == L_SHAPE.contains(p)
        surface = min(L_SHAPE.exterior.distance(p), *(h.distance(p) for h in L_SHAPE.interiors), WALL.distance(p),
                      disc.distance(p) - DISC[2])  # fmt: skip
        assert float(c[i]) == pytest.approx(-surface if L_SHAPE.contains(p) else surface, abs=1e-9)
    assert 20 < int(inside.sum()) < n - 20  # both sides were tried, the hole included


def test_segment_distance_matches_shapely():
    g = torch.Generator().manual_seed(3)
    a, b = 10 * torch.rand(300, 4, generator=g, dtype=F64), 10 * torch.rand(300, 4, generator=g, dtype=F64)
    got = segment_segment_distance(a, b)
    for i in range(300):
        want = LineString(a[i].view(2, 2).tolist()).distance(LineString(b[i].view(2, 2).tolist()))
        assert float(got[i]) == pytest.approx(want, abs=1e-9)


def test_nearest_in_wedge_by_hand():
    # A disc whose centre is behind the right edge of a +-90 deg wedge (bearing -100 deg) but reaches into it:
    # the nearest point in the wedge is the first hit of the edge ray; a wall straight ahead is its foot point.
    c = (10 * math.cos(math.radians(-100)), 10 * math.sin(math.radians(-100)))
    w = world(geoms=[LineString([(20, -5), (20, 5)])], discs=[(c[0], c[1], 3.0)])
    o = torch.zeros(1, dtype=F64)
    near = nearest_in_wedge(w, o, o, o, math.pi / 2)
    along = 10 * math.cos(math.radians(10))  # the edge ray (bearing -90 deg) passes 10 sin(10 deg) from the centre
    want = along - math.sqrt(9 - (10 * math.sin(math.radians(10))) ** 2)
    assert near.distance[0].tolist() == pytest.approx([want, 20.0])
    assert near.bearing[0].tolist() == pytest.approx([-math.pi / 2, 0.0])


def test_a_wall_crossed_between_two_steps_is_a_collision():
    # v dt = 0.1: the robot at x = 0 heading +x jumps to x = 0.1 over a wall at x = 0.05; neither pose touches it.
    text = "LINESTRING (0.05 -10, 0.05 10)"
    one = {"start_x": 0.0, "start_y": 0.0, "start_theta": 0.0, "goal_x": 30.0, "goal_y": 0.0,
           "obstacle_x": 0.0, "obstacle_y": -50.0, "obstacle_r": 1.0}  # fmt: skip
    s = Scenarios(**{k: torch.tensor([v], dtype=F64) for k, v in one.items()}, ids=["wall"], shapes=[text])
    w = s.obstacles()
    assert float(clearance(w, torch.tensor([0.1], dtype=F64), torch.zeros(1, dtype=F64))[0]) == pytest.approx(0.05)
    z = torch.zeros(1, dtype=F64)
    assert bool(chord_hits(w, z, z, z + 0.1, z)[0]) and not bool(chord_hits(w, z, z, z + 0.04, z)[0])
    res = simulate(s, steering=lambda st: torch.zeros_like(st.x), config=RobotConfig())
    assert int(res.outcome[0]) == Outcome.COLLISION and int(res.steps[0]) == 1
    free = Scenarios(**{k: torch.tensor([v], dtype=F64) for k, v in one.items()}, ids=["free"])
    assert int(simulate(free, steering=lambda st: torch.zeros_like(st.x)).outcome[0]) == Outcome.GOAL


def test_old_scenario_files_load_unchanged(tmp_path):
    for path in (TEST_PATH, CLUTTERED_TEST_PATH):
        s = load_scenarios(path)
        assert s.shapes is None and not s.needs_world
        save_scenarios(s, tmp_path / "again.csv")
        assert (tmp_path / "again.csv").read_text() == path.read_text()  # byte for byte: nothing new is written


def test_world_file_with_shapes_round_trips_and_bad_cells_are_named(tmp_path):
    head = "id,start_x,start_y,start_theta,goal_x,goal_y,obstacle_x,obstacle_y,obstacle_r,obstacles\n"
    box = "POLYGON ((40 -5, 60 -5, 60 5, 40 5, 40 -5))"
    rows = [f'a,0,0,0,100,0,50,30,3,"{box}"', 'b,0,0,0,100,0,,,,"MULTIPOLYGON (((40 -5, 60 -5, 50 5, 40 -5)))"',
            "c,0,0,0,100,0,50,2,10,"]  # fmt: skip
    (tmp_path / "w.csv").write_text(head + "\n".join(rows) + "\n")
    s = load_scenarios(tmp_path / "w.csv")
    assert s.shapes[0] == box and s.shapes[2] == "" and math.isnan(float(s.obstacle_r[1])) and s.needs_world
    w = s.obstacles()
    assert w.disc_mask.tolist() == [[True, False], [False, False], [True, False]]  # an empty slot: not .single
    assert w.segment_mask.sum(-1).tolist() == [4, 3, 0]
    save_scenarios(s, tmp_path / "again.csv")
    t = load_scenarios(tmp_path / "again.csv")
    assert t.shapes == s.shapes and torch.equal(t.obstacle_x.nan_to_num(), s.obstacle_x.nan_to_num())
    for bad, why in (("POLYGON ((1 2, 3", "not WKT"), ("POINT (1 2)", "POINT is not an obstacle shape"),
                     ("POLYGON ((-5 -5, 5 -5, 5 5, -5 5, -5 -5))", "start (0, 0) is inside")):  # fmt: skip
        (tmp_path / "bad.csv").write_text(head + f'x,0,0,0,100,0,50,30,3,"{bad}"\n')
        with pytest.raises(
            ScenarioFileError, match=rf"bad.csv, row 1 \(line 2\), column 'obstacles': .*{re.escape(why)}"
        ):
            load_scenarios(tmp_path / "bad.csv")
