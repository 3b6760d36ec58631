"""A car's body (neurofuzzy.world.body): rectangle clearance by hand and against shapely, swept collision
(a wall crossed between two steps), and the simulator with a body."""

import math
from dataclasses import replace

import pytest
import shapely
import torch
from shapely.affinity import rotate, translate
from shapely.geometry import LineString, Point, box

from neurofuzzy.settings import ConfigError
from neurofuzzy.world.body import body_clearance, swept_body_hits
from neurofuzzy.world.navigation import RobotConfig
from neurofuzzy.world.obstacles import Obstacles, segments_from_padded
from neurofuzzy.world.scenarios import Scenarios
from neurofuzzy.world.shapes import shapes_tensor, to_wkt
from neurofuzzy.world.simulator import Outcome, simulate

F64 = torch.float64
CAR = RobotConfig(length=2.6, width=1.2, rear_overhang=0.3)


def world(discs, wkt=None, rows=1):
    w = Obstacles.from_discs(torch.tensor([discs] * rows, dtype=F64).reshape(rows, -1, 3))
    if wkt is None:
        return w
    seg, pid = shapes_tensor([wkt] * rows)
    return w.with_segments(*segments_from_padded(seg, pid))


def t(*v):
    return torch.tensor(v, dtype=F64)


def test_rectangle_clearance_by_hand():
    # The body at the origin heading +x spans x in [-0.3, 2.3], y in [-0.6, 0.6].
    z = t(0.0)
    assert float(body_clearance(world([[3.3, 0.0, 0.5]]), z, z, z, CAR)[0]) == pytest.approx(0.5)
    assert float(body_clearance(world([[2.6, 1.0, 0.1]]), z, z, z, CAR)[0]) == pytest.approx(0.4)  # at a corner
    assert float(body_clearance(world([[-1.3, 0.0, 0.5]]), z, z, z, CAR)[0]) == pytest.approx(0.5)  # behind
    no_disc = [[0.0, 0.0, 0.0]]
    w = world(no_disc, "LINESTRING (-5 1, 5 1)")
    w = w._replace(disc_mask=torch.zeros(1, 1, dtype=torch.bool))
    assert float(body_clearance(w, z, z, z, CAR)[0]) == pytest.approx(0.4)
    across = world(no_disc, "LINESTRING (1 -2, 1 2)")._replace(disc_mask=torch.zeros(1, 1, dtype=torch.bool))
    assert float(body_clearance(across, z, z, z, CAR)[0]) == pytest.approx(-1.3)  # pushed out along x by 1.3
    up = t(math.pi / 2)  # heading +y: the body spans x in [-0.6, 0.6], y in [-0.3, 2.3]
    assert float(body_clearance(world([[0.0, 3.3, 0.5]]), z, z, up, CAR)[0]) == pytest.approx(0.5)
    assert float(body_clearance(world([[1.1, 1.0, 0.5]]), z, z, up, CAR)[0]) == pytest.approx(0.0, abs=1e-12)


def test_rectangle_clearance_matches_shapely():
    g = torch.Generator().manual_seed(5)
    n = 300
    x, y = 10 * torch.rand(n, generator=g, dtype=F64), 10 * torch.rand(n, generator=g, dtype=F64)
    th = 2 * math.pi * torch.rand(n, generator=g, dtype=F64)
    walls = shapely.GeometryCollection([LineString([(2, 3), (8, 5)]), LineString([(1, 9), (4, 9), (4, 12)])])
    w = world([[6.0, 8.0, 1.5]], to_wkt(walls), rows=n)
    got = body_clearance(w, x, y, th, CAR)
    for i in range(n):
        b = box(-0.3, -0.6, 2.3, 0.6)
        b = translate(rotate(b, float(th[i]), origin=(0, 0), use_radians=True), float(x[i]), float(y[i]))
        want = min(b.distance(Point(6, 8)) - 1.5, b.distance(walls))
        if want > 0:
            assert float(got[i]) == pytest.approx(want, abs=1e-9)
        else:
            assert float(got[i]) <= 1e-12  # overlapping: a penetration depth, <= 0
    assert int((got < 0).sum()) > 10 and int((got > 0).sum()) > 100


def test_a_wall_crossed_between_two_steps_hits_the_body():
    # A step of 3 units (longer than the 2.6-unit body) jumps over a thin wall at x = 2.5 and a small disc:
    # neither pose overlaps them, the swept body does.
    cfg = replace(CAR, speed=30.0, goal_tolerance=6.0)  # a step may be at most half the goal tolerance
    z = t(0.0)
    wall = world([[0.0, 0.0, 0.0]], "LINESTRING (2.5 -10, 2.5 10)")._replace(
        disc_mask=torch.zeros(1, 1, dtype=torch.bool)
    )
    for w in (wall, world([[2.5, 0.3, 0.1]])):
        assert float(body_clearance(w, z, z, z, cfg)[0]) > 0 and float(body_clearance(w, t(3.0), z, z, cfg)[0]) > 0
        assert bool(swept_body_hits(w, (z, z), t(3.0), z, z, cfg)[0])
        assert not bool(swept_body_hits(w, (z, t(11.0)), t(3.0), t(11.0), z, cfg)[0])  # past the wall end
    one = {"start_x": 0.0, "start_y": 0.0, "start_theta": 0.0, "goal_x": 60.0, "goal_y": 0.0,
           "obstacle_x": 0.0, "obstacle_y": -50.0, "obstacle_r": 1.0}  # fmt: skip
    s = Scenarios(**{k: t(v) for k, v in one.items()}, ids=["wall"], shapes=["LINESTRING (2.5 -10, 2.5 10)"])
    res = simulate(s, steering=lambda st: torch.zeros_like(st.x), config=cfg)
    assert int(res.outcome[0]) == Outcome.COLLISION and int(res.steps[0]) == 1


def test_the_body_collides_where_the_point_passes():
    # Driving straight along y = 0 past a disc whose surface is 0.4 from the line: the point passes, the
    # 1.2-wide body (0.6 to each side) does not.
    one = {"start_x": 0.0, "start_y": 0.0, "start_theta": 0.0, "goal_x": 40.0, "goal_y": 0.0,
           "obstacle_x": 20.0, "obstacle_y": 0.9, "obstacle_r": 0.5}  # fmt: skip
    s = Scenarios(**{k: t(v) for k, v in one.items()}, ids=["side"])
    straight = lambda st: torch.zeros_like(st.x)  # noqa: E731
    point = simulate(s, steering=straight, config=RobotConfig())
    car = simulate(s, steering=straight, config=CAR)
    assert int(point.outcome[0]) == Outcome.GOAL and float(point.min_clearance[0]) == pytest.approx(0.4, abs=1e-9)
    assert int(car.outcome[0]) == Outcome.COLLISION
    # The front corner (2.3 ahead, 0.6 left) meets the disc first: the reference point is then short of x = 20.
    assert 17.2 < int(car.steps[0]) * 0.1 < 17.5  # contact at x + 2.3 = 20 - sqrt(0.5^2 - 0.3^2)


def test_a_body_needs_a_width_and_less_overhang_than_length():
    with pytest.raises(ConfigError, match="width"):
        RobotConfig(length=2.0)
    with pytest.raises(ConfigError, match="rear-overhang"):
        RobotConfig(length=2.0, width=1.0, rear_overhang=2.0)
