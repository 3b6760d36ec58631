"""The scripted expert among any shapes: its heading by hand, against the disc expert, and closed-loop."""

from __future__ import annotations

import math

import pytest
import torch
from shapely.geometry import LineString

from neurofuzzy.world.expert import ScriptedExpert
from neurofuzzy.world.navigation import RobotConfig
from neurofuzzy.world.obstacles import Obstacles
from neurofuzzy.world.scene import Scene
from neurofuzzy.world.shape_expert import _PLANS, ShapeExpert, drive, expert_heading
from neurofuzzy.world.shape_geometry import world_from_shapes

F64 = torch.float64
#: A wall across the line from (0, 0) to (100, 0), its upper end nearer: the way round is over (50, 8).
WALL = [LineString([(50, -12), (50, 8)])]


def _t(*v: float) -> torch.Tensor:
    return torch.tensor(v, dtype=F64)


def test_heading_by_hand() -> None:
    ex = ShapeExpert()  # point robot, margin 2
    world = world_from_shapes([WALL] * 3)
    graph = ex.plan(torch.tensor([[100.0, 0.0]] * 3, dtype=F64), world)
    # Behind the wall: tangent to the circle of radius 2 round (50, 8), passing above it.
    # In sight of the goal (the line passes 6.9 from the wall's upper end): straight to it.
    # Inside the margin, 1 unit from the wall's middle (depth 1, beta = 0.5 rad): the wall's upward tangent
    # (the plan from the lifted point goes straight up x = 48) turned outwards (-x) by beta.
    th = ex.heading(_t(0.0, 0.0, 49.0), _t(0.0, 25.0, 0.0), _t(0.0, 0.0, 0.0), graph)
    want = _t(math.atan2(8, 50) + math.asin(2 / math.hypot(50, 8)), math.atan2(-25, 100), math.pi / 2 + 0.5)
    torch.testing.assert_close(th, want, rtol=0, atol=1e-6)
    # theta_rep of the first: theta_att = 0, so minus theta_des in degrees (positive = clockwise).
    rep = ex.label(_t(0.0), _t(0.0), _t(0.0), graph, torch.tensor([0]))
    torch.testing.assert_close(rep, -torch.rad2deg(want[:1]), rtol=0, atol=1e-4)


def test_matches_the_disc_expert_on_discs() -> None:
    discs = [[[40.0, 3.0, 6.0], [70.0, -8.0, 5.0], [55.0, 20.0, 4.0]]] * 5
    world = world_from_shapes([[]] * 5, discs)
    goal = torch.tensor([[100.0, 0.0]] * 5, dtype=F64)
    x, y, th = _t(0.0, 20.0, 30.0, 85.0, 50.0), _t(0.0, -15.0, 10.0, 0.0, -5.0), torch.zeros(5, dtype=F64)
    got = ShapeExpert().heading(x, y, th, ShapeExpert().plan(goal, world))
    obs = torch.tensor(discs, dtype=F64)
    scene = Scene(x, y, th, goal[:, 0], goal[:, 1], Obstacles.from_discs(obs))
    want = ScriptedExpert().scene_heading(scene)
    assert float((want.abs() > 0.05).sum()) >= 2  # some go round an obstacle
    torch.testing.assert_close(torch.cos(got), torch.cos(want), rtol=0, atol=1e-7)
    torch.testing.assert_close(torch.sin(got), torch.sin(want), rtol=0, atol=1e-7)


@pytest.mark.slow
def test_cached_heading_and_closed_loop_drive() -> None:
    room = [*WALL, LineString([(15, -30), (85, -30), (85, 30), (15, 30), (15, -30)])]
    world = world_from_shapes([room, room])
    goal = torch.tensor([[75.0, 0.0], [75.0, 0.0]], dtype=F64)
    start = torch.tensor([[25.0, 0.0, 0.5], [25.0, -20.0, 0.0]], dtype=F64)
    ex = ShapeExpert(RobotConfig(dt=0.25))  # coarser steps: a shorter test, the same law
    a = expert_heading(start[:, 0], start[:, 1], start[:, 2], goal, world, ex)
    plan = _PLANS["last"][1]
    b = expert_heading(start[:, 0], start[:, 1], start[:, 2], goal, world, ex)
    assert _PLANS["last"][1] is plan  # reused
    torch.testing.assert_close(a, b)
    out, poses = drive(ex, start, goal, world, record=True)
    assert bool(out.goal.all()) and not bool(out.collision.any())
    assert float(out.min_clearance.min()) > 1.0  # the margin (2) is kept up to the tracking error
    # The first goes over the wall's upper end, the second under its lower end (shorter from y = -20).
    at_wall = poses[:, :, 0].sub(50).abs().argmin(0)
    y_at = poses[at_wall, torch.arange(2), 1]
    assert float(y_at[0]) > 8 and float(y_at[1]) < -12
