"""The shared-term layer: forward = a per-rule layer with tied parameters, eq. 17 per term = autograd, and the
strong-partition constraints after every kind of update."""


import math

import pytest
import torch

from neurofuzzy.fuzzy.controller_file import build_controller, paper_controller
from neurofuzzy.fuzzy.layer import TSFuzzyLayer, crossing_width
from neurofuzzy.fuzzy.shared_layer import (
    PartitionConstraints,
    SharedTermLayer,
    crossing_memberships,
    eq17_gradients,
    project_partition_,
)
from neurofuzzy.learn.training import TrainConfig, Trainer, TrainingData


def perturbed_shared(seed: int = 0, constrained: bool = True) -> SharedTermLayer:
    layer = build_controller("shared", constrained, dtype=torch.float64)
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        layer.term_centres.add_(torch.randn(layer.term_centres.shape, generator=g, dtype=torch.float64) * 3)
        layer.term_widths.mul_(1 + 0.3 * torch.rand(layer.term_widths.shape, generator=g, dtype=torch.float64))
        layer.singletons.add_(torch.randn(layer.singletons.shape, generator=g, dtype=torch.float64) * 10)
    layer.constrain_()
    return layer


def tied_per_rule(shared: SharedTermLayer) -> TSFuzzyLayer:
    """A per-rule layer whose every rule holds a copy of its cell's shared terms (built by hand, not by expand)."""
    per_rule = paper_controller(dtype=torch.float64)
    base = shared.rulebase
    with torch.no_grad():
        for n, row in enumerate(base.rule_term_indices()):
            for m, j in enumerate(row):
                k = shared.offsets[m] + j
                per_rule.centres[n, m] = shared.term_centres[k]
                per_rule.widths[n, m] = shared.term_widths[k]
        per_rule.singletons.copy_(shared.singletons)
    return per_rule


def inputs(n: int = 500, seed: int = 1, far: bool = True) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    x = torch.rand(n, 2, generator=g, dtype=torch.float64) * torch.tensor([200.0, 40.0]) - torch.tensor([100.0, 5.0])
    if far:  # far from every centre: the log-domain softmax must keep everything finite and exact
        x = torch.cat([x, torch.tensor([[1e4, -3e3], [-5e5, 2e5], [1e7, 1e7], [300.0, 0.0]], dtype=torch.float64)])
    return x


def test_forward_equals_per_rule_layer_with_tied_parameters():
    shared = perturbed_shared()
    per_rule = tied_per_rule(shared)
    x = inputs()
    torch.testing.assert_close(shared(x), per_rule(x), rtol=0, atol=1e-12)
    torch.testing.assert_close(shared.infer(x), per_rule(x), rtol=0, atol=1e-12)
    assert torch.isfinite(shared(x)).all()


def test_expand_matches_the_layer_for_a_batch_of_candidates():
    shared = perturbed_shared()
    theta = torch.stack([shared.flat_parameters(), perturbed_shared(5).flat_parameters()])  # (2, 41)
    assert theta.shape == (2, 41) and shared.n_flat == 41
    c, w, s = shared.expand(theta)
    assert c.shape == (2, 21, 2) and s.shape == (2, 21, 1)
    x = inputs(100, far=False)
    for p in range(2):
        shared.load_flat_(theta[p])
        per_rule = TSFuzzyLayer(2, 21, 1, dtype=torch.float64)
        with torch.no_grad():
            per_rule.centres.copy_(c[p]), per_rule.widths.copy_(w[p]), per_rule.singletons.copy_(s[p])
        torch.testing.assert_close(shared(x), per_rule(x), rtol=0, atol=1e-12)


@pytest.mark.parametrize("weighted", [False, True])
def test_eq17_summed_per_term_equals_autograd(weighted):
    shared = perturbed_shared(2)
    x = inputs(800)
    g = torch.Generator().manual_seed(3)
    y = torch.randn(len(x), 1, generator=g, dtype=torch.float64) * 60
    w = torch.rand(len(x), generator=g, dtype=torch.float64) + 0.5 if weighted else None
    manual = eq17_gradients(shared, x, y, w)
    per_sample = 0.5 * (shared(x) - y).square().sum(-1)
    loss = (per_sample * w if weighted else per_sample).mean()
    auto = torch.autograd.grad(loss, [shared.term_centres, shared.term_widths, shared.singletons])
    for mine, ref in zip(manual, auto, strict=True):
        torch.testing.assert_close(mine, ref, rtol=0, atol=1e-10)
    assert manual[0].abs().max() > 1e-6  # not trivially zero


def test_gradient_of_a_term_is_the_sum_over_its_rules():
    """A hand check of the scatter: term EZ of theta_obs is used by rules 4, 11 and 18 (one per d_obs row)."""
    shared = perturbed_shared(4)
    per_rule = tied_per_rule(shared)
    x = inputs(300, far=False)
    y = torch.zeros(len(x), 1, dtype=torch.float64)
    d_terms = eq17_gradients(shared, x, y)[0]
    d_rules = eq17_gradients(per_rule, x, y)[0]
    ez = shared.offsets[0] + 3
    assert d_terms[ez].item() == pytest.approx(float(d_rules[[3, 10, 17], 0].sum()), abs=1e-12)


def guaranteed_constraints_hold(layer: SharedTermLayer) -> bool:
    """Checked by hand, not only by constraint_violations: edges, ordered centres with the minimum gap, width
    floor and every pair of neighbours crossing at >= 0.0625."""
    ok = True
    for m, c in enumerate(layer.constraints):
        s = layer.term_slice(m)
        a, b = layer.term_centres.detach()[s], layer.term_widths.detach()[s]
        ok &= a[0].item() == c.lo and a[-1].item() == c.hi
        ok &= bool((a[1:] - a[:-1]).min() >= c.min_gap - 1e-9) and bool(b.min() >= layer.width_floor)
        ok &= bool(crossing_memberships(a, b).min() >= 0.0625 - 1e-9)
    ok &= layer.constraint_violations() == []
    return ok


def demos(n: int = 2000) -> TrainingData:
    g = torch.Generator().manual_seed(7)
    x = torch.rand(n, 2, generator=g, dtype=torch.float64) * torch.tensor([180.0, 30.0]) - torch.tensor([90.0, 0.0])
    y = (-2.0 * x[:, :1] + 200 * torch.exp(-x[:, 1:] / 5)).clamp(-135, 135)  # pushes terms to move
    return TrainingData(x, y)


@pytest.mark.parametrize("method", ["manual", "autograd", "hybrid"])
def test_constraints_hold_after_every_update_of_each_method(method):
    layer = build_controller("shared", True, dtype=torch.float64)
    cfg = TrainConfig(method=method, epochs=3, batch_size=256, lr=5.0, gamma_a=20.0, gamma_b=20.0, patience=5)
    trainer = Trainer(layer, cfg)
    original_step = trainer.optimizer.step
    checked = []

    def step_then_check(*args, **kwargs):  # the trainer constrains right after the step: check the step before
        out = original_step(*args, **kwargs)
        checked.append(not guaranteed_constraints_hold(layer))
        return out

    trainer.optimizer.step = step_then_check
    data = demos()
    before = layer.flat_parameters()
    trainer.train_epoch(data)
    assert guaranteed_constraints_hold(layer)
    assert any(checked), "these rates must push the terms out of the partition, or the test shows nothing"
    trainer.fit(data, demos(500))
    assert guaranteed_constraints_hold(layer)
    assert not torch.equal(before, layer.flat_parameters())


def test_unconstrained_layer_moves_freely():
    layer = build_controller("shared", False, dtype=torch.float64)
    trainer = Trainer(layer, TrainConfig(method="autograd", epochs=2, lr=5.0))
    trainer.fit(demos())
    assert layer.term_centres[0].item() != -90.0  # the edge term left the edge
    assert layer.constraint_violations() != []  # measured against the partition it is not held to


def test_projection_of_a_batch_is_feasible_and_idempotent():
    c = PartitionConstraints.for_universe(-90.0, 90.0, 7, min_crossing=0.25)
    g = torch.Generator().manual_seed(0)
    noise = torch.randn(200, 7, generator=g, dtype=torch.float64) * 8
    centres = torch.linspace(-90, 90, 7, dtype=torch.float64) + noise
    centres[:50] = torch.rand(50, 7, generator=g, dtype=torch.float64) * 400 - 200  # wild ones too
    widths = torch.rand(200, 7, generator=g, dtype=torch.float64) * 80
    project_partition_(centres, widths, c)
    assert (centres[:, 0] == -90).all() and (centres[:, -1] == 90).all()
    assert ((centres[:, 1:] - centres[:, :-1]) >= 7.5 - 1e-9).all()
    crossing = crossing_memberships(centres, widths)
    assert (crossing >= 0.25 - 1e-12).all()  # the coverage floor asked for
    gaps = centres[:, 1:] - centres[:, :-1]
    balanced = (gaps.amax(1) / gaps.amin(1)) < 2.0  # where the bounds are feasible, the upper one holds too
    assert balanced.any() and (crossing[balanced] <= 0.735 + 1e-3).all()
    again_c, again_w = centres.clone(), widths.clone()
    project_partition_(again_c, again_w, c)
    assert torch.equal(again_c, centres) and torch.equal(again_w, widths)


def test_project_flat_candidates():
    layer = build_controller("shared", True, dtype=torch.float64)
    theta = layer.flat_parameters().repeat(4, 1)
    theta[:, :20] += torch.randn(4, 20, dtype=torch.float64) * 20
    layer.project_(theta)
    for p in range(4):
        layer.load_flat_(theta[p])
        assert guaranteed_constraints_hold(layer)


def test_width_bounds_give_the_documented_crossings():
    """Equal neighbours at the lowest and highest allowed widths cross at 0.25 (a pair floor of 0.25, shared
    equally on a tie) and 0.735 (1.5 times the width at which they cross at 0.5); without the pair floor the
    lowest would cross at 0.0625 (0.5 times)."""
    c = PartitionConstraints.for_universe(0.0, 30.0, 3, min_crossing=0.25)
    centres = torch.tensor([0.0, 15.0, 30.0], dtype=torch.float64)
    lower, upper = c.width_bounds(centres, 0.1)
    assert crossing_memberships(centres, lower).tolist() == pytest.approx([0.25, 0.25], rel=1e-12)
    assert crossing_memberships(centres, upper).tolist() == pytest.approx([0.5 ** (1 / 2.25)] * 2, rel=1e-12)
    assert pytest.approx(0.735, abs=1e-3) == 0.5 ** (1 / 2.25)
    assert lower[1].item() == pytest.approx(15.0 / (2 * math.sqrt(2 * math.log(4))), rel=1e-12)
    bare = PartitionConstraints.for_universe(0.0, 30.0, 3, min_crossing=0.0)
    lower0, _ = bare.width_bounds(centres, 0.1)
    assert crossing_memberships(centres, lower0).tolist() == pytest.approx([0.0625, 0.0625], rel=1e-12)
    assert lower0[1].item() == pytest.approx(0.5 * crossing_width(15.0), rel=1e-12)


def test_pair_floor_widens_the_term_with_the_farther_neighbour_not_a_narrow_end_term():
    """d_obs as the default run leaves it: S narrow at the edge, M at the minimum gap, L far. The pair floor
    (coverage >= 0.25) never asks S to widen; theta_obs's SL and ML, 64 deg apart at their lowest widths (the
    default run's 0.0625 crossing), are both raised, to a crossing of exactly 0.25."""
    c = PartitionConstraints.for_universe(0.0, 30.0, 3, min_crossing=0.25)
    centres = torch.tensor([[0.0, 3.75, 30.0]], dtype=torch.float64)
    widths = torch.tensor([[1.2245, 5.5737, 14.553]], dtype=torch.float64)
    project_partition_(centres, widths, c)
    assert widths[0, 0].item() == 1.2245  # S is left as it is
    assert crossing_memberships(centres, widths).min().item() >= 0.25 - 1e-12
    t = PartitionConstraints.for_universe(-90.0, 90.0, 7, min_crossing=0.25)
    centres = torch.tensor([[-90.0, -71.82, -8.05, 11.24, 31.30, 65.78, 90.0]], dtype=torch.float64)
    widths = torch.tensor([[11.58, 13.54, 13.54, 6.87, 10.98, 15.43, 15.40]], dtype=torch.float64)
    assert crossing_memberships(centres, widths)[0, 1].item() == pytest.approx(0.0625, abs=1e-3)
    project_partition_(centres, widths, t)
    crossing = crossing_memberships(centres, widths)[0]
    assert crossing.min().item() >= 0.25 - 1e-12 and crossing[1].item() == pytest.approx(0.25, rel=1e-9)
    assert widths[0, 1].item() == pytest.approx(widths[0, 2].item(), rel=1e-12)  # a tie: shared equally


def test_presets_are_feasible_and_state_dict_round_trips():
    layer = build_controller("shared", True, dtype=torch.float64)
    assert layer.constraint_violations() == []
    other = perturbed_shared()
    other.load_state_dict(layer.state_dict())
    torch.testing.assert_close(other(inputs()), layer(inputs()), rtol=0, atol=0)
    assert set(layer.state_dict()) == {"term_centres", "term_widths", "singletons"}


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_dtype_follows_the_module(dtype):
    layer = build_controller("shared", True, dtype=torch.float64).to(dtype)
    assert layer.centres.dtype == dtype and layer(inputs(10)).dtype == dtype
    assert torch.isfinite(layer.infer(inputs(10))).all()
