import math

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from neurofuzzy.fuzzy.equations import manual_gradients, weighted_loss
from neurofuzzy.fuzzy.layer import TSFuzzyLayer, crossing_width
from tests.support import random_layer


def test_shapes_and_parameters():
    layer = TSFuzzyLayer(3, 5, 2)
    assert layer.centres.shape == (5, 3) and layer.widths.shape == (5, 3) and layer.singletons.shape == (5, 2)
    assert sum(p.numel() for p in layer.parameters()) == 2 * 5 * 3 + 2 * 5
    x = torch.randn(7, 3)
    assert layer(x).shape == (7, 2)
    w = layer.firing_strengths(x)
    assert w.shape == (7, 5)
    torch.testing.assert_close(w.sum(-1), torch.ones(7))


def test_matches_direct_formula():
    """Height defuzzification of products of Gaussians, written out directly with math.exp."""
    layer = random_layer(n_rules=4, seed=1)
    x = torch.tensor([[3.0, -7.0], [10.0, 12.0]], dtype=torch.float64)
    a, b, c = layer.centres.tolist(), layer.widths.tolist(), layer.singletons.tolist()
    for row, y in zip(x.tolist(), layer(x).detach().tolist(), strict=True):
        u = [math.prod(math.exp(-((row[m] - a[n][m]) ** 2) / (2 * b[n][m] ** 2)) for m in range(2)) for n in range(4)]
        expected = sum(u[n] * c[n][0] for n in range(4)) / sum(u)
        assert y[0] == pytest.approx(expected, rel=1e-12)
    for row, y in zip(x.tolist(), layer.infer(x).tolist(), strict=True):
        u = [math.prod(math.exp(-((row[m] - a[n][m]) ** 2) / (2 * b[n][m] ** 2)) for m in range(2)) for n in range(4)]
        assert y[0] == pytest.approx(sum(u[n] * c[n][0] for n in range(4)) / sum(u), rel=1e-12)


def test_device_and_dtype_follow_the_module():
    layer = TSFuzzyLayer(2, 3, 1, dtype=torch.float64)
    y = layer(torch.zeros(4, 2, dtype=torch.float32))
    assert y.dtype == torch.float64


def test_rejects_bad_shapes():
    with pytest.raises(ValueError, match=r"\(B, 2\)"):
        TSFuzzyLayer(2, 3, 1)(torch.zeros(4, 3))


def test_width_floor_applied():
    layer = TSFuzzyLayer(2, 3, 1, width_floor=0.25)
    with torch.no_grad():
        layer.widths.fill_(-1.0)
    layer.clamp_widths_()
    assert torch.all(layer.widths == 0.25)


def test_crossing_width_gives_half_membership_midway():
    b = crossing_width(30.0)
    assert math.exp(-(15.0**2) / (2 * b * b)) == pytest.approx(0.5)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_infer_matches_forward(dtype):
    layer = random_layer(dtype=dtype)
    with torch.no_grad():
        layer.centres.add_(torch.randn_like(layer.centres))  # not just the presets
    g = torch.Generator().manual_seed(0)
    x = (torch.rand(2000, 2, generator=g, dtype=dtype) - 0.5) * torch.tensor([400.0, 200.0], dtype=dtype)
    ref = layer(x).detach()
    tol = 1e-9 if dtype == torch.float64 else 2e-3
    assert torch.allclose(layer.infer(x), ref, atol=tol, rtol=0)


extreme = st.floats(min_value=-1e300, max_value=1e300, allow_nan=False, allow_infinity=False)


@settings(max_examples=60, deadline=None)
@given(x0=extreme, x1=extreme, dtype=st.sampled_from([torch.float32, torch.float64]))
def test_extreme_inputs_give_finite_outputs_and_gradients(x0, x1, dtype):
    layer = random_layer(dtype=dtype)
    x = torch.tensor([[x0, x1]], dtype=torch.float64)
    y = layer(x)
    assert torch.isfinite(y).all()
    assert torch.isfinite(layer.firing_strengths(x)).all()
    target = torch.zeros(1, 1, dtype=dtype)
    weighted_loss(y, target).backward()
    for p in layer.parameters():
        assert torch.isfinite(p.grad).all()
    for g in manual_gradients(layer, x, target):
        assert torch.isfinite(g).all()


@pytest.mark.parametrize("shared", [False, True])
def test_two_input_log_firing_is_the_broadcast_formula_and_its_gradient(shared):
    """The two-input Gaussian path of log_firing (one (B, N) slice per input) against the (B, N, M) route it
    replaces in the forward pass, the direct formula, and the gradients of a loss through each."""
    from neurofuzzy.fuzzy.controller_file import paper_controller
    from neurofuzzy.fuzzy.controller_reader import shared_layer

    layer = shared_layer(paper_controller().rulebase) if shared else random_layer(n_rules=6, seed=3)
    layer = layer.double()
    g = torch.Generator().manual_seed(4)
    # inputs over and beyond the universes
    x = torch.stack([torch.rand(50, generator=g, dtype=torch.float64) * 200 - 100,
                     torch.rand(50, generator=g, dtype=torch.float64) * 40 - 5], dim=1)  # fmt: skip
    fast = layer.log_firing(x)
    broadcast = layer.log_firing_from_differences(layer.differences(x))
    torch.testing.assert_close(fast, broadcast, rtol=1e-13, atol=1e-12)
    xc = layer.prepare_input(x).tolist()
    a, b = layer.centres.tolist(), layer.widths.tolist()
    direct = [[-sum((row[m] - a[n][m]) ** 2 / (2 * b[n][m] ** 2) for m in range(2)) for n in range(len(a))]
              for row in xc]  # fmt: skip
    torch.testing.assert_close(fast, torch.tensor(direct, dtype=torch.float64), rtol=1e-12, atol=1e-10)
    grads = []
    for value in (fast, broadcast):
        layer.zero_grad()
        (torch.softmax(value, -1) @ layer.singletons).square().mean().backward(retain_graph=True)
        grads.append([p.grad.clone() for p in layer.parameters()])
    for gf, gb in zip(*grads, strict=True):
        torch.testing.assert_close(gf, gb, rtol=1e-12, atol=1e-12 * (1 + gb.abs().max().item()))
