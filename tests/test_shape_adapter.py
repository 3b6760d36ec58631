"""The expert among shapes through the simulator's own types, on a shipped rooms world."""

from __future__ import annotations

import pytest
import torch

from neurofuzzy.world.navigation import RobotConfig
from neurofuzzy.world.obstacles import Obstacles
from neurofuzzy.world.rooms import load_rooms
from neurofuzzy.world.scenarios import SCENARIO_DIR, load_scenarios
from neurofuzzy.world.scene import Scene
from neurofuzzy.world.shape_adapter import shape_labels, shape_optimal_lengths, shape_steering
from neurofuzzy.world.shape_expert import ShapeExpert
from neurofuzzy.world.simulator import Outcome, simulate
from neurofuzzy.world.visibility_graph import shortest_path_lengths


def test_simulator_drives_the_shape_expert() -> None:
    path = SCENARIO_DIR / "rooms-test.csv"
    s = load_scenarios(path).select([0, 1])
    expert = ShapeExpert(RobotConfig(dt=0.5, max_steps=600))
    res = simulate(s, steering=shape_steering(expert), config=expert.config, record=True)
    assert bool((res.outcome == Outcome.GOAL).all())
    rooms, world = load_rooms(path)
    start = torch.tensor([r.start[:2] for r in rooms[:2]], dtype=torch.float64)
    goal = torch.tensor([r.goal for r in rooms[:2]], dtype=torch.float64)
    want = shortest_path_lengths(start, goal, world.select(torch.tensor([0, 1])))
    torch.testing.assert_close(shape_optimal_lengths(s), want, rtol=1e-6, atol=0)  # same world both ways
    assert bool((res.path_length >= want - 1.0).all())  # nobody beats L_opt (up to the goal tolerance)
    tr = res.trajectory
    rows = torch.tensor([0, 1])
    rep = shape_labels(expert, s, tr.x[3, rows], tr.y[3, rows], tr.theta[3, rows], rows)
    assert rep.shape == (2,) and bool(torch.isfinite(rep).all())


def _mixed_suite():
    from neurofuzzy.world.scenarios import load_suites

    s = load_suites([SCENARIO_DIR / "train.csv", SCENARIO_DIR / "rooms-test.csv"])
    n_disc = len(load_scenarios(SCENARIO_DIR / "train.csv"))
    return s.select([0, n_disc, n_disc + 1]), n_disc


def test_body_radius_covers_the_car_round_its_rear_axle() -> None:
    from neurofuzzy.world.rooms import BODY_RADIUS
    from neurofuzzy.world.shape_adapter import body_radius

    assert body_radius(RobotConfig()) == 0.0
    assert body_radius(RobotConfig(robot_radius=0.5)) == 0.5
    car = RobotConfig(length=2.6, width=1.2, rear_overhang=0.3)
    assert abs(body_radius(car) - BODY_RADIUS) < 1e-12  # farthest corner (2.3, 0.6) by hand
    assert abs(body_radius(RobotConfig(length=2.0, width=1.0, rear_overhang=1.5)) - (1.5**2 + 0.25) ** 0.5) < 1e-12


def test_scripted_expert_labels_walls_with_the_visibility_graph() -> None:
    """Aggregation's labels: the disc scenario keeps the disc expert's label, the rooms scenarios get the
    visibility-graph expert's, planned round the car's covering disc (2.38 + margin 2)."""
    from neurofuzzy.world.expert import ScriptedExpert, label_trajectory
    from neurofuzzy.world.rooms import BODY_RADIUS
    from neurofuzzy.world.simulator import Trajectory

    s, _ = _mixed_suite()
    car = RobotConfig(length=2.6, width=1.2, rear_overhang=0.3)
    expert = ScriptedExpert(car)
    g = torch.Generator().manual_seed(0)
    T = 6  # made-up visited poses near each start (any state can be labelled)
    x = s.start_x + torch.randn(T, 3, generator=g, dtype=torch.float64)
    y = s.start_y + torch.randn(T, 3, generator=g, dtype=torch.float64)
    theta = s.start_theta + 0.3 * torch.randn(T, 3, generator=g, dtype=torch.float64)
    ones = torch.ones(T, 3, dtype=torch.bool)
    zeros = torch.zeros(T, 3, dtype=torch.float64)
    running = torch.zeros(T, 3, dtype=torch.int8)
    tr = Trajectory(torch.zeros(T, dtype=torch.float64), x, y, theta, zeros, zeros, zeros, zeros, ones, ones, running)
    lab = label_trajectory(expert, tr, s)
    step, sc = lab.step, lab.scenario
    disc = sc == 0
    want_disc = expert.scene_label(
        Scene(
            x[step, sc],
            y[step, sc],
            theta[step, sc],
            s.goal_x[sc],
            s.goal_y[sc],
            Obstacles.disc(s.obstacle_x[sc], s.obstacle_y[sc], s.obstacle_r[sc]),
        )
    )
    torch.testing.assert_close(lab.targets[disc, 0], want_disc[disc], rtol=0, atol=1e-9)
    shape = ShapeExpert(car, body_radius=BODY_RADIUS)
    rooms = s.select([1, 2])
    want = shape_labels(shape, rooms, x[step, sc], y[step, sc], theta[step, sc], (sc - 1).clamp_min(0))
    torch.testing.assert_close(lab.targets[~disc, 0], want[~disc], rtol=0, atol=1e-9)
    assert float(shape.inflation) == BODY_RADIUS + 2.0
    # the point robot's plan keeps only the margin: somewhere the labels differ
    point = label_trajectory(ScriptedExpert(RobotConfig()), tr, s)
    assert bool(((point.targets - lab.targets).abs() > 1e-3).any())


@pytest.mark.slow
def test_scripted_expert_drives_rooms_and_discs_together() -> None:
    """The scripted expert as the simulator's policy (evaluate.py's expert row, aggregation's labels) on one
    disc scenario and one rooms world in one batch: both reach the goal; the rooms world as the shape expert."""
    from neurofuzzy.world.expert import ScriptedExpert
    from neurofuzzy.world.metrics import optimal_lengths

    s, _ = _mixed_suite()
    s = s.select([0, 1])
    cfg = RobotConfig(dt=0.5, max_steps=600)
    res = simulate(s, steering=ScriptedExpert(cfg).steering, config=cfg)
    assert res.outcome.tolist() == [Outcome.GOAL, Outcome.GOAL]
    alone = simulate(s.select([1]), steering=shape_steering(ShapeExpert(cfg)), config=cfg)
    assert int(alone.steps[0]) == int(res.steps[1])
    # L_opt: the disc scenario keeps the tangent formula; the rooms world is the visibility graph's
    l_opt = optimal_lengths(s)
    torch.testing.assert_close(l_opt[:1], optimal_lengths(s.select([0])), rtol=0, atol=1e-12)
    torch.testing.assert_close(l_opt[1:], shape_optimal_lengths(s.select([1])), rtol=1e-9, atol=0)
    straight = torch.hypot(s.goal_x - s.start_x, s.goal_y - s.start_y)
    assert float(l_opt[1]) > float(straight[1]) + 1.0  # the walls lengthen it (the disc-only L_opt would not)
