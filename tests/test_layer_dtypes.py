"""float16 / bfloat16 layers (issue 15): parameters kept in 16 bits, computed in float32, output in their dtype.

The reference is numpy in float64 on the layer's own (already rounded) parameters, so the only error left is
the final rounding of the output to the dtype: at most half a unit in the last place."""

import copy

import numpy as np
import pytest
import torch

from neurofuzzy.fuzzy.controller_file import build_controller
from neurofuzzy.fuzzy.gradients import eq17, named_parameter_groups
from neurofuzzy.fuzzy.layer import INPUT_LIMIT, compute_dtype
from neurofuzzy.fuzzy.shared_layer import eq17_gradients, parameter_groups
from neurofuzzy.world.evaluation import evaluate_controller
from neurofuzzy.world.scenarios import canonical_scenario
from tests.support import VARIANTS, make_layer

LOW = [torch.float16, torch.bfloat16]
LAYOUTS = ["per-rule", "shared"]


def inputs() -> torch.Tensor:
    """``(B, 2)`` float32: a grid over both universes and a little beyond them."""
    theta, d = torch.meshgrid(torch.linspace(-90, 90, 19), torch.linspace(0, 30, 11), indexing="ij")
    grid = torch.stack([theta.reshape(-1), d.reshape(-1)], dim=-1)
    return torch.cat([grid, torch.tensor([[-200.0, 100.0], [150.0, -40.0], [0.0, 0.0]])])


#: Far beyond float16's range (and the clip): there float32's own rounding of log u (~1e6 and more) shapes the
#: output, so these are compared with the float32 layer of the same parameters, not with float64.
FAR = torch.tensor([[1e4, -1e4], [-3e4, 50.0], [1e30, 5.0], [3.0, -1e30], [float("inf"), 0.0]])


def numpy_output(layer, x: torch.Tensor) -> np.ndarray:
    """y = sum_n u_n c_n / sum_n u_n with Gaussian products, in float64 numpy (inputs clipped as the layer does)."""
    a = layer.centres.detach().double().numpy()  # (N, M)
    b = layer.widths.detach().double().numpy()
    c = layer.singletons.detach().double().numpy()  # (N, K)
    xs = np.clip(x.double().numpy(), -INPUT_LIMIT, INPUT_LIMIT)
    log_u = -0.5 * (((xs[:, None, :] - a) / b) ** 2).sum(axis=-1)  # (B, N)
    u = np.exp(log_u - log_u.max(axis=1, keepdims=True))
    return (u @ c) / u.sum(axis=1, keepdims=True)


def half_ulp_close(y: torch.Tensor, ref: np.ndarray, dtype: torch.dtype) -> np.ndarray:
    """Where ``y`` is within half a unit in the last place of ``dtype`` of ``ref`` (plus float32's own error)."""
    err = np.abs(y.double().numpy() - ref)
    return err <= 0.5 * torch.finfo(dtype).eps * np.abs(ref) * 1.01 + 1e-4


@pytest.mark.parametrize("dtype", LOW)
@pytest.mark.parametrize("layout", LAYOUTS)
def test_16_bit_layer_matches_float64_numpy_to_its_rounding(dtype, layout):
    layer = build_controller(layout, dtype=torch.float32).to(dtype)
    assert layer.singletons.dtype == dtype and compute_dtype(dtype) == torch.float32
    x = inputs()
    ref = numpy_output(layer, x)
    for y in (layer(x), layer.infer(x), layer(x.to(dtype))):
        assert y.dtype == dtype and torch.isfinite(y).all()
        ok = half_ulp_close(y.detach(), ref, dtype)
        assert ok.all(), (y.detach()[~torch.from_numpy(ok)][:3], ref[~ok][:3])
    far = layer(FAR)
    wide = copy.deepcopy(layer).to(torch.float32)(FAR).detach().double().numpy()
    assert far.dtype == dtype and torch.isfinite(far).all()
    assert half_ulp_close(far.detach(), wide, dtype).all()


@pytest.mark.parametrize("dtype", LOW)
def test_16_bit_layer_is_built_directly_and_trains(dtype):
    layer = build_controller("shared", dtype=dtype)  # constructed in 16 bits, not converted
    x = inputs()[:-4]
    y_target = torch.zeros(len(x), 1)
    out = layer(x)
    loss = 0.5 * (out.float() - y_target).square().sum(-1).mean()
    loss.backward()
    manual = eq17_gradients(layer, x, y_target)
    for p, g in zip(parameter_groups(layer), manual, strict=True):
        assert p.grad.dtype == dtype and g.dtype == dtype
        assert torch.isfinite(p.grad).all() and torch.isfinite(g).all()
        scale = p.grad.double().abs().max()
        assert (g.double() - p.grad.double()).abs().max() <= 4 * torch.finfo(dtype).eps * scale


@pytest.mark.parametrize(("membership", "order", "layout"), VARIANTS)
def test_every_variant_runs_in_float16(membership, order, layout):
    wide = make_layer(membership, order, layout, dtype=torch.float32)
    half = copy.deepcopy(wide).to(torch.float16)
    rounded = copy.deepcopy(half).to(torch.float32)  # the same 16-bit parameters, computed in float32
    # Order 1's output grows with x (y = p . x + r): far inputs would leave float16's range by design.
    x = torch.tensor([[0.1, 0.2, -0.3], [1.5, -2.0, 0.7], [1e7 if order == 0 else 40.0, -30.0, 20.0]])
    y = half(x)
    assert y.dtype == torch.float16 and torch.isfinite(y).all()
    ref = rounded(x).detach()
    assert ((y.float() - ref).abs() <= 2 ** -11 * ref.abs() * 1.01 + 1e-4).all()
    grads = eq17(half, x[:2], torch.zeros(2, 2))  # (a width's gradient at 1e6 is ~1e12: beyond float16)
    assert all(g.dtype == torch.float16 and torch.isfinite(g).all() for g in grads.values())
    assert grads.keys() == named_parameter_groups(half).keys()


def test_a_float16_controller_drives_like_the_float32_one():
    wide = build_controller("per-rule", dtype=torch.float32)
    m32 = evaluate_controller(wide, canonical_scenario())
    m16 = evaluate_controller(copy.deepcopy(wide).to(torch.float16), canonical_scenario())
    assert m16["success_rate"] == m32["success_rate"] == 1.0
    assert m16["mean_path_ratio"] == pytest.approx(m32["mean_path_ratio"], abs=1e-2)
