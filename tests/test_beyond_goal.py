"""``RobotConfig.beyond_goal``: whether an obstacle seen farther than the target repels (the paper's law) or not."""

import math
from dataclasses import replace

import torch

from neurofuzzy.world.evaluation import run_controller
from neurofuzzy.world.navigation import DEFAULT_CONFIG, command_scene, repelling
from neurofuzzy.world.obstacles import Obstacles
from neurofuzzy.world.scenarios import load_scenarios
from neurofuzzy.world.simulator import Outcome

IGNORE = replace(DEFAULT_CONFIG, beyond_goal="ignore")
REPEL = replace(DEFAULT_CONFIG, beyond_goal="repel")  # the paper's law


def turn_60(inputs: torch.Tensor) -> torch.Tensor:
    """A repulsive controller that always answers +60 degrees, ``(B, 2) -> (B, 1)``."""
    return torch.full((inputs.shape[0], 1), 60.0, dtype=inputs.dtype)


def scene(goal_x: float):
    from neurofuzzy.world.scene import Scene

    one = torch.zeros(1, dtype=torch.float64)
    disc = Obstacles.disc(one + 12.0, one, one + 2.0)  # surface 10 units straight ahead
    return Scene(one, one.clone(), one.clone(), one + goal_x, one.clone(), disc)


def test_an_obstacle_beyond_the_goal_repels_only_under_the_papers_law():
    near_goal = scene(5.0)  # the goal 5 ahead, the obstacle's surface 10
    repel = command_scene(turn_60, near_goal, REPEL)
    ignore = command_scene(turn_60, near_goal, IGNORE)
    assert bool(repel.seen) and bool(ignore.seen)  # perception is the same: only the law differs
    assert float(repel.theta_rep) == 60.0 and float(repel.phi) != 0.0
    assert float(ignore.theta_rep) == 0.0 and float(ignore.phi) == 0.0  # straight at the goal
    far_goal = scene(20.0)  # the goal behind the obstacle: it repels either way
    assert float(command_scene(turn_60, far_goal, IGNORE).theta_rep) == 60.0


def test_repelling_compares_d_obs_with_the_goal_distance():
    seen = torch.tensor([True, True, True, False])
    d_obs = torch.tensor([4.0, 5.0, 6.0, 1.0], dtype=torch.float64)
    zero = torch.zeros(4, dtype=torch.float64)
    d_goal = torch.hypot(zero + 3.0, zero + 4.0)  # 5 units away
    assert repelling(seen, d_obs, d_goal, IGNORE).tolist() == [True, True, False, False]
    assert repelling(seen, d_obs, d_goal, REPEL).tolist() == seen.tolist()
    assert DEFAULT_CONFIG.beyond_goal == "ignore"


def test_a_wall_behind_the_goal_no_longer_turns_the_car_away_from_it(tmp_path):
    # the goal 30 ahead, a wall 7 behind it, in view from the start; the car's body, the range sensor
    csv = tmp_path / "wall.csv"
    csv.write_text("id,start_x,start_y,start_theta,goal_x,goal_y,obstacle_x,obstacle_y,obstacle_r,obstacles\n"
                   'w,0,0,0,30,0,,,,"LINESTRING (37 -20, 37 20)"\n')  # fmt: skip
    suite = load_scenarios(csv)
    car = replace(DEFAULT_CONFIG, length=2.6, width=1.2, rear_overhang=0.3, perception="scan", max_steps=400)
    repel = run_controller(turn_60, suite, replace(car, beyond_goal="repel"))
    ignore = run_controller(turn_60, suite, replace(car, beyond_goal="ignore"))
    assert int(ignore.outcome[0]) == Outcome.GOAL
    assert math.isclose(float(ignore.path_length[0]), 29.0, abs_tol=0.2)  # straight: 30 less the 1-unit tolerance
    assert int(repel.outcome[0]) != Outcome.GOAL


def test_a_run_saved_before_the_option_resumes_under_the_papers_law():
    from neurofuzzy.learn.config import RunConfig
    from neurofuzzy.settings import from_dict, to_dict

    saved = to_dict(RunConfig())
    del saved["robot"]["beyond_goal"]  # a config.json written before the option existed
    assert from_dict(RunConfig, saved).robot.beyond_goal == "repel"
    assert RunConfig().robot.beyond_goal == "ignore"
