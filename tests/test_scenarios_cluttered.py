"""Scenario files with several obstacles (neurofuzzy.world.scenarios): round trips, errors, suites."""

import math

import pytest
import torch

from neurofuzzy.world.scenarios import (
    CLUTTERED_TEST_PATH,
    CLUTTERED_TRAIN_PATH,
    CLUTTERED_VALIDATION_PATH,
    COLUMNS,
    TEST_PATH,
    ScenarioFileError,
    Scenarios,
    generate_cluttered,
    load_scenarios,
    load_suites,
    save_scenarios,
)
from neurofuzzy.world.tangent_graph import _segment_blocked
from tests.support import SCENARIO_HEADER as HEADER
from tests.support import write_text

GROUP = ",obstacle2_x,obstacle2_y,obstacle2_r"


def _six_obstacles() -> Scenarios:
    extra = torch.tensor([[[30.0 + 12 * k, 20.0, 2.0 + k] for k in range(5)]], dtype=torch.float64)  # (1, 5, 3)
    one = [0.0, 0.0, 0.1, 100.0, 0.0, 50.0, 3.0, 8.0]
    return Scenarios(*(torch.tensor([v], dtype=torch.float64) for v in one), ids=["six"], extra_obstacles=extra)


def test_one_and_six_obstacles_round_trip(tmp_path):
    one = load_scenarios(TEST_PATH).select([0, 1])
    suite = Scenarios.concat([one, _six_obstacles()])  # rows with 1, 1 and 6 obstacles
    assert suite.max_obstacles == 6 and suite.n_obstacles.tolist() == [1, 1, 6]
    save_scenarios(suite, tmp_path / "mixed.csv")
    back = load_scenarios(tmp_path / "mixed.csv")
    assert back.ids == suite.ids
    for name in COLUMNS:
        assert torch.equal(getattr(back, name), getattr(suite, name))
    assert torch.equal(back.extra_obstacles.isnan(), suite.extra_obstacles.isnan())
    assert torch.equal(back.extra_obstacles.nan_to_num(), suite.extra_obstacles.nan_to_num())
    # the one-obstacle rows are written with empty cells and read back as one obstacle
    text = (tmp_path / "mixed.csv").read_text().splitlines()
    assert text[1].endswith("," * 15) and "obstacle6_r" in text[0]
    obs, mask = back.obstacles()[:2]
    assert obs.shape == (3, 6, 3) and mask.sum(-1).tolist() == [1, 1, 6]
    assert torch.equal(obs[2, 5], torch.tensor([78.0, 20.0, 6.0], dtype=torch.float64))


def test_todays_files_load_as_one_obstacle():
    s = load_scenarios(TEST_PATH)
    assert s.extra_obstacles is None and s.max_obstacles == 1 and bool((s.n_obstacles == 1).all())


@pytest.mark.parametrize(
    ("text", "row", "column", "words"),
    [
        (HEADER + ",obstacle2_x,obstacle2_y\n0,0,0,100,0,50,3,10,20,20\n", None, "obstacle2_r", "missing column"),
        (HEADER + GROUP + "\n0,0,0,100,0,50,3,10,,\n0,0,0,100,0,50,3,10,20,,3\n", 2, "obstacle2_y", "incomplete"),
        (HEADER + GROUP + "\n0,0,0,100,0,50,3,10,20,20,0\n", 1, "obstacle2_r", "radius > 0"),
        (HEADER + GROUP + "\n0,0,0,100,0,50,3,10,20,20,x\n", 1, "obstacle2_r", "number"),
        (HEADER + GROUP + "\n0,0,0,100,0,50,3,10,2,0,5\n", 1, "obstacle2_r", "covers the start"),
        (HEADER + GROUP + "\n0,0,0,100,0,50,3,10,101,1,5\n", 1, "obstacle2_r", "covers the goal"),
    ],
)
def test_bad_groups_name_file_row_and_column(tmp_path, text, row, column, words):
    with pytest.raises(ScenarioFileError) as e:
        load_scenarios(write_text(tmp_path, text, "bad.csv"))
    msg = str(e.value)
    assert "bad.csv" in msg and words in msg and repr(column) in msg
    assert e.value.row == row and e.value.column == column


def test_cluttered_generator_is_seeded_and_keeps_its_promises():
    a, b = generate_cluttered(60, seed=4), generate_cluttered(60, seed=4)
    assert torch.equal(a.extra_obstacles.nan_to_num(), b.extra_obstacles.nan_to_num())
    obs, mask = a.obstacles()[:2]
    n = mask.sum(-1)
    assert int(n.min()) >= 2 and int(n.max()) <= 6
    start, goal = torch.stack([a.start_x, a.start_y], -1), torch.stack([a.goal_x, a.goal_y], -1)
    cuts = _segment_blocked(start, goal, obs[..., :2], torch.where(mask, obs[..., 2], 0.0))
    assert bool(cuts.any(-1).all())  # the straight line cuts at least one disc
    for i in range(len(a)):
        d = [o for o, m in zip(obs[i].tolist(), mask[i].tolist(), strict=True) if m]
        for j, (x, y, r) in enumerate(d):
            assert math.hypot(a.start_x[i] - x, a.start_y[i] - y) - r >= 15.0 - 1e-9
            assert math.hypot(a.goal_x[i] - x, a.goal_y[i] - y) - r >= 15.0 - 1e-9
            for x2, y2, r2 in d[j + 1 :]:
                assert math.hypot(x - x2, y - y2) - r - r2 >= 20.0 - 1e-9


def test_shipped_cluttered_suites_are_the_seeded_ones_and_distinct():
    suites = [load_scenarios(p) for p in (CLUTTERED_TRAIN_PATH, CLUTTERED_VALIDATION_PATH, CLUTTERED_TEST_PATH)]
    for seed, s in zip((11, 12, 13), suites, strict=True):
        g = generate_cluttered(300, seed)
        assert len(s) == 300 and s.max_obstacles > 1
        assert torch.equal(s.start_x, g.start_x) and torch.equal(s.obstacle_r, g.obstacle_r)
    assert len({float(s.start_x[0]) for s in suites}) == 3


def test_load_suites_joins_in_order():
    both = load_suites(f"{TEST_PATH},{CLUTTERED_TEST_PATH}")
    assert len(both) == 600 and both.ids[0].startswith("test-") and both.ids[300].startswith("cluttered-test-")
    assert both.n_obstacles[:300].eq(1).all() and both.n_obstacles[300:].gt(1).all()
    sub = both.select([0, 301])
    assert sub.n_obstacles.tolist() == [1, int(both.n_obstacles[301])]
    assert both.select([0, 1]).extra_obstacles is None  # trailing empty obstacle slots are dropped
