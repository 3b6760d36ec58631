import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from neurofuzzy.evaluate import evaluate, main
from neurofuzzy.export import export_all
from neurofuzzy.export.fis import write_layer_fis
from neurofuzzy.fuzzy.controller_file import paper_controller, save_controller
from neurofuzzy.fuzzy.grid import grid_layer
from neurofuzzy.world.evaluation import evaluate_controller, format_table, run_controller
from neurofuzzy.world.metrics import METRIC_KEYS
from neurofuzzy.world.scenarios import canonical_scenario, generate_scenarios, save_scenarios
from neurofuzzy.world.simulator import simulate
from tests.support import run_cli

ROOT = Path(__file__).resolve().parent.parent


def test_fused_and_plain_runs_agree():
    s = generate_scenarios(8, seed=4)
    layer = paper_controller(dtype=torch.float64)
    a, b = run_controller(layer, s), simulate(s, layer)
    assert torch.equal(a.outcome, b.outcome) and torch.equal(a.steps, b.steps)
    assert torch.allclose(a.min_clearance, b.min_clearance, atol=1e-6)


def test_evaluate_controller_keys_and_canonical_success():
    m = evaluate_controller(paper_controller(dtype=torch.float64), canonical_scenario())
    assert tuple(m) == METRIC_KEYS and m["n"] == 1 and m["success_rate"] == 1.0
    assert 1.0 < m["mean_path_ratio"] < 1.3 and m["min_clearance"] > 0
    table = format_table([{"controller": "paper", **m}])
    assert "paper" in table and "100.0%" in table


def test_cli_default_single_controller(tmp_path, capsys):
    suite = tmp_path / "suite.csv"
    save_scenarios(generate_scenarios(6, seed=9), suite)
    out = tmp_path / "m.json"
    rows = evaluate(
        ["--scenarios", str(suite), "--json", str(out), "--plots", str(tmp_path / "fig"), "--n-plots", "1"]
    )
    doc = json.loads(out.read_text())
    assert isinstance(doc, dict) and set(METRIC_KEYS) <= set(doc) and doc["n"] == 6
    assert doc == rows[0]
    pngs = sorted(p.name for p in (tmp_path / "fig").iterdir())
    assert pngs == ["workspace_canonical.png", "workspace_s0000.png"]
    assert all((tmp_path / "fig" / p).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in pngs)
    assert "paper (untrained)" in capsys.readouterr().out


def test_cli_several_controllers_make_a_list(tmp_path):
    suite = tmp_path / "suite.csv"
    save_scenarios(generate_scenarios(4, seed=2), suite)
    ctrl = tmp_path / "c.json"
    save_controller(paper_controller(), ctrl)
    out = tmp_path / "m.json"
    proc = subprocess.run(
        [
            sys.executable,
            "evaluate.py",
            "--controller",
            str(ctrl),
            "--controller",
            str(ROOT / "data" / "paper_controller.json"),
            "--scenarios",
            str(suite),
            "--json",
            str(out),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    )
    doc = json.loads(out.read_text())
    assert isinstance(doc, list) and [d["controller"] for d in doc] == [
        str(ctrl),
        str(ROOT / "data" / "paper_controller.json"),
    ]
    assert doc[0]["success_rate"] == doc[1]["success_rate"]  # the same table, saved and reloaded
    assert proc.stdout.count("\n") >= 4  # header, rule, two rows


def test_cli_bad_scenario_file_is_refused(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("start_x,start_y\n1,2\n")
    code, _, err = run_cli(main, ["--scenarios", bad], capsys)
    assert code == 2 and "bad.csv" in err and "missing column" in err
    assert "Traceback" not in err


def test_paper_flag_writes_the_figures(tmp_path, capsys):

    tuned = paper_controller(dtype=torch.float64)
    with torch.no_grad():
        tuned.singletons.mul_(0.8)
    save_controller(tuned, tmp_path / "tuned.json")
    argv = ["--paper", "--controller", tmp_path / "tuned.json", "--out", tmp_path / "figs"]
    code, _, err = run_cli(main, argv, capsys)
    assert code == 0, err
    names = {p.name for p in (tmp_path / "figs").iterdir()}
    for fig in ("fig07_before_training.png", "fig08_training_drive.png", "fig09_after_training.png",
                "fig10_memberships_d_obs.png", "fig11_memberships_theta_obs.png", "fig12_singletons.png"):  # fmt: skip
        assert fig in names


def test_cli_takes_the_robot_options_of_train(tmp_path, capsys):
    suite = tmp_path / "suite.csv"
    save_scenarios(generate_scenarios(3, seed=2), suite)
    slow, fast = (evaluate(["--scenarios", str(suite), "--robot-speed", v])[0] for v in ("1.0", "2.0"))
    assert fast["success_rate"] == slow["success_rate"] == 1.0
    assert fast["steering_effort"] != slow["steering_effort"]  # the faster robot drove a different path
    code, _, err = run_cli(main, ["--robot-radius", "-1"], capsys)
    assert code == 2 and "--robot-radius: must be >= 0, got -1.0" in err


def test_a_fis_controller_drives_as_its_json(tmp_path):
    """A tuned controller exported to .fis (e.g. to edit in MATLAB) evaluates back to the same metrics."""
    suite = tmp_path / "suite.csv"
    save_scenarios(generate_scenarios(6, seed=3), suite)
    layer = paper_controller(dtype=torch.float64)
    with torch.no_grad():
        layer.singletons[4] += 20.0  # a tuned rule, so the .fis is per-rule and not Table 1 itself
        layer.centres[2, 0] -= 7.0
    save_controller(layer, tmp_path / "c.json")
    export_all(layer, tmp_path / "x")
    rows = evaluate(["--controller", str(tmp_path / "c.json"), "--controller", str(tmp_path / "x" / "controller.fis"),
                     "--scenarios", str(suite)])  # fmt: skip
    for key in METRIC_KEYS:
        assert rows[0][key] == pytest.approx(rows[1][key], rel=1e-9, abs=1e-9), key


def test_a_fis_that_is_not_a_robot_controller_is_one_line(tmp_path, capsys):
    write_layer_fis(grid_layer([0, 0, 0], [1, 1, 1], 2, dtype=torch.float64), tmp_path / "three.fis")
    canonical = str(ROOT / "data" / "scenarios" / "canonical.csv")
    with pytest.raises(SystemExit) as stop:
        evaluate(["--controller", str(tmp_path / "three.fis"), "--scenarios", canonical])
    err = capsys.readouterr().err
    assert stop.value.code == 2 and err.count("\n") == 1
    assert "three.fis" in err and "the controller has 3 inputs where the robot's needs 2 (theta_obs deg, d_obs" in err
