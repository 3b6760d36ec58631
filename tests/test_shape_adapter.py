"""The expert among shapes through the simulator's own types, on a shipped rooms world."""

from __future__ import annotations

import torch

from neurofuzzy.world.navigation import RobotConfig
from neurofuzzy.world.rooms import load_rooms
from neurofuzzy.world.scenarios import SCENARIO_DIR, load_scenarios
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
