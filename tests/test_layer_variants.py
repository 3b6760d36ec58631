"""gbell memberships and first-order consequents in both layouts: a hand formula, eq. 17 = autograd (1e-10,
float64, far inputs included), finite differences, and the paper's defaults untouched."""

import itertools
import math

import pytest
import torch

from neurofuzzy.fuzzy.equations import manual_gradients, weighted_loss
from neurofuzzy.fuzzy.gradients import eq17, named_parameter_groups
from neurofuzzy.fuzzy.layer import TSFuzzyLayer
from neurofuzzy.fuzzy.shared_layer import SharedTermLayer
from tests.support import VARIANTS, central_difference, make_layer


def batch(n=300, seed=1, far=True):
    g = torch.Generator().manual_seed(seed)
    x = torch.randn(n, 3, generator=g, dtype=torch.float64) * 1.5
    if far:
        x = torch.cat([x, torch.tensor([[50.0, -80.0, 3.0], [1e4, 2e3, -1e5], [0.0, 0.0, 0.0]], dtype=torch.float64)])
    y = torch.randn(x.shape[0], 2, generator=g, dtype=torch.float64)
    return x, y, torch.rand(x.shape[0], generator=g, dtype=torch.float64)


def autograd(layer, x, y, weights=None):
    layer.zero_grad()
    weighted_loss(layer(x), y, weights).backward()
    return {n: p.grad.clone() for n, p in named_parameter_groups(layer).items()}


def assert_relative_close(actual: dict, expected: dict, rel=1e-10):
    assert actual.keys() == expected.keys()
    for name in expected:
        a, e = actual[name], expected[name]
        scale = e.abs().max().clamp_min(1e-300)
        assert ((a - e).abs() <= rel * scale).all(), (name, ((a - e).abs().max() / scale).item())


def test_defaults_keep_the_paper_layer():
    layer = TSFuzzyLayer(2, 21, 1)
    assert list(layer.state_dict()) == ["centres", "widths", "singletons"]
    assert layer.slopes is None and layer.coefficients is None and "membership" not in repr(layer)


def test_parameter_counts_of_jangs_grid():
    """4 inputs x 2 gbell terms, 16 first-order rules: 24 premise + 80 consequent = 104 parameters (Jang 1993)."""
    table = list(itertools.product(range(2), repeat=4))
    layer = SharedTermLayer([2] * 4, table, 1, constrained=False, membership="gbell", order=1)
    assert sum(p.numel() for p in layer.parameters()) == 104


@pytest.mark.parametrize(("membership", "order", "layout"), VARIANTS)
def test_forward_matches_hand_formula(membership, order, layout):
    layer = make_layer(membership, order, layout)
    x, _, _ = batch(5, far=False)
    a, b = layer.centres.detach(), layer.widths.detach()
    slopes = layer.slopes.detach() if layer.slopes is not None else None
    r = layer.singletons.detach()
    got = layer(x).detach()
    for i in range(x.shape[0]):
        u, f = [], []
        for n in range(layer.n_rules):
            mu = 1.0
            for m in range(3):
                z = (x[i, m].item() - a[n, m].item()) / b[n, m].item()
                bell = 1 / (1 + abs(z) ** (2 * slopes[n, m].item())) if slopes is not None else None
                mu *= math.exp(-z * z / 2) if membership == "gaussian" else bell
            u.append(mu)
            lin = [r[n, k].item() for k in range(2)]
            if order == 1:
                p = layer.coefficients.detach()
                lin = [lin[k] + sum(p[n, m, k].item() * x[i, m].item() for m in range(3)) for k in range(2)]
            f.append(lin)
        for k in range(2):
            expected = sum(un * fn[k] for un, fn in zip(u, f, strict=True)) / sum(u)
            assert got[i, k].item() == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize(("membership", "order", "layout"), VARIANTS)
@pytest.mark.parametrize("weighted", [False, True])
def test_eq17_equals_autograd(membership, order, layout, weighted):
    layer = make_layer(membership, order, layout)
    x, y, w = batch()
    w = w if weighted else None
    manual = eq17(layer, x, y, w)
    assert all(torch.isfinite(g).all() for g in manual.values())
    assert_relative_close(manual, autograd(layer, x, y, w))


def test_eq17_of_the_paper_layer_equals_the_fast_path():
    layer = make_layer("gaussian", 0, "per-rule")
    x, y, w = batch()
    fast = dict(zip(["centres", "widths", "singletons"], manual_gradients(layer, x, y, w), strict=True))
    assert_relative_close(eq17(layer, x, y, w), fast)


def test_gbell_gradient_at_the_centre_is_zero_not_nan():
    layer = make_layer("gbell", 1, "per-rule")
    x = layer.centres.detach()[:1].clone()  # exactly on rule 0's centres
    y = torch.zeros(1, 2, dtype=torch.float64)
    manual, auto = eq17(layer, x, y), autograd(layer, x, y)
    assert manual["centres"][0].abs().max() == 0 and auto["centres"][0].abs().max() == 0
    assert_relative_close(manual, auto)


@pytest.mark.parametrize("layout", ["per-rule", "shared"])
def test_gbell_first_order_matches_finite_differences(layout):
    layer = make_layer("gbell", 1, layout)
    x, y, _ = batch(40, far=False)
    manual = eq17(layer, x, y)
    h = 1e-5
    for name, p in named_parameter_groups(layer).items():
        flat, grad = p.data.view(-1), manual[name].view(-1)
        for i in range(0, flat.numel(), 3):
            numeric = central_difference(layer, flat, i, x, y, h)
            assert grad[i].item() == pytest.approx(numeric, rel=1e-5, abs=1e-8), (name, i)


@pytest.mark.parametrize(("membership", "order", "layout"), VARIANTS)
def test_infer_equals_forward_and_float32_far_inputs_stay_finite(membership, order, layout):
    layer = make_layer(membership, order, layout, dtype=torch.float32)
    x = torch.tensor([[0.1, 0.2, -0.3], [1e7, -1e7, 1e7], [1e30, 0.0, 0.0]])
    y = layer(x)
    assert torch.isfinite(y).all()
    torch.testing.assert_close(layer.infer(x), y.detach())


def test_constraints_refuse_gbell_and_slopes_have_a_floor():
    with pytest.raises(ValueError, match="Gaussian"):
        SharedTermLayer([2], [[0], [1]], 1, universes=[(0.0, 1.0)], membership="gbell")
    layer = make_layer("gbell", 0, "per-rule")
    with torch.no_grad():
        layer.slopes[0, 0] = -1.0
    layer.clamp_widths_()
    assert layer.slopes.min() >= 0.5
    with pytest.raises(ValueError, match="flat_parameters"):
        make_layer("gaussian", 1, "shared").flat_parameters()
    with pytest.raises(ValueError, match="membership"):
        TSFuzzyLayer(2, 3, 1, membership="triangle")
    with pytest.raises(ValueError, match="order"):
        TSFuzzyLayer(2, 3, 1, order=2)


@pytest.mark.parametrize(("membership", "order"), [("gbell", 0), ("gaussian", 1)])
def test_formats_without_slopes_or_linear_consequents_refuse_clearly(tmp_path, membership, order):
    from neurofuzzy.export.system import describe
    from neurofuzzy.fuzzy.controller_file import paper_controller, save_controller

    layer = make_layer(membership, order, "per-rule", n_outputs=1)
    with pytest.raises(ValueError, match=r"controller\.json with a rule table holds Gaussian, zero-order"):
        save_controller(layer, tmp_path / "c.json", rulebase=paper_controller().rulebase)
    layer.rulebase = paper_controller().rulebase
    with pytest.raises(ValueError, match=r"\.fis/\.fll export holds Gaussian"):
        describe(layer)  # the Table-1 description; layer_system describes any variant
    assert list(tmp_path.iterdir()) == []
