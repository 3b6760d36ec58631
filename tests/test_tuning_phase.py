"""The tuning phase inside a training run: no expert with --aggregate 0, expert_labels, resume mid-tuning."""

import dataclasses
import json

import pytest
import torch

from neurofuzzy.learn.config import AggregationConfig, ControllerConfig, DataConfig, RunConfig, ValidationConfig
from neurofuzzy.learn.pipeline import TrainingRun
from neurofuzzy.learn.training import TrainConfig
from neurofuzzy.learn.tuning_phase import TuningSettings
from neurofuzzy.settings import ConfigError, from_dict, to_dict
from neurofuzzy.train import build_parser
from neurofuzzy.world import expert as expert_module
from neurofuzzy.world.scenarios import (
    CLUTTERED_TRAIN_PATH,
    TRAIN_PATH,
    VALIDATION_PATH,
    Scenarios,
    load_scenarios,
    save_scenarios,
)


@pytest.fixture(scope="module")
def small_world(six_drives_root):
    """Six shipped drives; 8 tuning / aggregation and 8 validation scenarios."""
    root = six_drives_root
    save_scenarios(load_scenarios(TRAIN_PATH).select(range(8)), root / "train.csv")
    save_scenarios(load_scenarios(VALIDATION_PATH).select(range(8)), root / "val.csv")
    # tuning on one- and several-obstacle scenarios, as the default (train + cluttered-train) does
    one, many = load_scenarios(TRAIN_PATH).select(range(4)), load_scenarios(CLUTTERED_TRAIN_PATH).select(range(4))
    mixed = Scenarios.concat([one, many])
    save_scenarios(mixed, root / "mixed.csv")
    return root


def config(world, out, aggregate=0, tune="cmaes", terms="shared"):
    return RunConfig(
        out=str(out), tensorboard=False, data=DataConfig(demos=str(world / "demos")),
        controller=ControllerConfig(terms=terms), train=TrainConfig(epochs=3),
        aggregation=AggregationConfig(rounds=aggregate, scenarios=str(world / "train.csv")),
        validation=ValidationConfig(scenarios=str(world / "val.csv")),
        tune=TuningSettings(method=tune, scenarios=str(world / "mixed.csv"), generations=3, population=4, sigma=0.2),
    )  # fmt: skip


def refuse_the_expert(monkeypatch):
    """Every way of asking the scripted expert raises."""

    def refuse(*args, **kwargs):
        raise AssertionError("the scripted expert was called")

    for name in ("_one_disc_heading", "scene_heading", "heading_for", "steering", "desired_heading", "theta_rep_label"):
        monkeypatch.setattr(expert_module.ScriptedExpert, name, refuse)
    monkeypatch.setattr(expert_module, "label_trajectory", refuse)
    monkeypatch.setattr(expert_module, "drive", refuse)
    monkeypatch.setattr("neurofuzzy.learn.aggregation.label_trajectory", refuse)


@pytest.fixture
def no_expert(monkeypatch):
    refuse_the_expert(monkeypatch)


@pytest.fixture(scope="module")
def tuned_runs(small_world, tmp_path_factory):
    """terms -> (the run, its metrics, its folder) of ``config(terms=terms)`` (--aggregate 0, --tune cmaes) run with
    the expert refused; each layout's run is made once and shared."""
    made = {}

    def tuned(terms):
        if terms not in made:
            out = tmp_path_factory.mktemp(f"tuned-{terms}") / "run"
            with pytest.MonkeyPatch.context() as monkeypatch:
                refuse_the_expert(monkeypatch)
                run = TrainingRun.from_config(config(small_world, out, terms=terms))
                made[terms] = run, run.run(), out
        return made[terms]

    return tuned


@pytest.mark.parametrize("terms, dim", [("shared", 41), ("per-rule", 105)])
def test_aggregate_0_tune_cmaes_never_calls_the_expert(tuned_runs, terms, dim):
    run, metrics, out = tuned_runs(terms)
    assert metrics["expert_labels"] == 0 and metrics["tuning"]["parameters"] == dim
    if terms == "shared":
        assert run.layer.constraint_violations() == []
    assert metrics["tuning"]["generations"] == 3
    assert metrics["after"]["closed_loop"]["spl"] == metrics["tuning"]["spl"]
    saved = json.loads((out / "metrics.json").read_text())
    assert saved["expert_labels"] == 0 and saved["tuning"]["stopped"] == "3 generations"
    ckpt = torch.load(out / "checkpoint.pt", weights_only=True)
    assert ckpt["run"]["phase"] == "done" and ckpt["run"]["tuner"]["state"]["generation"] == 3


def test_the_guard_catches_aggregation(small_world, tmp_path, no_expert):
    """The monkeypatch really bites: with one aggregation round the expert is asked and the run fails."""
    with pytest.raises(AssertionError, match="expert was called"):
        TrainingRun.from_config(config(small_world, tmp_path / "run", aggregate=1, tune="none")).run()


@pytest.mark.slow
def test_expert_labels_counts_the_aggregated_samples(small_world, tmp_path):
    metrics = TrainingRun.from_config(config(small_world, tmp_path / "run", aggregate=1, tune="none")).run()
    assert metrics["expert_labels"] > 0
    assert metrics["expert_labels"] == metrics["rounds"][1]["samples"] - metrics["rounds"][0]["samples"]
    assert metrics["tuning"] is None


class InterruptAt:
    """A tuning callback that raises KeyboardInterrupt once generation ``at`` has been checkpointed."""

    def __init__(self, at):
        self.at = at

    def on_generation(self, generation, scalars):
        if generation == self.at:
            raise KeyboardInterrupt


@pytest.mark.slow
def test_interrupted_tuning_resumes_to_the_same_controller(small_world, tmp_path, tuned_runs):
    straight, expected, _ = tuned_runs("shared")  # the same run, not interrupted

    interrupted = TrainingRun.from_config(config(small_world, tmp_path / "cut"))
    # the phase's checkpoint saver comes before the run's callbacks (a generation is logged once it is saved):
    # interrupting in generation 3's logging leaves the checkpoint of generation 3
    interrupted.tuning_callbacks.append(InterruptAt(3))
    with pytest.raises(KeyboardInterrupt):
        interrupted.run()
    ckpt = torch.load(tmp_path / "cut" / "checkpoint.pt", weights_only=True)
    assert ckpt["run"]["phase"] == "tune" and ckpt["run"]["tuner"]["state"]["generation"] == 3

    resumed = TrainingRun.resume(tmp_path / "cut")
    again = resumed.run()
    for key, value in straight.layer.state_dict().items():
        assert torch.equal(value, resumed.layer.state_dict()[key]), key
    assert again["tuning"] == expected["tuning"]


def test_train_py_options_reach_the_run_config():
    from neurofuzzy.settings import given_settings, replace_settings

    parser, by_dest = build_parser()
    argv = ["--tune", "cmaes", "--tune-generations", "7", "--tune-population", "8", "--tune-sigma", "0.3",
            "--tune-subset", "50", "--tune-clearance-margin", "2", "--tune-effort-weight", "0.01",
            "--tune-collision-weight", "3", "--tune-spl-weight", "0.5", "--tune-clearance-weight", "1.5",
            "--tune-patience", "4", "--tune-dtype", "float64", "--tune-scenarios", "x.csv"]  # fmt: skip
    t = replace_settings(RunConfig(), given_settings(parser.parse_args(argv), by_dest)).tune
    assert (t.method, t.generations, t.population, t.sigma, t.subset, t.patience, t.dtype) == (
        "cmaes", 7, 8, 0.3, 50, 4, "float64")  # fmt: skip
    cost = t.cost()
    assert (cost.collision, cost.spl, cost.clearance, cost.margin, cost.effort) == (3.0, 0.5, 1.5, 2.0, 0.01)
    assert t.scenarios == "x.csv"
    assert RunConfig().tune.method == "none"


def test_tune_options_need_tune_cmaes(capsys):
    from neurofuzzy.train import main

    assert main(["--tune-generations", "5", "--out", "unused"]) == 2
    assert "--tune-generations is used only with --tune cmaes" in capsys.readouterr().err


def test_bad_tune_value_is_named_by_its_flag(capsys):
    from neurofuzzy.train import main

    assert main(["--tune", "cmaes", "--tune-population", "1", "--out", "unused"]) == 2
    assert "--tune-population" in capsys.readouterr().err
    with pytest.raises(ConfigError):
        TuningSettings(method="cmaes", collision=-1.0)


def test_a_config_without_a_tune_section_reads_as_tune_none():
    doc = to_dict(RunConfig(tune=TuningSettings(method="cmaes")))
    del doc["tune"]
    assert from_dict(RunConfig, doc).tune.method == "none"


def test_the_default_tuning_suites_are_the_shipped_training_suites():
    from neurofuzzy.learn.pipeline import _paths
    from neurofuzzy.world.scenarios import load_suites

    suites = load_suites(_paths(RunConfig().tune.scenarios))
    assert len(suites) == 900  # 300 one-obstacle + 300 cluttered + 300 stress training scenarios, never a test suite
    assert int((suites.n_obstacles == 1).sum()) == 600 and int(suites.n_obstacles.max()) > 1
    assert sum(i.startswith("stress-train-") for i in suites.ids) == 300
    assert "test" not in RunConfig().tune.scenarios


def test_the_default_safety_suites_hold_the_large_stress_training_suite():
    from neurofuzzy.learn.pipeline import _paths
    from neurofuzzy.world.scenarios import load_suites

    cfg = RunConfig()
    suites = load_suites(_paths(cfg.suites("safety")))
    assert len(suites) == 2100  # 300 one-obstacle + 300 cluttered + 1,500 stress training scenarios
    assert sum(i.startswith("stress-train-") for i in suites.ids) == 1500
    assert "test" not in cfg.safety.scenarios and "validation" not in cfg.safety.scenarios
    same = RunConfig(safety=dataclasses.replace(cfg.safety, scenarios=""))
    assert same.suites("safety") == cfg.tune.scenarios  # '' : the --tune-scenarios suites


def test_sigma_0_is_chosen_by_the_start():
    t = TuningSettings(method="cmaes")
    assert t.resolved(after_aggregation=False).sigma == 0.15
    assert t.resolved(after_aggregation=True).sigma == 0.03
    assert TuningSettings(method="cmaes", sigma=0.2).resolved(after_aggregation=True).sigma == 0.2
