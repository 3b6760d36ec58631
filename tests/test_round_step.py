"""The aggregation rounds' trust region (neurofuzzy/learn/round_step.py) on hand-made drives, and in a run."""

import dataclasses
import json

import pytest
import torch

from neurofuzzy.fuzzy.controller_file import build_controller
from neurofuzzy.learn import round_step
from neurofuzzy.learn.pipeline import TrainingRun
from neurofuzzy.learn.round_step import acceptable, backtrack, interpolate_
from tests.support import small_config


def stats(success, collision):
    return {"success_rate": success, "collision_rate": collision}


@pytest.mark.parametrize(
    "new, accepted",
    [
        (stats(0.95, 0.02), True),  # the reference itself
        (stats(0.945, 0.025), True),  # both rates 0.5 points worse: within the tolerance
        (stats(0.94, 0.02), False),  # one point more failures (timeouts)
        (stats(0.96, 0.03), False),  # fewer failures, but one point more collisions
        (stats(1.0, 0.0), True),
    ],
)
def test_acceptable_allows_the_tolerance_and_no_more(new, accepted):
    assert acceptable(new, stats(0.95, 0.02), tolerance=0.005 + 1e-12) is accepted


def shared_layer():
    return build_controller("shared", True, dtype=torch.float64)  # Table 1, shared terms, strong partition


def test_backtrack_halves_the_step_until_the_drive_is_no_worse():
    layer = shared_layer()
    previous = {k: v.clone() for k, v in layer.state_dict().items()}
    with torch.no_grad():  # the refit: singletons moved by up to 40 deg, still inside +-135
        layer.singletons.add_(torch.linspace(-40, 40, layer.singletons.numel()).reshape(layer.singletons.shape))
        layer.singletons.clamp_(-135, 135)
    refit = {k: v.clone() for k, v in layer.state_dict().items()}
    full = (refit["singletons"] - previous["singletons"]).abs().max()

    def drive():  # a drive that fails more the farther the controller moved: more than 30 % of the way fails
        moved = float((layer.singletons.detach() - previous["singletons"]).abs().max() / full)
        return stats(0.9 if moved <= 0.3 else 0.7, 0.05)

    step, tries = backtrack(layer, previous, stats(0.9, 0.05), drive, backtracks=3, tolerance=0.005)
    assert step == 0.25 and [t["step"] for t in tries] == [1.0, 0.5, 0.25]
    assert [t["success_rate"] for t in tries] == [0.7, 0.7, 0.9]
    expected = previous["singletons"] + 0.25 * (refit["singletons"] - previous["singletons"])
    torch.testing.assert_close(layer.singletons.detach(), expected, rtol=0, atol=1e-12)
    torch.testing.assert_close(layer.term_centres.detach(), previous["term_centres"], rtol=0, atol=1e-12)


def test_backtrack_keeps_the_previous_controller_when_no_step_is_acceptable():
    layer = shared_layer()
    previous = {k: v.clone() for k, v in layer.state_dict().items()}
    with torch.no_grad():
        layer.singletons.mul_(0.5)
    step, tries = backtrack(layer, previous, stats(0.9, 0.0), lambda: stats(0.5, 0.5), backtracks=2, tolerance=0.0)
    assert step == 0.0 and [t["step"] for t in tries] == [1.0, 0.5, 0.25]
    for k, v in layer.state_dict().items():
        assert torch.equal(v, previous[k]), k  # loaded back, not recomputed


def test_an_interpolated_step_is_projected_onto_the_constraints():
    layer = shared_layer()
    start = {k: v.clone() for k, v in layer.state_dict().items()}
    end = {k: v.clone() for k, v in start.items()}
    end["singletons"] = torch.full_like(start["singletons"], 400.0)  # far outside the output universe
    end["term_widths"] = torch.full_like(start["term_widths"], -5.0)  # below the width floor
    interpolate_(layer, start, end, 0.5)
    assert float(layer.singletons.max()) <= 135.0 + 1e-9
    assert float(layer.term_widths.min()) >= layer.width_floor - 1e-12


def test_a_run_whose_refits_are_never_acceptable_stops_its_rounds(small_world, tmp_path, monkeypatch, caplog):
    caplog.set_level("INFO", logger="neurofuzzy.train")
    monkeypatch.setattr(round_step, "acceptable", lambda *args: False)
    cfg = small_config(small_world, tmp_path / "run")
    cfg = dataclasses.replace(cfg, aggregation=dataclasses.replace(cfg.aggregation, rounds=3))
    TrainingRun.from_config(cfg).run()
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    rounds = metrics["rounds"]
    # round 1's refit was refused at every step: it is round 0's controller, and no round 2 or 3 follows
    assert [r["step"] for r in rounds] == [1.0, 0.0]
    assert rounds[1]["success_rate"] == rounds[0]["success_rate"] and rounds[1]["spl"] == rounds[0]["spl"]
    assert "no step taken: the controller stays and the aggregation rounds stop" in caplog.text


def test_a_run_that_takes_every_refit_whole_records_step_one(small_world, tmp_path, caplog):
    caplog.set_level("INFO", logger="neurofuzzy.train")
    cfg = small_config(small_world, tmp_path / "run")
    cfg = dataclasses.replace(cfg, aggregation=dataclasses.replace(cfg.aggregation, backtracks=0))
    TrainingRun.from_config(cfg).run()
    rounds = json.loads((tmp_path / "run" / "metrics.json").read_text())["rounds"]
    assert [r["step"] for r in rounds] == [1.0, 1.0]
    assert "round 1: fit ended" in caplog.text and "the refit on the aggregation suites" not in caplog.text


def test_final_min_crossing_projects_the_kept_controller_and_reports_it(small_world, tmp_path, caplog):
    import re

    caplog.set_level("INFO", logger="neurofuzzy.train")
    from neurofuzzy.fuzzy.controller_file import load_controller
    from neurofuzzy.world.evaluation import evaluate_controller
    from neurofuzzy.world.navigation import DEFAULT_CONFIG
    from neurofuzzy.world.scenarios import load_scenarios

    cfg = small_config(small_world, tmp_path / "run")
    floor = 0.6  # above what the small run's controller has on both inputs (0.44 and 0.56)
    cfg = dataclasses.replace(cfg, controller=dataclasses.replace(cfg.controller, final_min_crossing=floor))
    TrainingRun.from_config(cfg).run()
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    for name, report in metrics["interpretability"]["inputs"].items():
        assert report["coverage"] >= floor - 1e-6, name
    said = re.search(r"crossing floor of 0.6: coverage theta_obs ([0-9.]+) -> ([0-9.]+)", caplog.text)
    assert said and float(said.group(1)) < floor <= float(said.group(2)) + 1e-3  # it was below, and was raised
    # the "after" figures are the projected controller's: evaluate it independently on the validation suite
    layer = load_controller(tmp_path / "run" / "controller.json").double()
    suite = load_scenarios(small_world / "val.csv").to(dtype=torch.float64)
    row = evaluate_controller(layer, suite, DEFAULT_CONFIG)
    assert row["success_rate"] == pytest.approx(metrics["after"]["closed_loop"]["success_rate"])
    assert row["spl"] == pytest.approx(metrics["after"]["closed_loop"]["spl"], abs=1e-9)
