"""evaluate.py's expert row and per-scenario CSV (neurofuzzy.world.evaluation)."""

import csv

import pytest
import torch

from neurofuzzy import evaluate
from neurofuzzy.world.evaluation import PER_SCENARIO_COLUMNS, per_scenario_rows, run_controller
from neurofuzzy.world.expert import ScriptedExpert
from neurofuzzy.world.metrics import optimal_lengths
from neurofuzzy.world.scenarios import CLUTTERED_TEST_PATH, TEST_PATH, Scenarios, load_scenarios, save_scenarios


def test_per_scenario_rows_are_the_runs_own_numbers():
    s = load_scenarios(CLUTTERED_TEST_PATH).select(list(range(5)))
    res = run_controller(ScriptedExpert(), s)
    rows = per_scenario_rows(res, s)
    assert [r["id"] for r in rows] == s.ids and tuple(rows[0]) == PER_SCENARIO_COLUMNS
    for r, steps, length, clear, l_opt in zip(rows, res.steps, res.path_length, res.min_clearance,
                                               optimal_lengths(s), strict=True):  # fmt: skip
        assert r["outcome"] == "goal" and r["steps"] == int(steps) and r["path_length"] == float(length)
        assert r["min_clearance"] == float(clear) and r["l_opt"] == float(l_opt)
        assert r["path_length"] >= r["l_opt"] - 1.0  # never shorter than the optimum (up to the goal tolerance)


def test_cli_expert_row_and_per_scenario_csv(tmp_path, capsys):
    one, many = load_scenarios(TEST_PATH).select([0, 1]), load_scenarios(CLUTTERED_TEST_PATH).select([0])
    suite = Scenarios.concat([one, many])
    save_scenarios(suite, tmp_path / "mixed.csv")
    out = tmp_path / "per.csv"
    rows = evaluate.evaluate(["--controller", "expert", "--controller", "data/paper_controller.json",
                          "--scenarios", str(tmp_path / "mixed.csv"), "--per-scenario", str(out)])  # fmt: skip
    assert [r["controller"] for r in rows] == ["expert", "data/paper_controller.json"]
    assert rows[0]["success_rate"] == 1.0 and "expert" in capsys.readouterr().out
    with open(out, newline="") as f:
        got = list(csv.DictReader(f))
    assert len(got) == 6 and tuple(got[0]) == ("controller", *PER_SCENARIO_COLUMNS)
    assert [g["id"] for g in got[:3]] == suite.ids
    torch.testing.assert_close(
        torch.tensor([float(g["l_opt"]) for g in got[:3]], dtype=torch.float64), optimal_lengths(suite), rtol=0, atol=0
    )


def test_one_controller_writes_exactly_the_columns(tmp_path):
    out = tmp_path / "per.csv"
    evaluate.evaluate(["--scenarios", str(TEST_PATH), "--per-scenario", str(out)])
    header = out.read_text().splitlines()[0].split(",")
    assert tuple(header) == PER_SCENARIO_COLUMNS


@pytest.mark.parametrize("k", [1, 3])
def test_l_opt_of_one_obstacle_rows_is_unchanged_in_a_mixed_suite(k):
    one = load_scenarios(TEST_PATH).select(list(range(10)))
    parts = [one] if k == 1 else [one, load_scenarios(CLUTTERED_TEST_PATH).select([0, 1])]
    # padded among cluttered rows the tangent graph runs batched: equal within rounding, not bit for bit
    torch.testing.assert_close(optimal_lengths(Scenarios.concat(parts))[:10], optimal_lengths(one), atol=1e-9, rtol=0)
