"""--final-min-crossing's projection (neurofuzzy/learn/floor_projection.py): the floor is reached, the premises are
the plain projection's, and the consequents are the weighted least-squares fit to the outputs before it."""

import copy

import torch

from neurofuzzy.fuzzy.controller_file import build_controller
from neurofuzzy.fuzzy.interpretability import interpretability_report
from neurofuzzy.learn.floor_projection import project_onto_crossing_floor_


def narrowed_table_1():
    """Table 1 with narrowed theta_obs terms (coverage about 0.2) and its singletons halved and perturbed (well
    inside the output universe, so the re-solve clips none), float64."""
    layer = build_controller("shared", True, dtype=torch.float64)
    gen = torch.Generator().manual_seed(0)
    with torch.no_grad():
        layer.term_widths[:7] *= 0.7
        layer.singletons.mul_(0.5).add_(5 * torch.randn(layer.singletons.shape, generator=gen, dtype=torch.float64))
        layer.constrain_()
    return layer


def states_and_weights(n=4000):
    gen = torch.Generator().manual_seed(1)
    theta = 180 * torch.rand(n, generator=gen, dtype=torch.float64) - 90
    d = 30 * torch.rand(n, generator=gen, dtype=torch.float64)
    weights = 0.5 + torch.rand(n, generator=gen, dtype=torch.float64)
    return torch.stack([theta, d], 1), weights


def plain_projection(layer, floor):
    """A copy of ``layer`` projected onto ``floor`` by the layer's own constraints only (no re-solve)."""
    plain = copy.deepcopy(layer)
    plain.set_min_crossing(floor)
    plain.constrain_()
    return plain


def coverage(layer):
    return {k: v["coverage"] for k, v in interpretability_report(layer)["inputs"].items()}


def test_the_floor_is_reached_and_the_resolved_consequents_fit_the_surface_before_better():
    layer = narrowed_table_1()
    assert coverage(layer)["theta_obs"] < 0.3
    x, w = states_and_weights()
    surface = layer(x).detach()
    plain = plain_projection(layer, 0.45)

    change = project_onto_crossing_floor_(layer, 0.45, x, w)

    assert all(c >= 0.45 - 1e-4 for c in coverage(layer).values()), coverage(layer)
    # the premises are the plain projection's; only the consequents differ
    torch.testing.assert_close(layer.term_centres, plain.term_centres, rtol=0, atol=1e-12)
    torch.testing.assert_close(layer.term_widths, plain.term_widths, rtol=0, atol=1e-12)
    assert change["resolved_rms"] < 0.8 * change["projected_rms"]
    assert change["projected_rms"] > 0.5  # the projection did move the surface (degrees)
    # the reported rms is the weighted rms of the two layers' outputs, computed here independently
    plain_rms = float(((w * (plain(x).detach() - surface).squeeze(1) ** 2).sum() / w.sum()).sqrt())
    assert abs(change["projected_rms"] - plain_rms) < 1e-9


def test_the_resolved_consequents_are_the_weighted_least_squares_optimum():
    """At the optimum the autograd gradient of sum w (y - y_before)^2 with respect to every singleton vanishes
    (relative to the gradient at the plain projection's singletons)."""
    layer = narrowed_table_1()
    x, w = states_and_weights()
    surface = layer(x).detach()
    plain = plain_projection(layer, 0.45)
    project_onto_crossing_floor_(layer, 0.45, x, w)

    def gradient(model):
        model.zero_grad()
        ((model(x) - surface).square().squeeze(1) * w).sum().backward()
        return model.singletons.grad.clone()

    assert layer.singletons.detach().abs().max() < 134  # none clipped, which would move the optimum
    g_resolved, g_plain = gradient(layer), gradient(plain)
    assert g_resolved.abs().max() < 1e-5 * g_plain.abs().max()


def test_a_controller_already_on_the_floor_is_left_exactly_as_it_was():
    layer = build_controller("shared", True, dtype=torch.float64)  # Table 1: coverage 0.5 on both inputs
    before = copy.deepcopy(layer.state_dict())
    x, w = states_and_weights(500)
    assert project_onto_crossing_floor_(layer, 0.4, x, w) is None
    for name, value in layer.state_dict().items():
        assert torch.equal(value, before[name]), name
