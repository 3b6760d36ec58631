"""The default run's speed-ups (issue 19, goal 1) do what they say: the same results from less work."""

from __future__ import annotations

import io

import numpy as np
import torch

from neurofuzzy.fuzzy.controller_file import paper_controller
from neurofuzzy.fuzzy.universes import sensor_controller, sensor_reach
from neurofuzzy.learn.pipeline import _parameter_key
from neurofuzzy.learn.safety_phase import validation_collisions
from neurofuzzy.views.tensorboard import _render_once, render_figure
from neurofuzzy.world.evaluation import run_controller
from neurofuzzy.world.navigation import DEFAULT_CONFIG
from neurofuzzy.world.scenarios import generate_scenarios


def _inputs(n: int = 500) -> torch.Tensor:
    g = torch.Generator().manual_seed(3)
    theta = torch.rand(n, generator=g, dtype=torch.float64) * 200 - 100  # beyond the universe on both sides
    d = torch.rand(n, generator=g, dtype=torch.float64) * 35
    return torch.stack([theta, d], dim=-1)


def test_frozen_infer_is_the_forward_pass_for_both_layouts():
    x = _inputs()
    for layer in (paper_controller().double(), sensor_controller("shared", True, sensor_reach(DEFAULT_CONFIG))):
        layer = layer.double()
        with torch.no_grad():
            expected = layer(x)  # the autograd path: (B, N, M) broadcasts and a softmax
        torch.testing.assert_close(layer.frozen_infer()(x), expected, rtol=1e-12, atol=1e-10)


def test_frozen_infer_keeps_the_parameters_it_was_made_with():
    layer = paper_controller().double()
    x = _inputs(50)
    frozen = layer.frozen_infer()
    before = layer.infer(x)
    with torch.no_grad():
        layer.singletons.add_(30.0)  # every output moves by +30 (the weights sum to 1)
    torch.testing.assert_close(layer.infer(x), before + 30.0)
    torch.testing.assert_close(frozen(x), before)


def test_parameter_key_tells_values_apart():
    a, b = paper_controller().double(), paper_controller().double()
    assert _parameter_key(a) == _parameter_key(b)
    with torch.no_grad():
        b.widths[0, 0] = torch.nextafter(b.widths[0, 0], torch.tensor(np.inf, dtype=torch.float64))  # one ulp
    assert _parameter_key(a) != _parameter_key(b)
    assert _parameter_key(a) != _parameter_key(paper_controller().float())  # same values, other dtype


def test_validation_collisions_from_a_drive_already_made():
    layer = paper_controller().double()
    suite = generate_scenarios(20, seed=5)
    result = run_controller(layer, suite, DEFAULT_CONFIG)
    again = validation_collisions(None, suite, DEFAULT_CONFIG, result=result)
    assert again == validation_collisions(layer, suite, DEFAULT_CONFIG)
    assert again["collisions"] == int((result.outcome == 2).sum())


def _figure():
    from matplotlib.figure import Figure

    fig = Figure(figsize=(3.0, 2.0), layout="constrained")
    ax = fig.add_subplot()
    ax.plot([0, 1, 2], [0, 1, 4], label="a line")
    ax.set_xlabel("x (units)")
    ax.set_ylabel("y (units)")
    ax.legend()
    return fig


def _close_share(a: np.ndarray, b: np.ndarray, dy: int, dx: int) -> float:
    """Share of pixels of ``a`` (3, H, W) within 8 levels of ``b`` shifted by (dy, dx), over the overlap."""
    h, w = a.shape[1:]
    a = a[:, max(dy, 0) : h + min(dy, 0), max(dx, 0) : w + min(dx, 0)].astype(int)
    b = b[:, max(-dy, 0) : h + min(-dy, 0), max(-dx, 0) : w + min(-dx, 0)].astype(int)
    return float((np.abs(a - b) <= 8).all(axis=0).mean())


def test_render_figure_cuts_what_savefig_gives():
    from matplotlib.image import imread

    buffer = io.BytesIO()
    _figure().savefig(buffer, format="png", dpi=60, facecolor="auto", bbox_inches="tight", pad_inches=0.08)
    buffer.seek(0)
    saved = (imread(buffer, format="png")[..., :3] * 255).round().astype(np.uint8).transpose(2, 0, 1)
    fig = _figure()
    assert _render_once(_figure(), 60, True) is not None  # this figure takes the one-draw path
    image = render_figure(fig, dpi=60)
    assert image.shape == saved.shape and image.dtype == np.uint8
    # the same picture up to a sub-pixel offset: shifted by at most a pixel, nearly every pixel within a few levels
    assert max(_close_share(image, saved, dy, dx) for dy in (-1, 0, 1) for dx in (-1, 0, 1)) > 0.9
    assert np.abs(image.astype(int) - saved.astype(int)).mean() < 6
    assert fig.dpi == _figure().dpi  # the figure is left as it was


def test_render_figure_falls_back_to_savefig_for_a_transparent_figure():
    fig = _figure()
    fig.patch.set_alpha(0.0)
    assert _render_once(fig, 40, True) is None
    assert render_figure(fig, dpi=40).shape[0] == 3


def _drive(controller, suite, share: float, monkeypatch, **kw):
    from neurofuzzy.world import simulator

    monkeypatch.setattr(simulator, "COMPACT_SHARE", share)
    return simulator.simulate(suite, controller, **kw)


def test_dropping_ended_robots_changes_no_run(monkeypatch):
    from neurofuzzy.shipped import resolve_path
    from neurofuzzy.world.scenarios import load_suites

    # one-obstacle and cluttered scenarios together: runs of very different lengths, some colliding
    suite = load_suites([resolve_path("shipped:scenarios/cluttered-validation.csv")]).select(range(0, 300, 15))
    suite = type(suite).concat([generate_scenarios(20, seed=11), suite]).to(dtype=torch.float64)
    layer = paper_controller().double().frozen_infer()
    whole = _drive(layer, suite, 0.0, monkeypatch)  # never compacted
    dropped = _drive(layer, suite, 0.9, monkeypatch)  # compacted at almost every check
    assert int((whole.outcome == 2).sum()) > 0 and int(whole.steps.max()) > 2 * int(whole.steps.min()) + 64
    assert torch.equal(whole.outcome, dropped.outcome) and torch.equal(whole.steps, dropped.steps)
    for a, b in zip(whole[2:5], dropped[2:5], strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=1e-9)


def test_a_population_sees_its_full_batch_while_robots_are_dropped(monkeypatch):
    from neurofuzzy.learn.parametrisation import parametrisation_for
    from neurofuzzy.learn.population import repeat_scenarios

    layer = paper_controller().double()
    param = parametrisation_for(layer)
    start = param.initial().reshape(1, -1)
    theta = torch.cat([start, param.project(start + 0.2)])  # two different candidates
    suite = generate_scenarios(16, seed=12)
    robots = repeat_scenarios(suite, 2).to(dtype=torch.float64)
    seen: list[int] = []
    population = param.population(theta)

    def controller(x):
        seen.append(x.shape[0])
        return population(x)

    together = _drive(controller, robots, 0.9, monkeypatch)
    assert set(seen) == {32}  # always the whole batch, candidate-major
    for k in range(2):  # each candidate alone, as its own layer
        param.load(theta[k])
        alone = _drive(layer.frozen_infer(), suite.to(dtype=torch.float64), 0.0, monkeypatch)
        assert torch.equal(alone.outcome, together.outcome[16 * k : 16 * (k + 1)])
        torch.testing.assert_close(alone.min_clearance, together.min_clearance[16 * k : 16 * (k + 1)], rtol=0,
                                   atol=1e-6)  # fmt: skip
