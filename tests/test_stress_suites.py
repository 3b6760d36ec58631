"""Issue 19: the stress family of scenario suites (world/stress_suites.py) and the shipped stress-*.csv."""

import math

import pytest
import torch

from neurofuzzy.world.scenarios import SCENARIO_DIR, load_scenarios
from neurofuzzy.world.stress_suites import (
    STRESS_SIZE,
    STRESS_SUITES,
    STRESS_TRAIN_LARGE,
    StressParams,
    generate_stress,
    stress_kind,
)


def geometry(s):
    """Per scenario: start and goal surface distances, the heading's offset from the goal direction (deg), the
    centre's distance from the start-goal line and its position along it (fraction)."""
    sx, sy, gx, gy = s.start_x, s.start_y, s.goal_x, s.goal_y
    ox, oy, r = s.obstacle_x, s.obstacle_y, s.obstacle_r
    start_gap = torch.hypot(sx - ox, sy - oy) - r
    goal_gap = torch.hypot(gx - ox, gy - oy) - r
    direction = torch.atan2(gy - sy, gx - sx)
    offset = torch.rad2deg(torch.remainder(s.start_theta - direction + math.pi, 2 * math.pi) - math.pi)
    length = torch.hypot(gx - sx, gy - sy)
    ux, uy = (gx - sx) / length, (gy - sy) / length
    off_line = ((ox - sx) * uy - (oy - sy) * ux).abs()
    along = ((ox - sx) * ux + (oy - sy) * uy) / length
    return start_gap, goal_gap, offset, off_line, along


def common_bounds(suite, size=STRESS_SIZE):
    start_gap, goal_gap, offset, off_line, along = geometry(suite)
    assert len(suite) == size
    assert (suite.obstacle_r >= 3.0).all() and (suite.obstacle_r <= 20.0).all()
    assert suite.obstacle_r.max() > 18  # the range is used, up to 20
    assert (start_gap >= 5.0 - 1e-9).all() and (goal_gap >= 5.0 - 1e-9).all()
    assert start_gap.min() < 6.0 and goal_gap.min() < 6.0  # down to 5 units from the surface
    assert (offset.abs() <= 90.0 + 1e-9).all() and offset.abs().max() > 85
    on_line = off_line < 1e-6 * (1 + suite.obstacle_r)
    behind = on_line & (goal_gap <= StressParams().behind_distance[1] + 1e-9) & (along > 0) & (along < 1)
    return on_line, behind


def test_generated_stress_scenarios_keep_their_bounds_kind_by_kind():
    suite = generate_stress(300, 5)
    on_line, behind = common_bounds(suite)
    kinds = [stress_kind(i) for i in range(len(suite))]
    for kind in ("on_line", "behind"):
        assert on_line[torch.tensor([k == kind for k in kinds])].all()  # exactly on the line
    assert behind[torch.tensor([k == "behind" for k in kinds])].all()  # the goal just behind the far surface
    start_gap, *_, along = geometry(suite)
    close = torch.tensor([k == "close" for k in kinds])
    length = torch.hypot(suite.goal_x - suite.start_x, suite.goal_y - suite.start_y)
    near = along * length - suite.obstacle_r  # the start's distance to the disc, measured along the line
    assert (near[close] >= 5.0 - 1e-9).all() and (near[close] <= 15.0 + 1e-9).all()


@pytest.mark.parametrize("name", list(STRESS_SUITES))
def test_shipped_stress_suites_keep_the_bounds(name):
    """The shipped suites dropped the few draws the expert cannot drive, so kinds are found by geometry."""
    on_line, behind = common_bounds(load_scenarios(SCENARIO_DIR / f"{name}.csv"))
    assert on_line.sum() >= 190 and behind.sum() >= 90  # two thirds on the line, one third goal behind


def test_the_large_training_suite_continues_the_training_suite_and_keeps_the_bounds():
    name, _, size = STRESS_TRAIN_LARGE
    large, train = (load_scenarios(SCENARIO_DIR / f"{n}.csv") for n in (name, "stress-train"))
    on_line, behind = common_bounds(large, size)
    assert on_line.sum() >= 190 * 5 and behind.sum() >= 90 * 5
    head = large.select(range(len(train)))
    assert head.ids == train.ids and torch.equal(head.obstacle_r, train.obstacle_r)  # the same first draws


def test_every_start_leaves_room_to_turn_away():
    """From every start pose a full-lock circle on one side clears the disc by the escape margin."""
    s, p = generate_stress(150, 9), StressParams()
    rt = p.turn_radius
    ok = torch.zeros(len(s), dtype=torch.bool)
    for side in (1.0, -1.0):
        cx = s.start_x - side * rt * torch.sin(s.start_theta)
        cy = s.start_y + side * rt * torch.cos(s.start_theta)
        ok |= torch.hypot(cx - s.obstacle_x, cy - s.obstacle_y) - rt - s.obstacle_r >= p.escape_margin - 1e-9
    assert ok.all()


def test_the_generator_is_seeded():
    a, b, c = generate_stress(30, 1), generate_stress(30, 1), generate_stress(30, 2)
    assert torch.equal(a.obstacle_r, b.obstacle_r) and not torch.equal(a.obstacle_r, c.obstacle_r)
    with pytest.raises(ValueError, match="n must be >= 1"):
        generate_stress(0, 1)


def test_the_three_shipped_suites_differ():
    suites = [load_scenarios(SCENARIO_DIR / f"{n}.csv") for n in STRESS_SUITES]
    assert all(s.ids[0].startswith(n) for s, n in zip(suites, STRESS_SUITES, strict=True))
    assert not torch.equal(suites[0].start_x, suites[1].start_x)
    assert not torch.equal(suites[1].start_x, suites[2].start_x)
