import math

import pytest
import torch

from neurofuzzy.world.evaluation import format_table
from neurofuzzy.world.metrics import METRIC_KEYS, optimal_lengths, suite_metrics
from neurofuzzy.world.navigation import RobotConfig
from neurofuzzy.world.scenarios import COLUMNS, Scenarios
from neurofuzzy.world.simulator import Outcome, SimulationResult, simulate

F64 = torch.float64


def _suite() -> Scenarios:
    # 0: obstacle far off the line -> L_opt = 100; 1: radius 5 centred on the line of a 20-unit trip;
    # 2: like 0; 3: like 0.
    rows = [
        (0, 0, 0, 100, 0, 50, 40, 5),
        (-10, 0, 0, 10, 0, 0, 0, 5),
        (0, 0, 0, 100, 0, 50, 40, 5),
        (0, 0, 0, 100, 0, 50, 40, 5),
    ]
    cols = list(zip(*rows, strict=True))
    names = ("start_x", "start_y", "start_theta", "goal_x", "goal_y", "obstacle_x", "obstacle_y", "obstacle_r")
    return Scenarios(**{n: torch.tensor(c, dtype=F64) for n, c in zip(names, cols, strict=True)}, ids=list("abcd"))


def test_optimal_lengths_by_hand():
    l_opt = optimal_lengths(_suite())
    assert l_opt.tolist() == pytest.approx([100.0, 2 * math.sqrt(75) + 5 * math.pi / 3, 100.0, 100.0])
    # a footprint inflates the obstacle: radius 6 for the second case
    inflated = optimal_lengths(_suite(), RobotConfig(robot_radius=1.0))
    assert inflated[1].item() == pytest.approx(2 * math.sqrt(64) + 6 * (math.pi - 2 * math.acos(0.6)))


def test_suite_metrics_by_hand():
    s = _suite()
    l1 = 2 * math.sqrt(75) + 5 * math.pi / 3
    result = SimulationResult(
        outcome=torch.tensor([Outcome.GOAL, Outcome.GOAL, Outcome.COLLISION, Outcome.TIMEOUT], dtype=torch.int8),
        steps=torch.tensor([1200, 300, 400, 3000]),
        path_length=torch.tensor([120.0, 30.0, 40.0, 300.0], dtype=F64),
        min_clearance=torch.tensor([2.0, 1.0, -0.1, 7.1], dtype=F64),
        steering_effort=torch.tensor([1.0, 2.0, 3.0, 6.0], dtype=F64),
    )
    m = suite_metrics(result, s)
    assert tuple(m) == METRIC_KEYS
    assert m["n"] == 4
    assert (m["success_rate"], m["collision_rate"], m["timeout_rate"]) == (0.5, 0.25, 0.25)
    assert m["mean_path_ratio"] == pytest.approx((120 / 100 + 30 / l1) / 2)
    assert m["spl"] == pytest.approx((100 / 120 + l1 / 30) / 4)
    assert m["min_clearance"] == pytest.approx(-0.1)
    assert m["mean_clearance"] == pytest.approx(10.0 / 4)
    assert m["steering_effort"] == pytest.approx(3.0)


def test_no_success_gives_no_path_ratio():
    s = _suite().select([0])
    result = SimulationResult(
        torch.tensor([Outcome.COLLISION], dtype=torch.int8),
        torch.tensor([5]),
        torch.tensor([0.5], dtype=F64),
        torch.tensor([-0.01], dtype=F64),
        torch.tensor([0.0], dtype=F64),
    )
    m = suite_metrics(result, s)
    assert m["mean_path_ratio"] is None and m["spl"] == 0.0 and m["success_rate"] == 0.0


def test_a_start_on_the_goal_scores_spl_one_not_nan():
    row = [5.0, 5.0, 0.0, 5.0, 5.0, 50.0, 2.0, 10.0]
    suite = Scenarios(**{c: torch.tensor([v], dtype=torch.float64) for c, v in zip(COLUMNS, row, strict=True)},
                      ids=["here"])  # fmt: skip
    result = simulate(suite, lambda x: torch.zeros(x.shape[0], 1, dtype=x.dtype))
    assert int(result.steps[0]) == 0 and float(result.path_length[0]) == 0.0
    m = suite_metrics(result, suite)
    assert m["spl"] == 1.0 and m["mean_path_ratio"] == 1.0 and m["success_rate"] == 1.0
    assert "nan" not in format_table([{"controller": "c", **m}])

