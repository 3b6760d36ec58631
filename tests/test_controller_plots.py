"""Tests of the controller figures: the data drawn is checked against independent numpy computations."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import torch  # noqa: E402
from matplotlib.collections import LineCollection, QuadMesh  # noqa: E402

from neurofuzzy.fuzzy.controller_file import paper_controller  # noqa: E402
from neurofuzzy.fuzzy.layer import TSFuzzyLayer  # noqa: E402
from neurofuzzy.views.controller_plots import (  # noqa: E402
    control_surface,
    plot_control_surface,
    plot_memberships,
    plot_singletons,
)


def perturbed(seed: int = 0) -> TSFuzzyLayer:
    layer = paper_controller(dtype=torch.float64)
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        layer.centres.add_(torch.randn(layer.centres.shape, generator=g, dtype=torch.float64) * 3.0)
        layer.widths.mul_(1.0 + 0.2 * torch.rand(layer.widths.shape, generator=g, dtype=torch.float64))
        layer.singletons.add_(torch.randn(layer.singletons.shape, generator=g, dtype=torch.float64) * 10.0)
    return layer


def test_memberships_draw_every_rule_and_every_preset():
    layer = perturbed()
    fig = plot_memberships(layer)
    axes = fig.axes
    assert len(axes) == 2
    ax = axes[0]  # theta_obs
    assert ax.get_xlabel() == "theta_obs [°]" and "membership" in ax.get_ylabel()
    assert axes[1].get_xlabel() == "d_obs [units]"
    solid = [ln for ln in ax.get_lines() if ln.get_linestyle() == "-"]
    dashed = [ln for ln in ax.get_lines() if ln.get_linestyle() == "--"]
    assert len(solid) == 21 and len(dashed) == 7
    # Rule 5's curve is its own Gaussian exp(-(x-a)^2 / (2 b^2)) with a, b of input 0.
    a, b = layer.centres[5, 0].item(), layer.widths[5, 0].item()
    x, y = solid[5].get_data()
    np.testing.assert_allclose(y, np.exp(-((np.asarray(x) - a) ** 2) / (2 * b * b)), rtol=1e-12)
    # The dashed presets peak at the file's term centres (-90, -60, ..., 90).
    peaks = sorted(float(np.asarray(ln.get_xdata())[np.argmax(ln.get_ydata())]) for ln in dashed)
    np.testing.assert_allclose(peaks, [-90, -60, -30, 0, 30, 60, 90], atol=0.5)
    assert ax.get_legend() is not None
    assert "preset terms" in [t.get_text() for t in ax.get_legend().get_texts()]


def test_memberships_before_after_side_by_side_and_input_selection():
    fig = plot_memberships(perturbed(), before=paper_controller(), inputs=[1])
    assert len(fig.axes) == 2
    titles = [ax.get_title() for ax in fig.axes]
    assert "before" in titles[0] and "after" in titles[1] and all("d_obs" in t for t in titles)
    with pytest.raises(ValueError, match="out of range"):
        plot_memberships(perturbed(), inputs=[2])


def test_layer_without_rulebase_is_refused():
    with pytest.raises(ValueError, match="no rulebase"):
        plot_memberships(TSFuzzyLayer(2, 21, 1))


def test_singleton_stems_sit_at_the_singletons_and_labels_tick_the_top_axis():
    layer = perturbed(1)
    fig = plot_singletons(layer, before=paper_controller())
    main = [ax for ax in fig.axes if ax.get_ylabel()]
    assert len(main) == 2
    for ax, lay in zip(main, (paper_controller(), layer), strict=True):
        xs = []
        for coll in ax.collections:
            if isinstance(coll, LineCollection):
                xs += [seg[0][0] for seg in coll.get_segments()]
        np.testing.assert_allclose(sorted(xs), sorted(lay.singletons[:, 0].tolist()), rtol=1e-6)
        assert ax.get_xlabel() == "theta_rep [°]"
    # Secondary axes carry the 15 label names at their preset values.
    top = main[1].child_axes[0]
    ticks = dict(zip((t.get_text() for t in top.get_xticklabels()), top.get_xticks(), strict=True))
    assert len(ticks) == 15
    np.testing.assert_allclose([ticks["TGN"], ticks["EZ"], ticks["APP"]], [-135, 0, 3 * 135 / 7])


def test_control_surface_matches_a_numpy_height_method():
    layer = perturbed(2)
    base = layer.rulebase
    xs, ys, z = control_surface(layer, base, resolution=9)
    a, b, c = (p.detach().numpy() for p in (layer.centres, layer.widths, layer.singletons))
    i, j = 3, 7
    x = np.array([xs[j], ys[i]])  # theta_obs, d_obs
    u = np.exp(-(((x - a) / b) ** 2).sum(axis=1) / 2)  # (N,)
    np.testing.assert_allclose(z[i, j], (u * c[:, 0]).sum() / u.sum(), rtol=1e-10)
    assert xs[0] == -90 and xs[-1] == 90 and ys[0] == 0 and ys[-1] == 30
    fig = plot_control_surface(layer, before=paper_controller(), resolution=9)
    panels = [ax for ax in fig.axes if ax.get_title().startswith("control surface")]
    meshes = [coll for ax in panels for coll in ax.collections if isinstance(coll, QuadMesh)]
    assert len(meshes) == 2
    assert meshes[0].get_clim() == meshes[1].get_clim() == (-135.0, 135.0)
    assert any("theta_rep [°]" in ax.get_ylabel() for ax in fig.axes)  # the colour bar


def test_untrained_surface_turns_away_from_the_obstacle():
    """Obstacle close on the left (theta_obs < 0) -> turn right (theta_rep > 0), mirrored away from EZ."""
    layer = paper_controller(dtype=torch.float64)
    xs, ys, z = control_surface(layer, layer.rulebase, resolution=7)  # xs = -90, -60, ..., 90; ys = 0, 5, ..
    assert z[0, 2] > 0 and z[0, 4] < 0
    # At +-60 deg, d = 0 the ML / MR rules (MP / MN = +-77.1 deg) dominate; the EZ column is e^-11 away.
    np.testing.assert_allclose(z[0, 1], -z[0, 5], rtol=1e-3)
    assert 57.8 < z[0, 1] < 77.2
