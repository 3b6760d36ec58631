"""Issue 19: no silent unsafe controller (the warning, metrics.json's validation, --require-safe, the safety
tuning on the tuning suites), and singletons kept inside the output universe by every method."""

import json

import pytest
import torch

from neurofuzzy.fuzzy.controller_file import build_controller
from neurofuzzy.learn import safety_phase
from neurofuzzy.learn.parametrisation import parametrisation_for
from neurofuzzy.learn.safety_phase import (
    UNSAFE_EXIT,
    SafetyPhase,
    SafetySettings,
    unsafe_line,
    validation_collisions,
)
from neurofuzzy.learn.training import TrainConfig, Trainer, TrainingData
from neurofuzzy.learn.tuning import CMAESTuner, TuneConfig
from neurofuzzy.train import main
from neurofuzzy.world.evaluation import run_controller
from neurofuzzy.world.navigation import DEFAULT_CONFIG
from neurofuzzy.world.scenarios import SCENARIO_DIR, TRAIN_PATH, load_scenarios
from tests.support import bench_script

HEADER = "id,start_x,start_y,start_theta,goal_x,goal_y,obstacle_x,obstacle_y,obstacle_r\n"
#: The robot starts 1 unit from a disc of radius 10, facing its centre: its tightest circle (3.46 units) still
#: passes 8.07 units from the centre, so every controller collides. And a scenario with nothing in the way.
UNSAFE = "unsafe-0,0.0,0.0,0.0,40.0,0.0,11.0,0.0,10.0\n"
FREE = "free-0,0.0,0.0,0.0,60.0,0.0,30.0,40.0,3.0\n"


@pytest.fixture(scope="module")
def unsafe_world(six_drives_root):
    root = six_drives_root
    (root / "val.csv").write_text(HEADER + UNSAFE + FREE)
    (root / "tune.csv").write_text(HEADER + FREE + UNSAFE.replace("unsafe-0", "unsafe-t"))
    return root


def args(world, out, *extra):
    safety = [] if "--no-safety-tuning" in extra else ["--safety-scenarios", str(world / "tune.csv")]
    return [
        "--data", str(world / "demos"), "--out", str(out), "--epochs", "1", "--aggregate", "0",
        "--validation-scenarios", str(world / "val.csv"), *safety, "--no-tensorboard", "--threads", "1", *extra,
    ]  # fmt: skip


def test_the_hand_made_case_collides_whatever_drives():
    scenarios = load_scenarios_text(HEADER + UNSAFE)
    for layer in (build_controller("shared", True, dtype=torch.float64), build_controller("per-rule")):
        assert validation_collisions(layer.double(), scenarios, DEFAULT_CONFIG)["collisions"] == 1


def load_scenarios_text(text):
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as folder:
        (Path(folder) / "s.csv").write_text(text)
        return load_scenarios(Path(folder) / "s.csv")


def test_an_unsafe_kept_controller_is_said_on_the_last_line_and_in_metrics(unsafe_world, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(args(unsafe_world, out, "--no-safety-tuning")) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.startswith("WARNING: the controller collides in 1 of 2 validation scenarios (unsafe-0)")
    validation = json.loads((out / "metrics.json").read_text())["validation"]
    assert validation["collisions"] == 1 and validation["ids"] == ["unsafe-0"] and validation["scenarios"] == 2
    assert "safety_tuning" not in validation


def test_require_safe_exits_3_after_trying_the_safety_tuning(unsafe_world, tmp_path, capsys):
    out = tmp_path / "run"
    code = main(args(unsafe_world, out, "--require-safe", "--safety-generations", "2", "--safety-budget", "1000"))
    assert code == UNSAFE_EXIT == 3
    assert "WARNING: the controller collides in 1 of 2" in capsys.readouterr().out.strip().splitlines()[-1]
    validation = json.loads((out / "metrics.json").read_text())["validation"]
    tuning = validation["safety_tuning"]
    assert tuning["tuning_collisions_before"] == 1 and tuning["tuning_scenarios"] == 2
    assert tuning["generations"] == 2 and "2 generations" in tuning["stopped"]
    assert validation["collisions"] == 1  # the unavoidable one: reported, not hidden
    assert tuning["sigma"] == 0.1  # the step it used: the default, --safety-sigma 0.1


def test_a_safe_controller_prints_no_warning_and_exits_0(unsafe_world, tmp_path, capsys):
    (unsafe_world / "free.csv").write_text(HEADER + FREE)
    out = tmp_path / "run"
    code = main([*args(unsafe_world, out, "--require-safe"), "--validation-scenarios", str(unsafe_world / "free.csv")])
    assert code == 0
    assert "WARNING" not in capsys.readouterr().out
    assert json.loads((out / "metrics.json").read_text())["validation"]["collisions"] == 0
    assert unsafe_line({"collisions": 0, "scenarios": 3, "ids": []}) == ""


def test_near_misses_are_the_passes_closer_than_the_margin_without_a_collision():
    layer = build_controller("shared", True, dtype=torch.float64)
    suite = load_scenarios_text(HEADER + UNSAFE + FREE)
    result = run_controller(layer, suite, DEFAULT_CONFIG)
    free_clearance = float(result.min_clearance[1])
    assert 1.0 < free_clearance < 100.0  # the free scenario passes its disc at a finite distance
    below = validation_collisions(None, suite, DEFAULT_CONFIG, result, margin=free_clearance + 0.01)
    above = validation_collisions(None, suite, DEFAULT_CONFIG, result, margin=free_clearance - 0.01)
    assert below["collisions"] == above["collisions"] == 1 and below["ids"] == ["unsafe-0"]
    assert below["near_misses"] == 1 and below["near_miss_ids"] == ["free-0"]  # the collision is not one too
    assert above["near_misses"] == 0 and above["near_miss_ids"] == []


def test_a_near_miss_on_validation_starts_the_safety_tuning(unsafe_world, tmp_path, capsys):
    """Only the free scenario in validation: no collision, but with a margin of 1000 units every pass is too
    close, so the safety phase runs (and, the tuning suite's unavoidable collision staying, spends its budget);
    with the margin 0 it does not run."""
    (unsafe_world / "free.csv").write_text(HEADER + FREE)
    free = ["--validation-scenarios", str(unsafe_world / "free.csv"), "--safety-generations", "1",
            "--safety-budget", "1000"]  # fmt: skip
    for margin, runs in (("1000", True), ("0", False)):
        out = tmp_path / f"run-{margin}"
        assert main([*args(unsafe_world, out), *free, "--safety-margin", margin]) == 0
        validation = json.loads((out / "metrics.json").read_text())["validation"]
        assert validation["collisions"] == 0 and ("safety_tuning" in validation) == runs
        assert "WARNING" not in capsys.readouterr().out  # a near miss is not a collision
        if runs:
            assert validation["near_misses_kept"] == 1 and validation["near_miss_ids"] == ["free-0"]
            tuning = validation["safety_tuning"]
            assert tuning["safety_margin"] == 1000 and tuning["tuning_near_misses_before"] == 1


def test_the_margin_stage_follows_a_collision_free_tuning_suite():
    """A tuning suite the table already drives collision-free: without a margin the phase ends at once and the
    controller is untouched; with a margin no pass can keep (1000 units) it goes on to the margin stage and
    spends its generations there, keeping the best candidate it found."""
    suite = load_scenarios_text(HEADER + FREE + FREE.replace("free-0", "free-1").replace("40.0,3.0", "-6.0,4.0"))
    results = {}
    for margin in (0.0, 1000.0):
        layer = build_controller("shared", True, dtype=torch.float64)
        before = layer.flat_parameters().clone()
        settings = SafetySettings(generations=3, sigma=0.1, sample=2, margin=margin, draws=0)
        summary = SafetyPhase(layer, settings, suite, DEFAULT_CONFIG, seed=0).run(None, lambda s: None)
        results[margin] = (summary, bool(torch.equal(layer.flat_parameters(), before)))
    plain, strict = results[0.0][0], results[1000.0][0]
    assert plain["tuning_collisions_before"] == 0 and plain["generations"] == 0 and results[0.0][1]
    assert plain["stopped"] == "the safety suites are safe (collision-free)" and not plain["margin_stage"]
    assert strict["margin_stage"] and strict["generations"] == 3 and "3 generations" in strict["stopped"]
    assert strict["tuning_near_misses_before"] == 2 and strict["tuning_collisions_after"] == 0


def hard_tuning_suite(layer, n=6):
    """The first stress training scenarios the untrained controller collides in, and as many it passes."""
    suite = load_scenarios(SCENARIO_DIR / "stress-train.csv").select(range(120))
    outcome = validation_collisions(layer, suite, DEFAULT_CONFIG)
    hit = [suite.ids.index(i) for i in outcome["ids"]][: n // 2]
    ok = [i for i in range(len(suite)) if suite.ids[i] not in outcome["ids"]][: n // 2]
    assert hit, "the untrained Table 1 collides in some of the first 120 stress training scenarios"
    return suite.select(sorted(hit + ok))


def test_safety_phase_reduces_collisions_on_the_tuning_suite_and_never_sees_validation():
    torch.manual_seed(0)
    layer = build_controller("shared", True, dtype=torch.float64)
    suite = hard_tuning_suite(layer)
    before = validation_collisions(layer, suite, DEFAULT_CONFIG)["collisions"]
    saved = []
    settings = SafetySettings(generations=25, sigma=0.1, sample=3, draws=0)
    phase = SafetyPhase(layer, settings, suite, DEFAULT_CONFIG, seed=0)
    summary = phase.run(None, saved.append)
    after = validation_collisions(layer, suite, DEFAULT_CONFIG)["collisions"]
    assert summary["tuning_collisions_before"] == before > 0
    assert summary["tuning_collisions_after"] == after < before
    assert saved and saved[-1]["stopped"] == summary["stopped"]
    assert layer.constraint_violations() == []


def test_safety_phase_resumes_to_the_same_controller():
    # the unavoidable case keeps the search from ending early: it runs its 4 generations
    suite = load_scenarios_text(HEADER + UNSAFE + FREE)
    settings = SafetySettings(generations=4, sigma=0.1, sample=2, draws=0)
    whole = build_controller("shared", True, dtype=torch.float64)
    states = []  # the uninterrupted run's checkpoints (the saver only reads the state)
    SafetyPhase(whole, settings, suite, DEFAULT_CONFIG, seed=1).run(None, states.append)
    mid = next(s for s in states if s["tuner"] is not None)  # a checkpoint in the middle of a search
    resumed = build_controller("shared", True, dtype=torch.float64)
    SafetyPhase(resumed, settings, suite, DEFAULT_CONFIG, seed=1).run(dict(mid), lambda s: None)
    for a, b in zip(whole.state_dict().values(), resumed.state_dict().values(), strict=True):
        assert torch.allclose(a, b, rtol=0, atol=1e-12)


@pytest.mark.parametrize("budget", [60, 200, 700])
def test_the_phase_spends_no_more_scenario_runs_than_its_budget(budget):
    """Restarts and the margin stage included: every search it begins must fit a generation and a last look."""
    layer = build_controller("shared", True, dtype=torch.float64)
    suite = hard_tuning_suite(layer)
    settings = SafetySettings(generations=25, sigma=0.1, sample=3, margin=0.5)
    summary = SafetyPhase(layer, settings, suite, DEFAULT_CONFIG, seed=0).run(None, lambda s: None, budget_runs=budget)
    assert 0 < summary["runs"] <= budget
    assert "budget" in summary["stopped"] or "safe" in summary["stopped"]


def test_a_budget_too_small_for_two_looks_is_said():
    layer = build_controller("shared", True, dtype=torch.float64)
    suite = hard_tuning_suite(layer, n=4)
    before = layer.flat_parameters()
    summary = SafetyPhase(layer, SafetySettings(), suite, DEFAULT_CONFIG, 0).run(None, lambda s: None, budget_runs=5)
    assert "does not cover" in summary["stopped"] and summary["generations"] == 0
    assert torch.equal(layer.flat_parameters(), before)


# --- fresh draws joining the safety suites (--safety-draws) -----------------------------------------------


def test_the_fresh_draws_have_the_size_asked_for_and_are_no_shipped_or_fresh_bench_scenario():
    phase = SafetyPhase(build_controller("shared", True), SafetySettings(draws=30), load_scenarios_text(HEADER + FREE),
                        DEFAULT_CONFIG, seed=0)  # fmt: skip
    extra = phase.fresh_draws()
    assert len(extra) == 30 + 5 and extra.max_obstacles > 1  # 30 stress, 5 several-disc
    others = [load_scenarios(p) for p in sorted(SCENARIO_DIR.glob("*.csv"))]
    others += list(bench_script("bench_fresh_validation").fresh_suites(300, 100, 100, seed=700001).values())
    for suite in others:
        assert not starts_of(extra) & starts_of(suite)


def starts_of(suite) -> set[tuple[float, float]]:
    """The suite's start points, rounded to 1e-6 units."""
    return {(round(float(x), 6), round(float(y), 6)) for x, y in zip(suite.start_x, suite.start_y, strict=True)}


def test_the_fresh_draws_join_once_the_suites_are_safe_and_the_tuning_goes_on_on_them(monkeypatch):
    """The tuning suite is safe at once; the draws (here the unavoidable case, patched in) then join it when the
    budget covers 100 looks at the joined suites, and the phase goes on until its generations are spent. With
    less budget they do not join and the phase ends safe. A checkpoint taken after the join resumes to the same
    controller."""
    suite = load_scenarios_text(HEADER + FREE)
    monkeypatch.setattr(SafetyPhase, "fresh_draws", lambda self: load_scenarios_text(HEADER + UNSAFE))
    settings = SafetySettings(generations=3, sigma=0.1, sample=2, margin=0.0, draws=1)  # joined: 1 + 1
    summaries, states = {}, []
    for budget in (199, 200_000):
        layer = build_controller("shared", True, dtype=torch.float64)
        phase = SafetyPhase(layer, settings, suite, DEFAULT_CONFIG, seed=0)
        summaries[budget] = phase.run(None, states.append if budget > 199 else lambda s: None, budget_runs=budget)
    small, large = summaries[199], summaries[200_000]
    assert small["draws"] == 0 and small["generations"] == 0 and "safe" in small["stopped"]
    assert large["draws"] == 1 and large["tuning_scenarios"] == 2
    assert large["generations"] == 3 and "generations is spent" in large["stopped"]
    assert large["tuning_collisions_after"] == 1  # the unavoidable case, counted on the joined suites
    mid = next(s for s in states if s.get("extended") and s["tuner"] is not None)
    assert_resumes_to(layer, settings, mid, suite, budget_runs=200_000)


def test_a_phase_ending_on_its_budget_hands_back_its_best_look_not_a_worse_last_candidate():
    """Table 1 turns away from a disc on the line; with every singleton 0 the robot drives into it. The phase has
    looked at Table 1 on the whole suite; when its last candidate is the one that collides, it ends with Table 1."""
    suite = load_scenarios_text(HEADER + "line-0,0.0,0.0,0.0,60.0,0.0,30.0,0.0,5.0\n")
    layer = build_controller("shared", True, dtype=torch.float64)
    phase = SafetyPhase(layer, SafetySettings(), suite, DEFAULT_CONFIG, seed=0)
    table = phase.param.initial().clone()
    with torch.no_grad():
        layer.singletons.zero_()
    straight = parametrisation_for(layer).initial().clone()
    st = {"runs": 0}
    assert phase._counts(table, 0.0, st)[0] == 0 and phase._counts(straight, 0.0)[0] == 1  # the case is as said
    phase._end(st, straight, "the budget is spent")
    assert torch.equal(st["start"], table) and st["after"] == 0
    st.pop("best_look")
    phase._end(st, straight, "the budget is spent")  # nothing better seen: the last candidate it is
    assert torch.equal(st["start"], straight) and st["after"] == 1


def run_unavoidable(settings, caplog):
    """The safety phase on the unavoidable case beside a free one, logging at INFO: ``(layer, states, summary)``,
    ``states`` every checkpoint it saved."""
    layer = build_controller("shared", True, dtype=torch.float64)
    states = []
    with caplog.at_level("INFO", logger="neurofuzzy.train"):
        summary = SafetyPhase(layer, settings, unavoidable_suite(), DEFAULT_CONFIG, seed=0).run(None, states.append)
    return layer, states, summary


def unavoidable_suite():
    """The unavoidable case and a free one: the working set's unsafe rate is 1/2 whatever the candidate."""
    return load_scenarios_text(HEADER + UNSAFE + FREE)


def assert_resumes_to(layer, settings, state, suite=None, **run_options):
    """A phase resumed from the checkpoint ``state`` on ``suite`` (the unavoidable one unless given) ends with
    ``layer``'s parameters; returns its summary."""
    resumed = build_controller("shared", True, dtype=torch.float64)
    phase = SafetyPhase(resumed, settings, suite if suite is not None else unavoidable_suite(), DEFAULT_CONFIG, seed=0)
    summary = phase.run(dict(state), lambda s: None, **run_options)
    for a, b in zip(layer.state_dict().values(), resumed.state_dict().values(), strict=True):
        assert torch.allclose(a, b, rtol=0, atol=1e-12)
    return summary


def test_a_search_that_stalls_restarts_with_twice_the_population_and_resumes_to_the_same_controller(caplog):
    """The unavoidable case keeps the working set's unsafe rate at 1/2 whatever the candidate: after 30 generations
    without a fall the search restarts from its best with a population of 32; the cap still counts every generation,
    and a checkpoint taken after the restart resumes to the same controller."""
    settings = SafetySettings(generations=34, sigma=0.1, sample=2, draws=0)
    layer, states, summary = run_unavoidable(settings, caplog)
    assert summary["generations"] == 34 and summary["restarts"] == 1 and "34 generations" in summary["stopped"]
    assert sum("twice the population" in r.getMessage() for r in caplog.records) == 1
    after = [s for s in states if s.get("ipop") == 1 and s["tuner"] is not None]
    assert after and after[0]["tuner"]["config"]["population"] == 32
    assert_resumes_to(layer, settings, after[0])


def test_a_restarted_search_that_stalls_again_at_the_same_rate_ends_the_phase(caplog, monkeypatch):
    """The unavoidable case again (a stall of 5 generations here, to keep the test short): the restart with 32
    candidates cannot lower the rate of 1/2 either, so 5 generations after its first the phase ends (one restart,
    no population of 64) and hands back its best look; a checkpoint taken before that second stall resumes to
    the same end."""
    monkeypatch.setattr(safety_phase, "STALL_GENERATIONS", 5)
    settings = SafetySettings(generations=40, sigma=0.1, sample=2, draws=0)
    layer, states, summary = run_unavoidable(settings, caplog)
    # each search's first generation sets the rate it is judged against, then 5 without a fall
    assert summary["generations"] == 2 * (5 + 1) and summary["restarts"] == 1
    assert "stalled again" in summary["stopped"] and "32 candidates" in summary["stopped"]
    assert summary["tuning_collisions_after"] == 1  # the unavoidable scenario still collides, and is reported
    assert sum("twice the population" in r.getMessage() for r in caplog.records) == 1
    assert all(s["tuner"] is None or s["tuner"]["config"]["population"] <= 32 for s in states)
    middle = [s for s in states if s.get("ipop") == 1 and s["tuner"] is not None][2]
    again = assert_resumes_to(layer, settings, middle)
    assert again["generations"] == summary["generations"] and again["stopped"] == summary["stopped"]


def test_a_stalled_search_first_takes_in_the_unsafe_scenarios_outside_its_working_set(caplog, monkeypatch):
    """A checkpoint of the unavoidable case resumed on the suites with a second unavoidable scenario, which its
    working set lacks: at the stall that scenario joins the working set (no doubling yet); the search then
    stalls, restarts with 32 candidates, stalls again and ends, reporting both collisions."""
    monkeypatch.setattr(safety_phase, "STALL_GENERATIONS", 5)
    settings = SafetySettings(generations=60, sigma=0.1, sample=2, draws=0)
    _, states, _ = run_unavoidable(settings, caplog)
    early = next(s for s in states if s["tuner"] is not None and "ipop" not in s)
    assert early["working"] == [0, 1]
    early = {k: v for k, v in early.items() if k != "best_look"}  # a look at the suites without the new scenario
    suite = load_scenarios_text(HEADER + UNSAFE + FREE + UNSAFE.replace("unsafe-0", "unsafe-1"))
    layer = build_controller("shared", True, dtype=torch.float64)
    caplog.clear()
    with caplog.at_level("INFO", logger="neurofuzzy.train"):
        summary = SafetyPhase(layer, settings, suite, DEFAULT_CONFIG, seed=0).run(dict(early), lambda s: None)
    joined = [r.getMessage() for r in caplog.records if "outside its working set join it" in r.getMessage()]
    assert len(joined) == 1 and "the 1 unsafe" in joined[0]
    assert summary["working_set"] == 3 and "stalled again" in summary["stopped"]
    assert summary["tuning_collisions_after"] == 2
    assert sum("twice the population" in r.getMessage() for r in caplog.records) == 1


# --- singletons inside the output universe ------------------------------------------------------------------


def far_targets(n=600):
    """Targets far outside +-135 deg: an unbounded fit would put singletons at +-300."""
    g = torch.Generator().manual_seed(3)
    x = torch.rand(n, 2, generator=g, dtype=torch.float64) * torch.tensor([180.0, 30.0]) - torch.tensor([90.0, 0.0])
    return TrainingData(x, torch.where(x[:, :1] < 0, 300.0, -300.0).to(torch.float64))


@pytest.mark.parametrize("terms", ["shared", "per-rule"])
@pytest.mark.parametrize("method", ["autograd", "manual", "hybrid"])
def test_singletons_stay_within_135_after_every_update(terms, method, monkeypatch):
    import neurofuzzy.learn.training as training

    solved = []
    solve = training.least_squares_consequents

    def solve_then_look(*a, **k):  # hybrid: the singletons come from least squares, not from the step
        out = solve(*a, **k)
        solved.append(float(out[0].abs().max()))
        return out

    monkeypatch.setattr(training, "least_squares_consequents", solve_then_look)
    layer = build_controller(terms, True, dtype=torch.float64)
    cfg = TrainConfig(method=method, epochs=4, batch_size=100, lr=20.0, gamma_c=50.0, patience=10)
    trainer = Trainer(layer, cfg)
    steps = []
    original = trainer.optimizer.step

    def step_then_look(*a, **k):
        out = original(*a, **k)
        steps.append(float(layer.singletons.detach().abs().max()))
        return out

    trainer.optimizer.step = step_then_look
    trainer.fit(far_targets())
    raw = solved if method == "hybrid" else steps
    assert max(raw) > 135  # the raw updates do leave the universe: the bound is what brings them back
    assert float(layer.singletons.detach().abs().max()) <= 135.0 + 1e-12
    assert float(layer.singletons.detach().abs().max()) == pytest.approx(135.0)


@pytest.mark.parametrize("terms", ["shared", "per-rule"])
def test_cmaes_candidates_keep_singletons_within_135(terms):
    layer = build_controller(terms, True, dtype=torch.float64)
    param = parametrisation_for(layer)
    theta = param.initial().repeat(5, 1)
    theta += torch.randn(theta.shape, generator=torch.Generator().manual_seed(0), dtype=torch.float64) * 40
    _, _, singletons = param.to_rules(param.project(theta))
    assert float(singletons.abs().max()) <= 135.0 + 1e-9
    assert float(param.to_rules(theta)[2].abs().max()) > 135  # the unprojected candidates were outside
    suite = load_scenarios(TRAIN_PATH).select(range(3))
    tuner = CMAESTuner(param, suite, suite, config=TuneConfig(generations=2, population=4, sigma=3.0, patience=0))
    result = tuner.run()
    param.load(result.theta)
    assert float(layer.singletons.detach().abs().max()) <= 135.0 + 1e-9


def test_the_safety_budget_counts_the_configured_rounds_when_the_rounds_stop_early():
    from types import SimpleNamespace

    from neurofuzzy.learn.run_phases import ClosedLoopPhases

    def simulated(done: int, configured: int) -> int:
        run = ClosedLoopPhases()
        run.state = SimpleNamespace(rounds=[{}] * done, tuned=None)
        run.cfg = SimpleNamespace(aggregation=SimpleNamespace(rounds=configured))
        run.inputs = SimpleNamespace(validation_scenarios=[0] * 900, aggregation_scenarios=[0] * 324)
        return run._simulated_runs()

    full = 900 * (11 + 1) + 324 * 10  # 10 aggregation rounds done: round 0's fit, 10 refits, the start measured
    assert simulated(11, 10) == full
    assert simulated(5, 10) == full  # stopped after 4 rounds: the budget of the run's time target all the same
    assert simulated(1, 0) == 900 * 2  # imitation only
