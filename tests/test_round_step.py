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
    agg = dataclasses.replace(cfg.aggregation, rounds=3, demo_decay=0.0)
    TrainingRun.from_config(dataclasses.replace(cfg, aggregation=agg)).run()
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    rounds = metrics["rounds"]
    # round 1's refit was refused at every step: it is round 0's controller, and no round 2 or 3 follows
    assert [r["step"] for r in rounds] == [1.0, 0.0]
    assert rounds[1]["success_rate"] == rounds[0]["success_rate"] and rounds[1]["spl"] == rounds[0]["spl"]
    assert "no step taken: the controller stays and the aggregation rounds stop" in caplog.text


def test_after_a_refused_refit_the_rounds_refit_with_the_demonstrations_weight_lowered(
    small_world, tmp_path, monkeypatch, caplog
):
    """--demo-decay (the default 0.5): a round whose refit takes no step is followed by a refit of the same data
    (no new drive: the controller's drive is labelled already) with the demonstrations' weight halved, its epoch
    chosen on the training loss (no validation drives given to the fit)."""
    from neurofuzzy.learn.training import Trainer

    caplog.set_level("INFO", logger="neurofuzzy.train")
    monkeypatch.setattr(round_step, "acceptable", lambda *args: False)
    fits = []
    real_fit = Trainer.fit

    def fit(self, train, val=None, epochs=None):
        fits.append((train, val))
        return real_fit(self, train, val, epochs)

    monkeypatch.setattr(Trainer, "fit", fit)
    cfg = small_config(small_world, tmp_path / "run")
    run = TrainingRun.from_config(dataclasses.replace(cfg, aggregation=dataclasses.replace(cfg.aggregation,
                                                                                           rounds=3)))  # fmt: skip
    n_demos = len(run.inputs.train_demos)
    run.run()
    rounds = json.loads((tmp_path / "run" / "metrics.json").read_text())["rounds"]
    assert [r["step"] for r in rounds] == [1.0, 0.0, 0.0, 0.0]  # the rounds went on to the configured 3
    assert caplog.text.count("expert labels from") == 1  # round 1's drive only: the refused rounds drove nothing
    assert "the demonstrations' weight is now 0.25" in caplog.text
    assert [val is not None for _, val in fits] == [True, True, False, False]
    # rounds 1, 2, 3 fit the same samples, the demonstrations' weight against the labels' falling 1 : 1/2 : 1/4
    ratios = []
    for train, _ in fits[1:]:
        assert len(train) == len(fits[1][0])
        w = train.weights if train.weights is not None else torch.ones(len(train))
        ratios.append(float(w[:n_demos].sum() / w[n_demos:].sum()))
    assert ratios[1] == pytest.approx(ratios[0] / 2) and ratios[2] == pytest.approx(ratios[0] / 4)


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


def test_a_run_none_of_whose_rounds_is_safer_keeps_the_untrained_controller(small_world, tmp_path, monkeypatch, caplog):
    """--keep-untrained (the default): every round ranked below the untrained controller (here: all of them
    colliding everywhere) leaves the untrained one, said in the log and in metrics.json (best_round -1)."""
    from neurofuzzy.fuzzy.controller_file import load_controller
    from neurofuzzy.learn import run_phases

    caplog.set_level("INFO", logger="neurofuzzy.train")
    monkeypatch.setattr(run_phases, "_round_key", lambda metrics, target: [-1.0, 0.0, 0.0, 0.0])
    cfg = small_config(small_world, tmp_path / "run")
    cfg = dataclasses.replace(cfg, safety=dataclasses.replace(cfg.safety, tuning=False))
    TrainingRun.from_config(cfg).run()
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["best_round"] == -1 and len(metrics["rounds"]) == 2
    assert metrics["after"]["closed_loop"] == metrics["before"]["closed_loop"]
    assert "it is the one kept (--keep-untrained)" in caplog.text
    kept = load_controller(tmp_path / "run" / "controller.json").double().state_dict()
    untrained = shared_layer().state_dict()
    for name in ("term_centres", "term_widths", "singletons"):
        torch.testing.assert_close(kept[name], untrained[name], rtol=0, atol=1e-9, msg=name)


def test_a_round_within_the_tolerance_of_the_untrained_controllers_collisions_is_kept_over_it(
    small_world, tmp_path, monkeypatch
):
    """The untrained controller is kept only when every round collides more often by over --round-tolerance:
    clearance, SPL or a collision rate within the tolerance never make a run hand back Table 1."""
    from neurofuzzy.learn import run_phases

    cfg = small_config(small_world, tmp_path / "run")
    untrained = TrainingRun.from_config(cfg).closed_loop()["collision_rate"]
    tol = cfg.aggregation.tolerance
    for worse, kept in ((0.9 * tol, 0), (1.1 * tol, -1)):
        key = [-(untrained + worse), 0.0, -9.0, 0.0]  # more collisions, fewer successes, worse clearance and SPL
        monkeypatch.setattr(run_phases, "_round_key", lambda metrics, target, key=key: key)
        out = tmp_path / f"run-{kept}"
        TrainingRun.from_config(dataclasses.replace(cfg, out=str(out))).run()
        assert json.loads((out / "metrics.json").read_text())["best_round"] == kept, worse


def test_a_run_interrupted_in_a_refit_with_the_lowered_weight_resumes_to_the_same_controller(
    small_world, tmp_path, monkeypatch
):
    from neurofuzzy.fuzzy.controller_file import load_controller
    from tests.support import InterruptAt

    monkeypatch.setattr(round_step, "acceptable", lambda *args: False)
    cfg = small_config(small_world, tmp_path / "whole")
    cfg = dataclasses.replace(cfg, aggregation=dataclasses.replace(cfg.aggregation, rounds=3))
    TrainingRun.from_config(cfg).run()
    cut = tmp_path / "cut"
    with pytest.raises(KeyboardInterrupt):  # epoch 8: in round 2, the first refit with the weight halved
        TrainingRun.from_config(dataclasses.replace(cfg, out=str(cut)), [InterruptAt(8)]).run()
    assert torch.load(cut / "checkpoint.pt", weights_only=True)["run"]["demo_weight"] == 0.5
    TrainingRun.resume(cut).run()
    whole = json.loads((tmp_path / "whole" / "metrics.json").read_text())["rounds"]
    resumed = json.loads((cut / "metrics.json").read_text())["rounds"]
    assert [r["step"] for r in resumed] == [r["step"] for r in whole] == [1.0, 0.0, 0.0, 0.0]
    a = load_controller(tmp_path / "whole" / "controller.json").double().state_dict()
    b = load_controller(cut / "controller.json").double().state_dict()
    for name, value in a.items():
        torch.testing.assert_close(b[name], value, rtol=0, atol=1e-9, msg=name)
