"""Hybrid learning: least squares = numpy's lstsq (order 0 and 1, weighted), the premise step moves and lowers the
error, Jang's normalised step has the asked length, the step-size rule, and the grid from data."""

import numpy as np
import pytest
import torch

from neurofuzzy.fuzzy.grid import grid_layer, to_raw_units_
from neurofuzzy.fuzzy.shared_layer import SharedTermLayer
from neurofuzzy.learn.hybrid import fit_layer
from neurofuzzy.learn.least_squares import least_squares_consequents
from neurofuzzy.learn.optimizers import NormalisedStep, make_optimizer
from neurofuzzy.learn.training import TrainConfig, Trainer
from tests.support import make_layer


def numpy_regressors(w: np.ndarray, x: np.ndarray, order: int) -> np.ndarray:
    """[w_1 .. w_N, w_1 x_1 .. w_1 x_M, w_2 x_1, ...], column by column."""
    cols = [w[:, n] for n in range(w.shape[1])]
    if order:
        cols += [w[:, n] * x[:, m] for n in range(w.shape[1]) for m in range(x.shape[1])]
    return np.stack(cols, axis=1)


@pytest.mark.parametrize("order", [0, 1])
@pytest.mark.parametrize("weighted", [False, True])
@pytest.mark.parametrize("layout", ["per-rule", "shared"])
def test_least_squares_equals_numpy(order, weighted, layout):
    layer = make_layer("gbell", order, layout)
    g = np.random.default_rng(3)
    x = g.normal(size=(400, 3)) * 1.5
    y = np.sin(x[:, :2]) + 0.1 * g.normal(size=(400, 2))
    s = g.uniform(0.2, 2.0, 400) if weighted else np.ones(400)
    w = layer.firing_strengths(torch.tensor(x)).detach().numpy()
    a = numpy_regressors(w, x, order) * np.sqrt(s)[:, None]
    theta = np.linalg.lstsq(a, y * np.sqrt(s)[:, None], rcond=None)[0]
    r, p = least_squares_consequents(
        layer, torch.tensor(x), torch.tensor(y), torch.tensor(s) if weighted else None, ridge=0.0
    )
    np.testing.assert_allclose(r.numpy(), theta[: layer.n_rules], rtol=1e-7, atol=1e-9)
    if order:
        np.testing.assert_allclose(p.reshape(-1, 2).numpy(), theta[layer.n_rules :], rtol=1e-7, atol=1e-9)
    else:
        assert p is None


def test_more_unknowns_than_rows_gives_numpys_minimum_norm_solution():
    layer = make_layer("gaussian", 1, "per-rule")  # 12 rules x (1 + 3) = 48 unknowns per output
    with torch.no_grad():
        layer.singletons.zero_()
        layer.coefficients.zero_()
    g = np.random.default_rng(4)
    x, y = g.normal(size=(20, 3)), g.normal(size=(20, 2))
    a = numpy_regressors(layer.firing_strengths(torch.tensor(x)).detach().numpy(), x, 1)
    theta = np.linalg.lstsq(a, y, rcond=None)[0]
    r, p = least_squares_consequents(layer, torch.tensor(x), torch.tensor(y), None, ridge=1e-13)
    np.testing.assert_allclose(np.concatenate([r.numpy(), p.reshape(-1, 2).numpy()]), theta, rtol=1e-5, atol=1e-7)


def test_a_ridge_solve_is_numpys_ridge_solution_and_the_same_bits_every_call():
    """With ridge > 0 (full column rank) the solve is plain QR: numpy's closed-form ridge minimiser, and bit for bit
    the same on every call (the CPU's default pivoted QR, gelsy, was not: runs were irreproducible)."""
    layer = make_layer("gaussian", 0, "shared")
    g = np.random.default_rng(5)
    x = g.normal(size=(20000, 3))
    y = np.sin(x[:, :2])
    s = g.uniform(0.2, 2.0, 20000)
    ridge = 1e-4
    a = layer.firing_strengths(torch.tensor(x)).detach().numpy() * np.sqrt(s)[:, None]
    theta_0 = layer.singletons.detach().numpy()
    lam = ridge * np.square(a).sum() / a.shape[1]
    theta = np.linalg.solve(a.T @ a + lam * np.eye(a.shape[1]), a.T @ (y * np.sqrt(s)[:, None]) + lam * theta_0)
    solves = [least_squares_consequents(layer, torch.tensor(x), torch.tensor(y), torch.tensor(s), ridge)[0]
              for _ in range(4)]  # fmt: skip
    np.testing.assert_allclose(solves[0].numpy(), theta, rtol=1e-6, atol=1e-8)
    assert all(torch.equal(r, solves[0]) for r in solves[1:])


def test_a_rule_no_sample_fires_keeps_its_consequent():
    layer = grid_layer([0.0], [1.0], 3, membership="gaussian", order=1, dtype=torch.float64)
    with torch.no_grad():
        layer.term_centres[2] = 1e3  # far away from every sample: its column of A is 0
        layer.singletons[2] = 7.0
    x = torch.linspace(0, 1, 50, dtype=torch.float64).unsqueeze(1)
    r, p = least_squares_consequents(layer, x, 2 * x + 1, None, ridge=1e-10)
    assert r[2].item() == pytest.approx(7.0) and torch.isfinite(p).all()


def test_normalised_step_has_the_asked_length():
    a, b = torch.nn.Parameter(torch.zeros(3)), torch.nn.Parameter(torch.zeros(2))
    a.grad, b.grad = torch.tensor([3.0, 0.0, 0.0]), torch.tensor([0.0, 4.0])
    NormalisedStep([a, b], lr=0.5).step()
    torch.testing.assert_close(torch.cat([a, b]).detach(), torch.tensor([-0.3, 0.0, 0.0, 0.0, -0.4]))


def test_normalised_step_leaves_a_held_group_out_of_the_length():
    """A group with lr 0 (the hybrid's least-squares consequents) neither moves nor shortens the others' step."""
    a, c = torch.nn.Parameter(torch.zeros(2)), torch.nn.Parameter(torch.zeros(1))
    a.grad, c.grad = torch.tensor([3.0, 4.0]), torch.tensor([100.0])
    make_optimizer({"centres": a, "singletons": c}, "jang", {"centres": 1.0, "singletons": 0.0}).step()
    torch.testing.assert_close(a.detach(), torch.tensor([-0.6, -0.8]))
    assert c.item() == 0.0


def test_step_size_rule_scales_jangs_step_and_holds_the_consequents():
    layer = grid_layer([-2, -2], [2, 2], 3, membership="gbell", order=1, dtype=torch.float64)
    trainer = Trainer(layer, TrainConfig(method="hybrid", optimizer="jang", lr=1.0, step_adaptation=True))
    assert isinstance(trainer.optimizer, NormalisedStep)
    for e in [5, 4, 3, 2, 1]:  # four decreases in a row
        trainer.adapt_step_size(e)
    lrs = {g["name"]: g["lr"] for g in trainer.optimizer.param_groups}
    assert lrs["centres"] == lrs["widths"] == lrs["slopes"] == pytest.approx(1.1)
    for e in [2, 1, 2, 1]:  # with the 1 above: up, down, up, down
        trainer.adapt_step_size(e)
    lrs = {g["name"]: g["lr"] for g in trainer.optimizer.param_groups}
    assert lrs["centres"] == pytest.approx(1.1 * 0.9)
    assert lrs["singletons"] == lrs["coefficients"] == 0.0


RUNS = [("hybrid", "Adam", 0.05), ("hybrid", "jang", 0.1), ("manual", "Adam", 0.05), ("autograd", "Adam", 0.05)]


@pytest.mark.parametrize(("method", "optimizer", "lr"), RUNS)
def test_every_method_lowers_the_error_and_moves_the_premise(method, optimizer, lr):
    g = torch.Generator().manual_seed(0)
    x = torch.rand(600, 2, generator=g, dtype=torch.float64) * 4 - 2
    y = (torch.sin(2 * x[:, :1]) * torch.cos(x[:, 1:])).double()
    layer = grid_layer([-2, -2], [2, 2], 4, membership="gbell", order=1, dtype=torch.float64)
    before = layer.term_centres.detach().clone()
    result = fit_layer(layer, x, y, method=method, optimizer=optimizer, lr=lr, epochs=40)
    assert (layer.term_centres.detach() - before).abs().max() > 1e-3
    first = result.history[0]["rmse"]
    assert result.history[-1]["rmse"] < (0.8 if method == "hybrid" else 0.5) * first


def test_grid_from_data_crosses_at_one_half():
    layer = grid_layer([0.0, -10.0], [4.0, 10.0], [3, 2], membership="gbell", dtype=torch.float64)
    assert isinstance(layer, SharedTermLayer) and layer.n_rules == 6
    torch.testing.assert_close(layer.term_centres.detach(), torch.tensor([0.0, 2.0, 4.0, -10.0, 10.0]).double())
    torch.testing.assert_close(layer.term_widths.detach(), torch.tensor([1.0, 1.0, 1.0, 10.0, 10.0]).double())
    per_rule = grid_layer([0.0, -10.0], [4.0, 10.0], [3, 2], shared_terms=False, dtype=torch.float64)
    # Gaussians at the midpoint between neighbours: membership 0.5
    mid = torch.exp(-0.5 * ((1.0 - per_rule.centres[0, 0]) / per_rule.widths[0, 0]) ** 2)
    assert mid.item() == pytest.approx(0.5)
    with pytest.raises(ValueError, match="rules"):
        grid_layer([0.0] * 13, [1.0] * 13, 2)


@pytest.mark.parametrize("membership", ["gaussian", "gbell"])
@pytest.mark.parametrize("layout", ["per-rule", "shared"])
def test_raw_units_give_the_same_output(membership, layout):
    layer = make_layer(membership, 1, layout)
    x_mean, x_scale = torch.tensor([10.0, -3.0, 0.5]).double(), torch.tensor([5.0, 0.1, 2.0]).double()
    y_mean, y_scale = torch.tensor([100.0, -1.0]).double(), torch.tensor([20.0, 0.01]).double()
    raw_x = torch.randn(50, 3, dtype=torch.float64) * x_scale + x_mean
    expected = layer((raw_x - x_mean) / x_scale).detach() * y_scale + y_mean
    to_raw_units_(layer, x_mean, x_scale, y_mean, y_scale)
    torch.testing.assert_close(layer(raw_x).detach(), expected, rtol=1e-10, atol=1e-10)


def test_hybrid_callback_sees_least_squares_consequents_for_the_stepped_premise():
    """Every epoch's callback gets a layer whose consequents are numpy's least squares for its current premise
    (the premise has moved since the last solve, so stale consequents would differ)."""
    g = torch.Generator().manual_seed(1)
    x = torch.rand(300, 2, generator=g, dtype=torch.float64) * 4 - 2
    y = torch.sin(2 * x[:, :1]) * torch.cos(x[:, 1:])
    layer = grid_layer([-2, -2], [2, 2], 3, membership="gaussian", order=1, dtype=torch.float64)
    seen: list[int] = []

    def check(epoch, model):
        seen.append(epoch)
        w = model.firing_strengths(x).detach().numpy()
        theta = np.linalg.lstsq(numpy_regressors(w, x.numpy(), 1), y.numpy(), rcond=None)[0]
        np.testing.assert_allclose(model.singletons.detach().numpy(), theta[: model.n_rules], rtol=1e-6, atol=1e-8)

    start = layer.term_centres.detach().clone()
    fit_layer(layer, x, y, method="hybrid", optimizer="Adam", lr=0.1, epochs=5, ridge=0.0, callback=check)
    assert seen == [0, 1, 2, 3, 4, 5]
    assert (layer.term_centres.detach() - start).abs().max() > 0.05  # the premise did move between solves


def test_one_ridge_definition_for_the_robot_trainer_and_hybrid():
    """The one least squares (the robot's run and the estimator) solves (A^T S A + lam I) theta = A^T S y +
    lam theta_0 with lam = ridge x trace(A^T S A) / P (checked against numpy's normal equations), towards the
    current singletons (the robot's) or zero (the estimator's alpha)."""
    from neurofuzzy.fuzzy.controller_file import paper_controller
    from neurofuzzy.learn.training import TrainingData

    layer = paper_controller(dtype=torch.float64)
    g = np.random.default_rng(5)
    x = np.column_stack([g.uniform(-90, 90, 300), g.uniform(0, 10, 300)])
    y, s = g.normal(size=(300, 1)) * 20, g.uniform(0.5, 2.0, 300)
    ridge = 0.05
    a = layer.firing_strengths(torch.tensor(x)).detach().numpy()
    gram = a.T @ (a * s[:, None])
    lam = ridge * np.trace(gram) / a.shape[1]
    theta_0 = layer.singletons.detach().numpy()
    expected = np.linalg.solve(gram + lam * np.eye(a.shape[1]), a.T @ (y * s[:, None]) + lam * theta_0)
    data = TrainingData(torch.tensor(x), torch.tensor(y), torch.tensor(s))
    r, _ = least_squares_consequents(layer, data.inputs, data.targets, data.weights, ridge)
    np.testing.assert_allclose(r.numpy(), expected, rtol=1e-9, atol=1e-9)
    zero = np.linalg.solve(gram + lam * np.eye(a.shape[1]), a.T @ (y * s[:, None]))
    r0, _ = least_squares_consequents(layer, data.inputs, data.targets, data.weights, ridge, prior="zero")
    np.testing.assert_allclose(r0.numpy(), zero, rtol=1e-9, atol=1e-9)
