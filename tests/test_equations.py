import math

import pytest
import torch

from neurofuzzy.fuzzy.controller_file import paper_controller
from neurofuzzy.fuzzy.equations import (
    LearningRates,
    batch_update_,
    manual_gradients,
    online_epoch_,
    weighted_loss,
)
from neurofuzzy.fuzzy.layer import TSFuzzyLayer
from tests.support import central_difference, mapping_samples, random_layer


def autograd_gradients(layer, x, y_target, weights=None):
    layer.zero_grad()
    weighted_loss(layer(x), y_target, weights).backward()
    return layer.centres.grad.clone(), layer.widths.grad.clone(), layer.singletons.grad.clone()


def assert_relative_close(actual, expected, rel=1e-10):
    for a, e in zip(actual, expected, strict=True):
        scale = e.abs().max().clamp_min(1e-300)
        assert ((a - e).abs() <= rel * (e.abs() + scale)).all(), ((a - e).abs().max() / scale).item()


@pytest.mark.parametrize("seed", range(6))
def test_manual_gradients_equal_autograd(seed):
    layer = random_layer(n_inputs=2 + seed % 2, n_rules=5 + 3 * seed, n_outputs=1 + seed % 3, seed=seed)
    g = torch.Generator().manual_seed(100 + seed)
    x = torch.randn(257, layer.n_inputs, generator=g, dtype=torch.float64) * 40
    y = torch.randn(257, layer.n_outputs, generator=g, dtype=torch.float64) * 60
    weights = torch.rand(257, generator=g, dtype=torch.float64) if seed % 2 else None
    assert_relative_close(manual_gradients(layer, x, y, weights), autograd_gradients(layer, x, y, weights))


def test_manual_gradients_equal_autograd_far_from_every_centre():
    layer = random_layer(seed=7)
    g = torch.Generator().manual_seed(7)
    far = torch.randn(64, 2, generator=g, dtype=torch.float64) * 1e3
    near = torch.randn(64, 2, generator=g, dtype=torch.float64) * 30
    x = torch.cat([far, near, far[:8] * 50])
    y = torch.randn(x.shape[0], 1, generator=g, dtype=torch.float64) * 50
    manual = manual_gradients(layer, x, y)
    auto = autograd_gradients(layer, x, y)
    assert all(torch.isfinite(t).all() for t in manual)
    assert_relative_close(manual, auto)


def test_manual_gradients_match_finite_differences():
    layer = random_layer(n_rules=6, seed=3)
    g = torch.Generator().manual_seed(3)
    x = torch.randn(50, 2, generator=g, dtype=torch.float64) * 30
    y = torch.randn(50, 1, generator=g, dtype=torch.float64) * 40
    manual = manual_gradients(layer, x, y)
    h = 1e-4  # central differences: truncation ~h^2, rounding ~eps * V / h
    for param, grad in zip((layer.centres, layer.widths, layer.singletons), manual, strict=True):
        scale = grad.abs().max().item()
        flat = param.data.view(-1)
        for i in range(flat.numel()):
            numeric = central_difference(layer, flat, i, x, y, h)
            assert grad.view(-1)[i].item() == pytest.approx(numeric, rel=1e-5, abs=1e-6 * scale)


def make_layer(centres, widths, singletons):
    layer = TSFuzzyLayer(len(centres[0]), len(centres), len(singletons[0]), dtype=torch.float64)
    with torch.no_grad():
        layer.centres.copy_(torch.tensor(centres))
        layer.widths.copy_(torch.tensor(widths))
        layer.singletons.copy_(torch.tensor(singletons))
    return layer


def test_one_rule_by_hand():
    # One rule: y = c whatever x, so dV/dc = c - y_d and the antecedent gradients vanish (c - y = 0).
    layer = make_layer([[1.0]], [[2.0]], [[2.0]])
    d_a, d_b, d_c = manual_gradients(layer, torch.tensor([[3.0]]), torch.tensor([[0.5]]))
    assert d_c.item() == pytest.approx(1.5)
    assert d_a.item() == 0.0 and d_b.item() == 0.0


def test_two_rules_by_hand():
    # a = (0, 2), b = (1, 1), c = (0, 10); x = 0.5, y_d = 1.
    x, yd = 0.5, 1.0
    u1, u2 = math.exp(-0.5 * 0.5**2), math.exp(-0.5 * 1.5**2)
    w1, w2 = u1 / (u1 + u2), u2 / (u1 + u2)
    y = 10 * w2
    e = y - yd
    expected_c = [e * w1, e * w2]
    expected_a = [e * w1 * (0 - y) * (x - 0), e * w2 * (10 - y) * (x - 2)]
    expected_b = [e * w1 * (0 - y) * (x - 0) ** 2, e * w2 * (10 - y) * (x - 2) ** 2]
    layer = make_layer([[0.0], [2.0]], [[1.0], [1.0]], [[0.0], [10.0]])
    d_a, d_b, d_c = manual_gradients(layer, torch.tensor([[x]]), torch.tensor([[yd]]))
    assert d_a.view(-1).tolist() == pytest.approx(expected_a, rel=1e-12)
    assert d_b.view(-1).tolist() == pytest.approx(expected_b, rel=1e-12)
    assert d_c.view(-1).tolist() == pytest.approx(expected_c, rel=1e-12)


def rmse(layer, x, y):
    with torch.no_grad():
        return (layer(x) - y).square().mean().sqrt().item()


RATES = LearningRates(centres=0.5, widths=0.2, singletons=2.0)


def test_online_rule_fits_a_smooth_mapping():
    layer = paper_controller(dtype=torch.float64)
    x, y = mapping_samples(500, seed=1)
    x_test, y_test = mapping_samples(2000, seed=2)
    start = rmse(layer, x_test, y_test)
    losses = []
    for epoch in range(6):
        order = torch.randperm(len(x), generator=torch.Generator().manual_seed(epoch))
        online_epoch_(layer, x, y, RATES, order=order)
        losses.append(rmse(layer, x, y))
    final = rmse(layer, x_test, y_test)
    assert start > 30.0  # the paper's table is far from this mapping (37 degrees)
    assert final < 3.0, final  # measured: 0.8 degrees RMSE on held-out points (1.4 with 1500 samples)
    assert torch.isfinite(layer.widths).all() and (layer.widths >= layer.width_floor).all()


def test_batch_rule_fits_a_smooth_mapping_and_loss_decreases():
    layer = paper_controller(dtype=torch.float64)
    x, y = mapping_samples(500, seed=1)
    x_test, y_test = mapping_samples(2000, seed=2)
    small = LearningRates(centres=0.5, widths=0.2, singletons=1.0)
    losses = []
    for _ in range(600):
        losses.append(weighted_loss(layer(x), y).item())
        batch_update_(layer, x, y, small)
    assert all(b < a for a, b in zip(losses[:50], losses[1:51], strict=False)), "loss must decrease"
    assert losses[-1] < 0.05 * losses[0]
    final = rmse(layer, x_test, y_test)
    assert final < 3.0, final  # measured: 1.2 degrees RMSE on held-out points after 600 full-batch steps
