"""Closed-loop tuning: the population forward and simulation, the task cost, projection, CMA-ES state, resume."""

import io
import logging
import math

import numpy as np
import pytest
import torch
from cmaes import CMA
from torch import nn

from neurofuzzy.fuzzy.controller_file import build_controller, paper_controller
from neurofuzzy.fuzzy.shared_layer import SharedTermLayer
from neurofuzzy.learn.cma_state import cma_from_state_dict, cma_state_dict
from neurofuzzy.learn.parametrisation import (
    ModuleParametrisation,
    PerRuleParametrisation,
    SharedTermParametrisation,
    parametrisation_for,
)
from neurofuzzy.learn.population import TSPopulation, simulate_population
from neurofuzzy.learn.task_cost import TaskCost
from neurofuzzy.learn.tuning import CMAESTuner, TuneConfig, TuningProgress, tune
from neurofuzzy.world.geometry import shortest_path_length
from neurofuzzy.world.metrics import suite_metrics
from neurofuzzy.world.scenarios import CLUTTERED_TRAIN_PATH, TRAIN_PATH, VALIDATION_PATH, load_scenarios
from neurofuzzy.world.simulator import Outcome, simulate

F64 = torch.float64


@pytest.fixture(scope="module")
def few():
    """Six training and six validation scenarios: a generation in well under a second."""
    return load_scenarios(TRAIN_PATH).select(range(6)), load_scenarios(VALIDATION_PATH).select(range(6))


def perturbed_layers(p, scale=3.0, seed=0):
    """P copies of the paper's controller with their centres and singletons moved at random."""
    g = torch.Generator().manual_seed(seed)
    layers = []
    for _ in range(p):
        layer = paper_controller(dtype=F64)
        with torch.no_grad():
            layer.centres.add_(scale * torch.randn(layer.centres.shape, generator=g, dtype=F64))
            layer.singletons.add_(4 * scale * torch.randn(layer.singletons.shape, generator=g, dtype=F64))
            layer.widths.mul_(torch.exp(0.3 * torch.randn(layer.widths.shape, generator=g, dtype=F64)))
        layers.append(layer)
    return layers


def stacked(layers):
    return (torch.stack([lay.centres.detach() for lay in layers]), torch.stack([lay.widths.detach() for lay in layers]),
            torch.stack([lay.singletons.detach() for lay in layers]))  # fmt: skip


# --- the population forward and simulation --------------------------------------------------------------------


def test_population_forward_equals_each_layer_on_its_own_robots():
    layers = perturbed_layers(3)
    pop = TSPopulation(*stacked(layers))
    g = torch.Generator().manual_seed(1)
    s = 50
    x = torch.stack([torch.rand(3 * s, generator=g, dtype=F64) * 300 - 150,
                     torch.rand(3 * s, generator=g, dtype=F64) * 80 - 10], dim=1)  # fmt: skip
    x[0] = torch.tensor([1e9, -1e9])  # far from every centre: still finite
    y = pop(x)
    expected = torch.cat([layer(x[p * s : (p + 1) * s]) for p, layer in enumerate(layers)])  # autograd forward
    assert y.shape == (3 * s, 1)
    assert torch.isfinite(y).all()
    torch.testing.assert_close(y, expected.detach(), rtol=1e-12, atol=1e-10)


def test_population_forward_in_float32_is_close_to_float64():
    layers = perturbed_layers(2, seed=3)
    c, w, s = stacked(layers)
    x = torch.stack([torch.linspace(-90, 90, 200, dtype=F64), torch.linspace(0, 30, 200, dtype=F64)], dim=1)
    y64 = TSPopulation(c, w, s)(x)
    y32 = TSPopulation(c.float(), w.float(), s.float())(x)
    assert y32.dtype == torch.float32
    torch.testing.assert_close(y32.double(), y64, rtol=0, atol=1e-3)  # degrees


def test_population_rejects_inputs_that_do_not_split_into_candidates():
    pop = TSPopulation(*stacked(perturbed_layers(3)))
    with pytest.raises(ValueError, match=r"\(P\*S, 2\) with P = 3"):
        pop(torch.zeros(7, 2, dtype=F64))


@pytest.mark.parametrize("suite", ["one obstacle", "cluttered"])
def test_population_simulation_equals_simulating_each_candidate_alone(few, suite):
    scenarios = few[0] if suite == "one obstacle" else load_scenarios(CLUTTERED_TRAIN_PATH).select(range(6))
    if suite == "cluttered":
        assert scenarios.max_obstacles > 1
    layers = perturbed_layers(3, scale=2.0, seed=5)
    result = simulate_population(TSPopulation(*stacked(layers)), 3, scenarios)
    assert result.outcome.shape == (3, len(scenarios))
    for p, layer in enumerate(layers):
        alone = simulate(scenarios, layer.infer)
        assert torch.equal(result.outcome[p], alone.outcome)
        assert torch.equal(result.steps[p], alone.steps)
        torch.testing.assert_close(result.min_clearance[p], alone.min_clearance, rtol=0, atol=1e-9)
        torch.testing.assert_close(result.steering_effort[p], alone.steering_effort, rtol=0, atol=1e-9)


# --- the cost -------------------------------------------------------------------------------------------------


def test_task_cost_of_known_controllers_by_hand(few):
    """The paper's table and a table of zeros (no repulsion: it drives straight at the target) on four
    scenarios, as a population of two; each cost recomputed in numpy from the ordinary simulator's outputs."""
    scenarios, _ = few
    scenarios = scenarios.select([0, 1, 2, 3])
    table = paper_controller(dtype=F64)
    zeros = paper_controller(dtype=F64)
    with torch.no_grad():
        zeros.singletons.zero_()
    # L_opt from the geometry (tangent-arc-tangent), not from metrics.optimal_lengths
    start = torch.stack([scenarios.start_x, scenarios.start_y], 1)
    goal = torch.stack([scenarios.goal_x, scenarios.goal_y], 1)
    centre = torch.stack([scenarios.obstacle_x, scenarios.obstacle_y], 1)
    l_opt = shortest_path_length(start, goal, centre, scenarios.obstacle_r).numpy()
    w = {"collision": 5.0, "spl": 1.0, "clearance": 2.0, "margin": 12.0, "effort": 0.01}

    by_hand, collisions, shortfalls = [], [], []
    for layer in (table, zeros):
        alone = simulate(scenarios, layer.infer)  # the ordinary one-controller simulation
        outcome, length = alone.outcome.numpy(), alone.path_length.numpy()
        clearance, effort = alone.min_clearance.numpy(), alone.steering_effort.numpy()
        spl = np.where(outcome == int(Outcome.GOAL), l_opt / np.maximum(l_opt, length), 0.0)
        collided = np.mean(outcome == int(Outcome.COLLISION))
        shortfall = np.mean(np.maximum(0.0, w["margin"] - clearance) ** 2)
        by_hand.append(w["collision"] * collided + w["spl"] * np.mean(1 - spl) + w["clearance"] * shortfall
                       + w["effort"] * np.mean(effort))  # fmt: skip
        collisions.append(collided)
        shortfalls.append(shortfall)
    assert collisions[0] == 0 and collisions[1] > 0  # the two terms the test is about really occur
    assert shortfalls[0] > 0

    result = simulate_population(TSPopulation(*stacked([table, zeros])), 2, scenarios)
    cost = TaskCost(**w)(result)
    assert cost.shape == (2,)
    torch.testing.assert_close(cost, torch.tensor(by_hand, dtype=F64), rtol=1e-12, atol=0)
    alone = simulate(scenarios, table.infer)
    assert float(result.spl[0].mean()) == pytest.approx(suite_metrics(alone, scenarios)["spl"], rel=1e-12)


def test_task_cost_rejects_negative_weights():
    with pytest.raises(ValueError, match="TaskCost.collision"):
        TaskCost(collision=-1.0)


def test_collision_costs_more_than_a_slow_success():
    """Two synthetic candidates on one scenario: a collision (SPL 0) against a 20 % detour."""
    scenarios = load_scenarios(TRAIN_PATH).select([0])
    result = simulate_population(TSPopulation(*stacked(perturbed_layers(2))), 2, scenarios)
    fake = result._replace(
        outcome=torch.tensor([[int(Outcome.COLLISION)], [int(Outcome.GOAL)]], dtype=torch.int8),
        path_length=result.l_opt.expand(2, 1) * torch.tensor([[0.5], [1.2]], dtype=F64),
        min_clearance=torch.tensor([[-0.1], [2.0]], dtype=F64),
    )
    cost = TaskCost()(fake)
    assert float(cost[0]) == pytest.approx(5 + 1 + 2 * 1.1**2)
    assert float(cost[1]) == pytest.approx(1 - 1 / 1.2)


def test_a_near_miss_counts_as_a_collision_in_the_collision_rate():
    """Four synthetic runs of one candidate: a collision, a pass 0.2 from the surface, one 0.6, one 3.0."""
    scenarios = load_scenarios(TRAIN_PATH).select([0, 1, 2, 3])
    result = simulate_population(TSPopulation(*stacked(perturbed_layers(1))), 1, scenarios)
    goal, hit = int(Outcome.GOAL), int(Outcome.COLLISION)
    fake = result._replace(
        outcome=torch.tensor([[hit, goal, goal, goal]], dtype=torch.int8),
        min_clearance=torch.tensor([[-0.01, 0.2, 0.6, 3.0]], dtype=F64),
    )
    rate = {m: float(TaskCost(near_miss=m).terms(fake)["collision_rate"][0]) for m in (0.0, 0.5, 1.0)}
    assert rate == {0.0: 0.25, 0.5: 0.5, 1.0: 0.75}  # the collision, then the 0.2 pass, then the 0.6 one too
    plain, strict = TaskCost()(fake), TaskCost(near_miss=0.5)(fake)
    assert float(strict[0] - plain[0]) == pytest.approx(5 * 0.25)  # one more "collision" of four, weight 5
    with pytest.raises(ValueError, match="TaskCost.near_miss"):
        TaskCost(near_miss=-1.0)


# --- parametrisations -----------------------------------------------------------------------------------------


def test_per_rule_parametrisation_round_trip_and_scales():
    layer = paper_controller(dtype=F64)
    param = PerRuleParametrisation(layer)
    assert param.dim == 105
    theta = param.initial()
    c, w, s = param.to_rules(theta.reshape(1, -1))
    assert torch.equal(c[0], layer.centres.detach()) and torch.equal(s[0], layer.singletons.detach())
    assert torch.equal(w[0], layer.widths.detach())  # exact: the scales are powers of two
    # the scales: the powers of two nearest the preset widths (12.74 deg, 6.37 units) and the label spacing 19.3
    assert param.scale[:2].tolist() == [16.0, 8.0] and param.scale[42:44].tolist() == [16.0, 8.0]
    assert float(param.scale[-1]) == 16.0
    other = paper_controller(dtype=F64)
    moved = theta + 0.1
    PerRuleParametrisation(other).load(moved)
    torch.testing.assert_close(other.centres.detach(), layer.centres.detach() + 0.1 * param.scale[:42].reshape(21, 2))


def test_projection_raises_widths_to_the_floor_and_is_idempotent():
    layer = paper_controller(dtype=F64)
    param = PerRuleParametrisation(layer)
    theta = param.initial().repeat(4, 1)
    theta[:, 42:84] = -1.0  # negative widths
    feasible = param.project(theta)
    _, widths, _ = param.to_rules(feasible)
    torch.testing.assert_close(widths, torch.full_like(widths, layer.width_floor), rtol=1e-14, atol=0)
    assert torch.equal(param.project(feasible), feasible)
    assert torch.equal(feasible[:, :42], theta[:, :42]) and torch.equal(feasible[:, 84:], theta[:, 84:])


class RecordingParametrisation(PerRuleParametrisation):
    """Records the widths of every candidate the tuner simulates."""

    def __init__(self, layer):
        super().__init__(layer)
        self.simulated = []

    def population(self, theta, dtype=None):
        self.simulated.append(self.to_rules(theta)[1])
        return super().population(theta, dtype)


@pytest.mark.slow
def test_constraints_hold_for_every_simulated_candidate(few):
    scenarios, validation = few
    layer = paper_controller(dtype=F64)
    with torch.no_grad():
        layer.widths[:, 1] = 0.15  # d_obs widths just above the floor: a large step crosses it
    param = RecordingParametrisation(layer)
    raw_below = []
    tuner = CMAESTuner(param, scenarios, validation, config=TuneConfig(generations=2, population=6, sigma=0.5))
    ask = tuner.optimizer.ask

    def recording_ask():
        x = ask()
        raw_below.append(bool((torch.from_numpy(x)[42:84] * param.scale[42:84] < layer.width_floor).any()))
        return x

    tuner.optimizer.ask = recording_ask
    tuner.run()
    assert any(raw_below), "the test needs candidates that CMA-ES proposed below the floor"
    assert len(param.simulated) == 1 + 2 * 2  # start, then per generation: population + validation
    for widths in param.simulated:
        assert bool((widths >= layer.width_floor - 1e-12).all())


def shared_controller():
    return build_controller("shared", True, dtype=F64)


def test_parametrisation_for_picks_the_layout():
    assert isinstance(parametrisation_for(shared_controller()), SharedTermParametrisation)
    assert parametrisation_for(shared_controller()).dim == 41
    assert isinstance(parametrisation_for(paper_controller(dtype=F64)), PerRuleParametrisation)
    gbell = SharedTermLayer([7, 3], [[i % 7, i // 7] for i in range(21)], constrained=False, membership="gbell",
                            dtype=F64)  # fmt: skip
    assert isinstance(parametrisation_for(gbell), ModuleParametrisation)


def test_shared_parametrisation_round_trip_and_forward():
    layer = shared_controller()
    param = SharedTermParametrisation(layer)
    theta = param.initial()
    assert theta.shape == (41,)
    # the same per-input scales as the per-rule layout: 16 for theta_obs terms, 8 for d_obs terms, 16 singletons
    assert param.scale[:7].unique().tolist() == [16.0] and param.scale[7:10].unique().tolist() == [8.0]
    assert param.scale[20:].unique().tolist() == [16.0]
    c, w, s = param.to_rules(theta.reshape(1, -1))
    assert torch.equal(c[0], layer.centres.detach()) and torch.equal(w[0], layer.widths.detach())
    assert torch.equal(s[0], layer.singletons.detach())
    # a moved candidate: the population forward equals the layer itself loaded with it (its own forward)
    moved = param.project(theta.reshape(1, -1) + 0.05 * torch.randn(1, 41, generator=torch.Generator().manual_seed(1),
                                                                     dtype=F64))  # fmt: skip
    x = torch.stack([torch.linspace(-45, 45, 50, dtype=F64), torch.linspace(0, 30, 50, dtype=F64)], dim=1)
    other = shared_controller()
    SharedTermParametrisation(other).load(moved[0])
    torch.testing.assert_close(other.flat_parameters(), moved[0] * param.scale, rtol=0, atol=0)
    expected = other(x)
    got = param.population(moved)(x)
    torch.testing.assert_close(got, expected, rtol=1e-12, atol=1e-12)


def test_shared_projection_restores_the_strong_partition_and_is_idempotent():
    layer = shared_controller()
    param = SharedTermParametrisation(layer)
    g = torch.Generator().manual_seed(3)
    theta = param.initial().repeat(8, 1) + 0.5 * torch.randn(8, 41, generator=g, dtype=F64)
    feasible = param.project(theta)
    check = shared_controller()
    broken = 0
    for raw, fixed in zip(theta, feasible, strict=True):
        check.load_flat_(raw * param.scale)
        broken += bool(check.constraint_violations())
        check.load_flat_(fixed * param.scale)
        assert check.constraint_violations() == []
    assert broken == 8, "the test needs candidates that break the partition"
    torch.testing.assert_close(param.project(feasible), feasible, rtol=0, atol=1e-12)
    # singletons are only kept inside the output universe (+-135 deg): clipped, otherwise untouched
    limit = 135.0 / param.scale[20:]
    assert torch.equal(feasible[:, 20:], torch.minimum(torch.maximum(theta[:, 20:], -limit), limit))


class RecordingShared(SharedTermParametrisation):
    """Records every candidate θ the tuner simulates."""

    def __init__(self, layer):
        super().__init__(layer)
        self.simulated = []

    def population(self, theta, dtype=None):
        self.simulated.append(theta.clone())
        return super().population(theta, dtype)


def test_shared_constraints_hold_for_every_simulated_candidate(few):
    scenarios, validation = few
    param = RecordingShared(shared_controller())
    raw_broken = []
    tuner = CMAESTuner(param, scenarios, validation, config=TuneConfig(generations=2, population=6, sigma=0.5))
    ask, check = tuner.optimizer.ask, shared_controller()

    def recording_ask():
        x = ask()
        check.load_flat_(torch.from_numpy(x) * param.scale)
        raw_broken.append(bool(check.constraint_violations()))
        return x

    tuner.optimizer.ask = recording_ask
    tuner.run()
    assert any(raw_broken), "the test needs candidates that CMA-ES proposed outside the constraints"
    candidates = torch.cat(param.simulated)
    # the start on validation, then per generation: the population, and its best and its mean on validation
    assert len(candidates) == 1 + 2 * (6 + 2)
    for theta in candidates:
        check.load_flat_(theta * param.scale)
        assert check.constraint_violations() == []
    assert param.layer.constraint_violations() == []  # the candidate loaded at the end


def test_module_parametrisation_runs_any_controller_per_candidate():
    class Linear(nn.Module):
        def __init__(self):
            super().__init__()
            self.w = nn.Parameter(torch.tensor([[-1.0], [0.5]], dtype=F64))

        def forward(self, x):
            return x @ self.w

    net = Linear()
    param = ModuleParametrisation(net)
    theta = torch.tensor([[-1.0, 0.5], [2.0, 0.0], [0.0, 3.0]], dtype=F64)
    x = torch.arange(12, dtype=F64).reshape(6, 2)
    y = param.population(theta)(x)
    expected = torch.cat([x[2 * p : 2 * p + 2] @ theta[p].reshape(2, 1) for p in range(3)])
    torch.testing.assert_close(y, expected)
    param.load(theta[1])
    assert torch.equal(net.w.detach().reshape(-1), theta[1])


# --- CMA-ES state and the tuner -------------------------------------------------------------------------------


def test_cma_state_round_trip_continues_the_same_samples(tmp_path):
    def quadratic(x):
        return float(np.sum((x - 3.0) ** 2))

    a = CMA(mean=np.zeros(5), sigma=1.0, seed=7, population_size=6)
    for _ in range(3):
        xs = [a.ask() for _ in range(6)]
        a.tell([(x, quadratic(x)) for x in xs])
    torch.save(cma_state_dict(a), tmp_path / "cma.pt")
    b = cma_from_state_dict(torch.load(tmp_path / "cma.pt", weights_only=True))
    for _ in range(3):
        xa, xb = [a.ask() for _ in range(6)], [b.ask() for _ in range(6)]
        assert all(np.array_equal(u, v) for u, v in zip(xa, xb, strict=True))
        a.tell([(x, quadratic(x)) for x in xa])
        b.tell([(x, quadratic(x)) for x in xb])
    assert np.array_equal(a.mean, b.mean) and a._sigma == b._sigma


def test_one_generation_end_to_end(few):
    scenarios, validation = few
    layer = perturbed_layers(1, scale=4.0, seed=11)[0]
    before = {k: v.clone() for k, v in layer.state_dict().items()}
    seen = []

    class Spy:
        def on_generation(self, generation, scalars):
            seen.append((generation, scalars))

    result = tune(layer, scenarios=scenarios, validation=validation, config=TuneConfig(generations=1, population=4),
                  callbacks=[Spy()], progress=False)  # fmt: skip
    assert result.generations == 1 and result.stopped == "1 generations"
    assert [g for g, _ in seen] == [0, 1]
    for key in ("cost/best", "cost/mean", "sigma", "train/success_rate", "val/collision_rate", "val/spl"):
        assert key in seen[1][1]
    # the layer holds the best candidate; its validation cost is the one reported
    param = PerRuleParametrisation(layer)
    torch.testing.assert_close(param.initial(), result.theta, rtol=1e-14, atol=0)
    after = simulate_population(param.population(param.initial().reshape(1, -1)), 1, validation)
    assert float(TaskCost()(after)[0]) == pytest.approx(result.validation["cost"], rel=1e-12)
    assert result.validation["cost"] <= seen[0][1]["val/cost"]  # never worse than the start
    if result.generation > 0:
        assert any(not torch.equal(before[k], v) for k, v in layer.state_dict().items())


@pytest.mark.slow
def test_custom_cost_function_steers_the_search(few):
    """A user's cost (shortest mean path, collisions or not) is what the tuner minimises."""
    scenarios, validation = few
    layer = paper_controller(dtype=F64)

    def cost(r):
        return r.path_length.mean(1)

    start = float(simulate(validation, layer.infer).path_length.mean())
    result = tune(layer, cost, scenarios, validation=validation,
                  config=TuneConfig(generations=3, population=6, sigma=0.3), progress=False)  # fmt: skip
    assert result.validation["cost"] <= start
    assert float(simulate(validation, layer.infer).path_length.mean()) == pytest.approx(result.validation["cost"])


@pytest.mark.slow
def test_resume_gives_the_same_result(few, tmp_path):
    scenarios, validation = few
    cfg = TuneConfig(generations=3, population=4, sigma=0.2, scenarios=4, seed=3)  # stopped after 2 of 3

    def new_tuner():
        return CMAESTuner(PerRuleParametrisation(perturbed_layers(1, seed=2)[0]), scenarios, validation, config=cfg)

    straight = new_tuner()
    full = straight.run()

    first = new_tuner()
    first.begin()
    first.step()
    first.step()
    torch.save({"tuner": first.state_dict()}, tmp_path / "checkpoint.pt")
    resumed = new_tuner()
    resumed.load_state_dict(torch.load(tmp_path / "checkpoint.pt", weights_only=True)["tuner"])
    again = resumed.run()

    assert torch.equal(full.theta, again.theta)
    assert full.generation == again.generation and full.validation == again.validation
    assert full.history == again.history
    assert np.array_equal(straight.optimizer.mean, resumed.optimizer.mean)


def test_resume_refuses_another_config(few):
    scenarios, validation = few
    a = CMAESTuner(PerRuleParametrisation(paper_controller(dtype=F64)), scenarios, validation,
                   config=TuneConfig(generations=1, population=4))  # fmt: skip
    b = CMAESTuner(PerRuleParametrisation(paper_controller(dtype=F64)), scenarios, validation,
                   config=TuneConfig(generations=1, population=6))  # fmt: skip
    with pytest.raises(ValueError, match="population=4"):
        b.load_state_dict(a.state_dict())


def test_early_stop_on_validation_patience(few):
    scenarios, validation = few

    def flat(r):  # nothing is ever better than the start
        return torch.zeros(r.outcome.shape[0], dtype=F64)

    tuner = CMAESTuner(PerRuleParametrisation(paper_controller(dtype=F64)), scenarios, validation, cost=flat,
                       config=TuneConfig(generations=50, population=4, patience=2))  # fmt: skip
    result = tuner.run()
    assert result.generations == 2 and "2 generations" in result.stopped and result.generation == 0


def test_config_rejects_bad_values():
    with pytest.raises(ValueError, match="population"):
        TuneConfig(population=1)
    with pytest.raises(ValueError, match="dtype"):
        TuneConfig(dtype="float16")


# --- progress and TensorBoard ---------------------------------------------------------------------------------


def test_progress_logs_every_few_generations_without_a_terminal(caplog):
    stream = io.StringIO()  # not a TTY
    progress = TuningProgress(total=5, every=2, stream=stream)
    assert progress.bar is None
    scalars = {"cost/best": 1.0, "cost/mean": 2.0, "sigma": 0.1, "val/cost": 1.0, "val/success_rate": 1.0,
               "val/collision_rate": 0.0, "val/spl": 0.9, "val/best_cost": 1.0}  # fmt: skip
    with caplog.at_level(logging.INFO, logger="neurofuzzy.tune"):
        for g in range(6):
            progress.on_generation(g, scalars)
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 1 + 3  # the start, then generations 2, 4 and 5 (the last)
    assert lines[-1].startswith("tuning generation 5/5")
    assert stream.getvalue() == ""


def test_progress_bar_on_a_terminal():
    class Terminal(io.StringIO):
        def isatty(self):
            return True

    stream = Terminal()
    progress = TuningProgress(total=3, stream=stream)
    assert progress.bar is not None
    progress.on_generation(1, {"cost/best": 1.0, "val/best_cost": 1.0, "sigma": 0.1})
    progress.close()
    assert "1/3" in stream.getvalue()


def test_tensorboard_scalars_per_generation(tmp_path, few):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from neurofuzzy.views.tuning_board import TuningTensorBoard

    scenarios, validation = few
    board = TuningTensorBoard(log_dir=tmp_path / "tb")
    tune(paper_controller(dtype=F64), scenarios=scenarios, validation=validation,
         config=TuneConfig(generations=2, population=4), callbacks=[board], progress=False)  # fmt: skip
    board.close()
    events = EventAccumulator(str(tmp_path / "tb"))
    events.Reload()
    tags = set(events.Tags()["scalars"])
    for tag in ("tune/cost/best", "tune/cost/mean", "tune/sigma", "tune/val/success_rate", "tune/val/collision_rate",
                "tune/val/spl", "tune/val/best_cost"):  # fmt: skip
        assert tag in tags, tag
    assert [e.step for e in events.Scalars("tune/sigma")] == [0, 1, 2]
    assert [e.step for e in events.Scalars("tune/cost/best")] == [1, 2]
    assert all(math.isfinite(e.value) for e in events.Scalars("tune/val/spl"))


def test_tuning_scalars_go_into_the_runs_tensorboard_file(tmp_path, few):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from neurofuzzy.views.tensorboard import TensorBoardCallback
    from neurofuzzy.views.tuning_board import TuningTensorBoard

    scenarios, validation = few
    run_board = TensorBoardCallback(tmp_path / "tb")
    config = TuneConfig(generations=1, population=4)
    tune(shared_controller(), scenarios=scenarios, validation=validation, config=config,
         callbacks=[TuningTensorBoard(run_board)], progress=False)  # fmt: skip
    events = EventAccumulator(str(tmp_path / "tb"))
    events.Reload()
    assert [e.step for e in events.Scalars("tune/sigma")] == [0, 1]
