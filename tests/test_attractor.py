"""``RobotConfig.attractor``: the law attracted to the goal (the paper's) or to a lookahead point on the plan."""

import math
from dataclasses import replace

import numpy as np
import pytest
import shapely
import torch

from neurofuzzy.world.attractor import SPACING, PlanAttractor
from neurofuzzy.world.evaluation import run_controller
from neurofuzzy.world.navigation import DEFAULT_CONFIG
from neurofuzzy.world.scenarios import load_scenarios
from neurofuzzy.world.shape_geometry import world_from_obstacles
from neurofuzzy.world.simulator import Outcome
from neurofuzzy.world.visibility_graph import VisibilityGraph

# A wall across x = 10 with a door between y = 5 and y = 17; the robot at the origin, the goal at (20, 0) behind
# the wall, so the goal's bearing (0) points through the wall and the way is through the door.
WALLS = "GEOMETRYCOLLECTION (LINESTRING (10 -40, 10 5), LINESTRING (10 17, 10 40))"
HEADER = "id,start_x,start_y,start_theta,goal_x,goal_y,obstacle_x,obstacle_y,obstacle_r,obstacles\n"
PLAN = replace(DEFAULT_CONFIG, attractor="plan", plan_margin=2.0, plan_lookahead=6.0, max_steps=600)


def _door(tmp_path, goal=(20, 0)):
    csv = tmp_path / "door.csv"
    csv.write_text(HEADER + f'd,0,0,0,{goal[0]},{goal[1]},,,,"{WALLS}"\n')
    return load_scenarios(csv)


def _straight(inputs: torch.Tensor) -> torch.Tensor:
    """A repulsive controller that never turns, ``(B, 2) -> (B, 1)``: the attraction alone steers."""
    return torch.zeros(inputs.shape[0], 1, dtype=inputs.dtype)


def test_the_lookahead_point_is_on_the_way_through_the_door_not_behind_the_wall(tmp_path):
    suite = _door(tmp_path)
    att = PlanAttractor(suite, PLAN)
    tx, ty = att.target(suite.start_x, suite.start_y)
    carrot = np.array([float(tx[0]), float(ty[0])])
    # Lookahead 6 units along the first leg (straight from the start: the corner is 11 units away).
    assert math.isclose(float(np.hypot(*carrot)), 6.0, abs_tol=SPACING)
    # The ray from the start through the carrot meets the wall's line inside the door, kept delta from its edge
    # (delta = plan margin 2, the point robot): the first leg is tangent to the circle of radius 2 round (10, 5).
    y_at_wall = 10.0 * carrot[1] / carrot[0]
    assert 5.0 < y_at_wall < 17.0
    leg = shapely.LineString([(0, 0), (10 * 1.5, 1.5 * y_at_wall)])
    assert math.isclose(leg.distance(shapely.Point(10, 5)), 2.0, abs_tol=1e-3)
    # The goal's own bearing points through the wall.
    assert shapely.LineString([(0, 0), (20, 0)]).intersects(shapely.LineString([(10, -40), (10, 5)]))


def test_the_traced_path_keeps_the_margin_and_is_as_long_as_the_plan(tmp_path):
    suite = _door(tmp_path, goal=(22, -6))
    world = world_from_obstacles(suite.obstacles())
    goal = torch.stack([suite.goal_x, suite.goal_y], dim=-1)
    graph = VisibilityGraph(goal, world, 2.5)
    start = torch.stack([suite.start_x, suite.start_y], dim=-1)
    (path,) = graph.paths(start, spacing=SPACING)
    assert np.allclose(path[0], [0, 0]) and np.allclose(path[-1], [22, -6])
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
    assert steps.max() <= SPACING + 1e-9
    line = shapely.LineString(path)
    # every path point keeps 2.5 from the walls (shapely, independent of the planner's geometry)
    walls = shapely.from_wkt(WALLS)
    assert min(walls.distance(shapely.Point(p)) for p in path) >= 2.5 - 1e-6
    # the chords of the sampled arcs are shorter than the arcs: the Dijkstra length is a slightly longer bound
    length = float(graph.plan(start).length[0])
    assert line.length <= length + 1e-9 and line.length > length - 0.01
    # through the door, round its lower edge: longer than the two straight legs via the corner (10, 5) itself
    assert line.length > math.hypot(10, 5) + math.hypot(12, 11)
    crossing = line.intersection(shapely.LineString([(10, -40), (10, 40)]))
    assert 5 + 2.5 - 0.01 <= crossing.y <= 17 - 2.5  # a sampled arc's chords cut in by < 0.01


def test_with_the_plan_a_robot_that_never_turns_passes_the_door(tmp_path):
    suite = _door(tmp_path)
    goal_law = run_controller(_straight, suite, replace(PLAN, attractor="goal"))
    plan_law = run_controller(_straight, suite, PLAN)
    assert int(goal_law.outcome[0]) == Outcome.COLLISION  # straight into the wall
    assert int(plan_law.outcome[0]) == Outcome.GOAL
    # pure pursuit cuts the corner (the carrot is 6 ahead round the door's edge) but not into the wall
    assert 0.0 < float(plan_law.min_clearance[0]) < 2.0


def test_a_robot_pushed_off_its_path_is_planned_again(tmp_path):
    suite = _door(tmp_path)
    att = PlanAttractor(suite, PLAN)
    x, y = suite.start_x + 0.0, suite.start_y - 8.0  # 8 units off the path (more than plan_replan_distance)
    tx, ty = att.target(x, y)
    assert int(att.replans[0]) == 1
    assert math.isclose(math.hypot(float(tx[0] - x[0]), float(ty[0] - y[0])), 6.0, abs_tol=SPACING)


def test_plans_on_disc_worlds_round_the_tangent_graph():
    from neurofuzzy.world.scenarios import SCENARIO_DIR

    suite = load_scenarios(SCENARIO_DIR / "test.csv").select(slice(0, 8))
    goal_res = run_controller(_straight, suite, replace(DEFAULT_CONFIG, attractor="goal"))
    plan_res = run_controller(_straight, suite, replace(DEFAULT_CONFIG, attractor="plan"))
    # never turning: straight at the goal hits the disc in the way; round the plan, every run arrives
    assert (plan_res.outcome == Outcome.GOAL).all()
    assert (goal_res.outcome == Outcome.COLLISION).any()


def test_default_is_the_goal_and_a_saved_configuration_without_it_reads_goal():
    from neurofuzzy.learn.config import RunConfig
    from neurofuzzy.settings import from_dict, to_dict

    assert DEFAULT_CONFIG.attractor == "goal"
    saved = to_dict(RunConfig())
    for name in ("attractor", "plan_margin", "plan_lookahead", "plan_replan_distance", "plan_every"):
        del saved["robot"][name]  # a config.json written before the option existed
    assert from_dict(RunConfig, saved).robot == RunConfig().robot


def test_the_command_line_takes_the_attractor_and_refuses_plan_settings_without_it(capsys):
    import argparse

    from neurofuzzy.evaluate import EvaluateConfig
    from neurofuzzy.settings import add_arguments, given_settings, replace_settings, unused_settings

    ap = argparse.ArgumentParser()
    by_dest = add_arguments(ap, EvaluateConfig)
    a = ap.parse_args(["--attractor", "plan", "--plan-margin", "3", "--plan-lookahead", "8"])
    given = given_settings(a, by_dest)
    cfg = replace_settings(EvaluateConfig(), given)
    assert (cfg.robot.attractor, cfg.robot.plan_margin, cfg.robot.plan_lookahead) == ("plan", 3.0, 8.0)
    assert not unused_settings(cfg, set(given))
    lone = given_settings(ap.parse_args(["--plan-margin", "3"]), by_dest)
    unused = unused_settings(replace_settings(EvaluateConfig(), lone), set(lone))
    assert [s.flag for s, _ in unused] == ["--plan-margin"]
    with pytest.raises(SystemExit):
        ap.parse_args(["--attractor", "door"])


def test_aggregation_labels_are_the_experts_heading_relative_to_the_plans_target(tmp_path):
    from neurofuzzy.world.expert import ScriptedExpert, label_trajectory

    suite = _door(tmp_path)
    run = run_controller(_straight, suite, PLAN, record=True)
    tr = run.trajectory
    assert tr.target_x is not None and run_controller(_straight, suite, replace(PLAN, attractor="goal"),
                                                      record=True).trajectory.target_x is None  # fmt: skip
    expert = ScriptedExpert(PLAN)
    plan_labels = label_trajectory(expert, tr, suite, stride=5)
    goal_labels = label_trajectory(expert, tr._replace(target_x=None, target_y=None), suite, stride=5)
    assert len(plan_labels.targets) > 10
    # theta_or = att_goal - rep_goal = att_target - rep_target (deg), so the labels differ by the bearings' angle
    s, k = plan_labels.scenario, plan_labels.step
    att_t = torch.atan2(tr.target_y[k, s] - tr.y[k, s], tr.target_x[k, s] - tr.x[k, s])
    att_g = torch.atan2(suite.goal_y[s] - tr.y[k, s], suite.goal_x[s] - tr.x[k, s])
    diff = plan_labels.targets[:, 0] - goal_labels.targets[:, 0] - torch.rad2deg(att_t - att_g)
    assert torch.allclose(torch.remainder(diff + 180, 360) - 180, torch.zeros_like(diff), atol=1e-6)
