import math

import pytest
import torch

from neurofuzzy.world.scenarios import (
    CANONICAL_PATH,
    COLUMNS,
    TEST_PATH,
    TRAIN_PATH,
    VALIDATION_PATH,
    ScenarioFileError,
    canonical_scenario,
    generate_scenarios,
    load_scenarios,
    save_scenarios,
)
from tests.support import GOOD_ROW, ID_HEADER, SCENARIO_HEADER, write_text

GOOD = "0,0,0.5,100,0,50,3,10"


def test_round_trip_is_exact(tmp_path):
    s = generate_scenarios(20, seed=7)
    save_scenarios(s, tmp_path / "x.csv")
    t = load_scenarios(tmp_path / "x.csv")
    assert t.ids == s.ids
    for name in COLUMNS:
        assert torch.equal(getattr(t, name), getattr(s, name))


def test_optional_id_and_extra_columns(tmp_path):
    p = write_text(tmp_path, SCENARIO_HEADER + ",note\n" + GOOD + ",hello\n" + GOOD + ",x\n")
    s = load_scenarios(p)
    assert s.ids == ["row1", "row2"] and len(s) == 2
    assert s.obstacle_y.dtype == torch.float64 and s.obstacle_y.tolist() == [3.0, 3.0]


@pytest.mark.parametrize(
    ("text", "row", "column", "words"),
    [
        (SCENARIO_HEADER.replace(",obstacle_r", "") + "\n0,0,0,100,0,50,3\n", None, "obstacle_r", "missing column"),
        (SCENARIO_HEADER + "\n" + GOOD + "\n0,0,nan,100,0,50,3,10\n", 2, "start_theta", "finite"),
        (SCENARIO_HEADER + "\n0,zero,0,100,0,50,3,10\n", 1, "start_y", "number"),
        (SCENARIO_HEADER + "\n0,0,0,100,0,50,3,\n", 1, "obstacle_r", "number"),
        (SCENARIO_HEADER + "\n" + GOOD + "\n" + GOOD + "\n0,0,0,100,0,50,3,0\n", 3, "obstacle_r", "radius > 0"),
        (SCENARIO_HEADER + "\n0,0,0,100,0,50,3,-2\n", 1, "obstacle_r", "radius > 0"),
        (SCENARIO_HEADER + "\n0,0,0,100,0,3,1,5\n", 1, "obstacle_r", "covers the start"),
        (SCENARIO_HEADER + "\n" + GOOD + "\n0,0,0,100,0,98,0,4\n", 2, "obstacle_r", "covers the goal"),
    ],
)
def test_bad_files_name_file_row_and_column(tmp_path, text, row, column, words):
    p = write_text(tmp_path, text, "bad.csv")
    with pytest.raises(ScenarioFileError) as e:
        load_scenarios(p)
    msg = str(e.value)
    assert "bad.csv" in msg and words in msg and repr(column) in msg
    assert e.value.row == row and e.value.column == column
    if row is not None:
        assert f"row {row}" in msg


def test_select_and_to():
    s = generate_scenarios(10, seed=0)
    sub = s.select([3, 1])
    assert sub.ids == [s.ids[3], s.ids[1]]
    assert sub.goal_x.tolist() == [s.goal_x[3].item(), s.goal_x[1].item()]
    assert s.select(slice(2, 5)).ids == s.ids[2:5]
    assert s.select(s.obstacle_r > 9).ids == [i for i, r in zip(s.ids, s.obstacle_r.tolist(), strict=True) if r > 9]
    assert s.to(dtype=torch.float32).start_x.dtype == torch.float32


def test_generator_is_seeded_and_follows_its_distribution():
    a, b, c = generate_scenarios(400, seed=5), generate_scenarios(400, seed=5), generate_scenarios(400, seed=6)
    assert torch.equal(a.start_x, b.start_x) and not torch.equal(a.start_x, c.start_x)
    dist = torch.hypot(a.goal_x - a.start_x, a.goal_y - a.start_y)
    assert dist.min() >= 60 and dist.max() <= 120
    assert a.obstacle_r.min() >= 3 and a.obstacle_r.max() <= 15 and a.obstacle_r.std() > 2
    # the start heading never faces the target: at least 20 degrees off
    to_goal = torch.atan2(a.goal_y - a.start_y, a.goal_x - a.start_x)
    off = torch.remainder(a.start_theta - to_goal + math.pi, 2 * math.pi) - math.pi
    assert off.abs().min() >= math.radians(20) - 1e-9
    assert (off > 0).any() and (off < 0).any()
    # obstacles on the straight line and off it (perpendicular distance of the centre from the line)
    ux, uy = (a.goal_x - a.start_x) / dist, (a.goal_y - a.start_y) / dist
    perp = ((a.obstacle_x - a.start_x) * uy - (a.obstacle_y - a.start_y) * ux).abs()
    assert (perp < 1e-9).float().mean() > 0.15
    assert (perp > a.obstacle_r).any()  # some do not block the straight line at all


def test_shipped_suites_load_and_are_distinct():
    suites = [load_scenarios(p) for p in (TRAIN_PATH, VALIDATION_PATH, TEST_PATH)]
    assert [len(s) for s in suites] == [300, 300, 300]
    assert len({float(s.start_x[0]) for s in suites}) == 3
    regenerated = generate_scenarios(300, seed=3, prefix="test-")
    assert torch.equal(regenerated.obstacle_r, suites[2].obstacle_r) and regenerated.ids == suites[2].ids


def test_canonical_file_matches_function():
    f, c = load_scenarios(CANONICAL_PATH), canonical_scenario()
    assert f.ids == c.ids == ["canonical"]
    for name in COLUMNS:
        assert torch.equal(getattr(f, name), getattr(c, name))
    # the obstacle lies between source and target and blocks the straight line
    assert 0 < c.obstacle_x.item() < c.goal_x.item() and abs(c.obstacle_y.item()) < c.obstacle_r.item()


def test_duplicate_scenario_ids_are_refused_naming_both_rows(tmp_path):
    path = write_text(tmp_path, f"{ID_HEADER}\nx,{GOOD_ROW}\ny,{GOOD_ROW}\nx,{GOOD_ROW}\n")
    with pytest.raises(ScenarioFileError, match=r"row 3 \(line 4\), column 'id': the id 'x' is already the id of row 1"):  # noqa: E501
        load_scenarios(path)
    clash = write_text(tmp_path, f"{ID_HEADER}\nrow2,{GOOD_ROW}\n,{GOOD_ROW}\n", "clash.csv")  # row 2 is 'row2'
    with pytest.raises(ScenarioFileError, match="row 2 .*'row2' is already the id of row 1"):
        load_scenarios(clash)

