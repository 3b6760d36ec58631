"""Figures of a fuzzy controller: memberships (paper Figs. 10–11), singletons (Fig. 12), the control surface.

Every function returns a :class:`matplotlib.figure.Figure` built without pyplot (so nothing is shown and no
global figure list grows); save it with ``fig.savefig`` or hand it to TensorBoard. A controller here is a
:class:`neurofuzzy.fuzzy.layer.FuzzyLayer` with M = 2 inputs and K = 1 output whose ``rulebase`` (or the one
given) names the inputs, their universes, the preset terms and the output labels, or a
:class:`neurofuzzy.fuzzy.shared_layer.SharedTermLayer` (its tuned terms are drawn once each: 7 + 3 curves).

Sizes are chosen to stay legible at TensorBoard's default zoom (:func:`controller_figures`): fonts of 8 pt and
more, markers clipped to axes that leave room for the rules at the universes' edges, whole colour-bar labels.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from neurofuzzy.fuzzy.controller_file import RuleBase, layer_rulebase
from neurofuzzy.fuzzy.extraction import gaussian
from neurofuzzy.fuzzy.interpretability import input_report
from neurofuzzy.fuzzy.shared_layer import FuzzyLayer

#: Smallest font size in these figures, points.
FONT = 8
#: Axes reach this fraction of a universe beyond each edge, so markers on the edge are drawn whole.
EDGE_MARGIN = 0.03

#: Colour cycle for terms and rule rows (tab10).
_COLOURS = [f"C{i}" for i in range(10)]


def _params(layer: FuzzyLayer) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centres (N, M), widths (N, M) and singletons (N, K) as float64 numpy arrays on the CPU."""
    params = (layer.centres, layer.widths, layer.singletons)
    return tuple(p.detach().to("cpu", torch.float64).numpy() for p in params)


def _unit(unit: str) -> str:
    return "°" if unit in ("deg", "degree", "degrees") else unit


def _draw_memberships(ax: Axes, layer: FuzzyLayer, base: RuleBase, m: int, title: str) -> None:
    """One input on ``ax``: presets dashed grey; the tuned terms (shared) or every rule's Gaussian (per rule)
    solid, coloured by the term of their cell."""
    var = base.inputs[m]
    lo, hi = var.universe
    x = np.linspace(lo, hi, 400)
    term_index = {t.name: i for i, t in enumerate(var.terms)}
    for i, term in enumerate(var.terms):
        ax.plot(x, gaussian(x, term.centre, term.width), ls="--", lw=1.0, color="0.55",
                label="preset terms" if i == 0 else None)
    if layer.shares_terms:
        s = layer.term_slice(m)
        tc = layer.term_centres.detach().to("cpu", torch.float64)[s].numpy()
        tw = layer.term_widths.detach().to("cpu", torch.float64)[s].numpy()
        for i, term in enumerate(var.terms):
            colour = _COLOURS[i % len(_COLOURS)]
            ax.plot(x, gaussian(x, tc[i], tw[i]), lw=1.8, color=colour, label=f"{term.name} (tuned)")
            ax.annotate(term.name, (float(np.clip(tc[i], lo, hi)), 1.02), ha="center", va="bottom",
                        fontsize=FONT, color=colour, annotation_clip=False)
    else:
        centres, widths, _ = _params(layer)
        for term in var.terms:
            ax.annotate(term.name, (term.centre, 1.02), ha="center", va="bottom", fontsize=FONT, color="0.35",
                        annotation_clip=False)
        labelled: set[str] = set()
        for n in range(base.n_rules):
            term = base.rule_terms(n)[var.name]
            colour = _COLOURS[term_index[term] % len(_COLOURS)]
            ax.plot(x, gaussian(x, centres[n, m], widths[n, m]), lw=1.2, color=colour, alpha=0.85,
                    label=f"rules from {term}" if term not in labelled else None)
            labelled.add(term)
    ax.set_xlim(lo, hi)
    ax.set_ylim(0.0, 1.15)
    ax.set_xlabel(f"{var.name} [{_unit(var.unit)}]", fontsize=FONT + 1)
    ax.set_ylabel("membership μ [1]", fontsize=FONT + 1)
    ax.set_title(title, fontsize=FONT + 2)
    ax.tick_params(labelsize=FONT)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=FONT, loc="center left", bbox_to_anchor=(1.0, 0.5), frameon=False)


def plot_memberships(
    layer: FuzzyLayer,
    rulebase: RuleBase | None = None,
    before: FuzzyLayer | None = None,
    inputs: Sequence[int] | None = None,
    figsize: tuple[float, float] | None = None,
) -> Figure:
    """Membership functions of each input: every rule's own Gaussian, with the preset terms dashed.

    Args:
        layer: the (tuned) controller; ``(N, M)`` centres and widths are read from it.
        rulebase: names, universes and preset terms; defaults to ``layer.rulebase``.
        before: optionally the controller before training, drawn in a left column beside ``layer``.
        inputs: which inputs to draw (indices into the rulebase's inputs), one row each; default all.
        figsize: inches; default scales with the number of panels.

    Returns:
        A Figure with one row per input and one column (or two: before | after).
    """
    base = layer_rulebase(layer, rulebase)
    rows = list(range(len(base.inputs))) if inputs is None else list(inputs)
    for m in rows:
        if not 0 <= m < len(base.inputs):
            raise ValueError(f"input index {m} out of range for {len(base.inputs)} inputs")
    layers = [(before, "before training"), (layer, "after training")] if before is not None else [(layer, "")]
    if before is not None:
        layer_rulebase(before, base)
    ncols = len(layers)
    fig = Figure(figsize=figsize or (6.4 * ncols, 3.2 * len(rows)), layout="constrained")
    axes = fig.subplots(len(rows), ncols, squeeze=False)
    for r, m in enumerate(rows):
        for c, (lay, when) in enumerate(layers):
            title = f"memberships of input {m + 1}, {base.inputs[m].name}" + (f" — {when}" if when else "")
            _draw_memberships(axes[r][c], lay, base, m, title)
    return fig


def _label_ticks(ax: Axes, base: RuleBase) -> None:
    """Top axis ticks at the output labels' preset singletons, named by label."""
    top = ax.secondary_xaxis("top")
    names = list(base.labels)
    top.set_xticks([base.labels[k] for k in names], names, fontsize=FONT - 1, rotation=90)
    top.set_xlabel("output labels (preset values)", fontsize=FONT)


def _draw_singletons(ax: Axes, layer: FuzzyLayer, base: RuleBase, title: str) -> None:
    _, _, singletons = _params(layer)
    rows_var = base.inputs[base.row_input]
    lo, hi = base.output_universe
    heights = []
    for i, term in enumerate(rows_var.terms):
        ns = [n for n in range(base.n_rules) if base.rule_terms(n)[rows_var.name] == term.name]
        values = singletons[ns, 0]
        colour = _COLOURS[i % len(_COLOURS)]
        # A stem's height only says which row of the table the rule is in (the singletons are crisp values).
        h = 1.0 - 0.15 * i
        heights.append(h)
        ax.vlines(values, 0.55, h, colors=colour, lw=1.4)
        ax.plot(values, np.full_like(values, h), "o", color=colour, ms=4,
                label=f"rules with {rows_var.name} = {term.name}")
    ax.set_xlim(min(lo, singletons.min()) - 5, max(hi, singletons.max()) + 5)
    ax.set_ylim(0.55, 1.08)
    ax.set_yticks(heights, [t.name for t in rows_var.terms], fontsize=FONT)
    ax.set_xlabel(f"{base.output_name} [{_unit(base.output_unit)}]", fontsize=FONT + 1)
    ax.set_ylabel(f"rule's {rows_var.name} row\n(height: row only)", fontsize=FONT + 1)
    ax.set_title(title, fontsize=FONT + 2)
    ax.tick_params(axis="x", labelsize=FONT)
    ax.grid(alpha=0.3, axis="x")
    ax.legend(fontsize=FONT, loc="center left", bbox_to_anchor=(1.0, 0.5), frameon=False)
    _label_ticks(ax, base)


def plot_singletons(
    layer: FuzzyLayer,
    before: FuzzyLayer | None = None,
    rulebase: RuleBase | None = None,
    figsize: tuple[float, float] | None = None,
) -> Figure:
    """The rules' singletons on the output axis (paper Fig. 12): a stem at each rule's ``c_n``.

    Stems are coloured by the rule's row term (d_obs S, M, L); the top axis marks the 15 output labels at
    their preset values. With ``before``, the untrained singletons are drawn in a panel above.

    Returns:
        A Figure with one panel (or two, before above after, sharing the output axis).
    """
    base = layer_rulebase(layer, rulebase)
    if before is not None:
        layers = [(before, "singletons before training"), (layer, "singletons after training")]
    else:
        layers = [(layer, "singletons")]
    if before is not None:
        layer_rulebase(before, base)
    fig = Figure(figsize=figsize or (9.0, 3.2 * len(layers)), layout="constrained")
    axes = fig.subplots(len(layers), 1, squeeze=False, sharex=True)
    for ax, (lay, title) in zip(axes[:, 0], layers, strict=True):
        _draw_singletons(ax, lay, base, title)
    return fig


def control_surface(layer: FuzzyLayer, base: RuleBase, resolution: int = 91) -> tuple[np.ndarray, ...]:
    """theta_rep on a grid over the universes of the column input (theta_obs) and row input (d_obs).

    Returns:
        ``(xs (R,), ys (R,), z (R, R))``: grid of the column input, of the row input, and the output in the
        output's unit with ``z[i, j]`` at ``(xs[j], ys[i])``.
    """
    cx, rx = base.inputs[base.column_input], base.inputs[base.row_input]
    xs = np.linspace(*cx.universe, resolution)
    ys = np.linspace(*rx.universe, resolution)
    gx, gy = np.meshgrid(xs, ys)  # (R, R) each
    grid = np.zeros((gx.size, layer.n_inputs))  # (R*R, M)
    grid[:, base.column_input] = gx.ravel()
    grid[:, base.row_input] = gy.ravel()
    with torch.no_grad():
        out = layer(torch.as_tensor(grid, dtype=layer.centres.dtype, device=layer.centres.device))  # (R*R, 1)
    return xs, ys, out[:, 0].to("cpu", torch.float64).numpy().reshape(gx.shape)


def plot_control_surface(
    layer: FuzzyLayer,
    before: FuzzyLayer | None = None,
    rulebase: RuleBase | None = None,
    resolution: int = 91,
    figsize: tuple[float, float] | None = None,
) -> Figure:
    """The control surface theta_rep(theta_obs, d_obs) as an image over the input universes.

    A diverging colour map, symmetric about 0 over the output universe (red: turn clockwise/right, blue:
    counter-clockwise/left), with a colour bar in the output's unit; the rule centres are marked. With
    ``before``, the untrained surface is drawn on the left with the same colour scale.
    """
    base = layer_rulebase(layer, rulebase)
    layers = [(before, "before training"), (layer, "after training")] if before is not None else [(layer, "")]
    if before is not None:
        layer_rulebase(before, base)
    cx, rx = base.inputs[base.column_input], base.inputs[base.row_input]
    vmax = max(abs(v) for v in base.output_universe)
    fig = Figure(figsize=figsize or (5.4 * len(layers) + 1.6, 4.2), layout="constrained")
    axes = fig.subplots(1, len(layers), squeeze=False)[0]
    mesh = None
    for ax, (lay, when) in zip(axes, layers, strict=True):
        xs, ys, z = control_surface(lay, base, resolution)
        mesh = ax.pcolormesh(xs, ys, z, cmap="RdBu_r", vmin=-vmax, vmax=vmax, shading="auto")
        centres, _, _ = _params(lay)
        ax.plot(centres[:, base.column_input], centres[:, base.row_input], "k+", ms=7, mew=1.2, clip_on=True)
        for var, setter in ((cx, ax.set_xlim), (rx, ax.set_ylim)):
            margin = EDGE_MARGIN * (var.universe[1] - var.universe[0])
            setter(var.universe[0] - margin, var.universe[1] + margin)  # markers on the edges drawn whole
        ax.set_xlabel(f"{cx.name} [{_unit(cx.unit)}]\n(negative = obstacle on the left)", fontsize=FONT + 1)
        ax.set_ylabel(f"{rx.name} [{_unit(rx.unit)}]", fontsize=FONT + 1)
        # The marker is named in the title: a legend box would hide rule centres, which fill the whole panel.
        title = f"control surface {base.output_name}" + (f" — {when}" if when else "") + "  (+ rule centres)"
        ax.set_title(title, fontsize=FONT + 2)
        ax.tick_params(labelsize=FONT)
    cbar = fig.colorbar(mesh, ax=list(axes), shrink=0.9)
    cbar.set_label(f"{base.output_name} [{_unit(base.output_unit)}]\n(positive = turn right)", fontsize=FONT + 1)
    cbar.ax.tick_params(labelsize=FONT)
    return fig


def plot_interpretability(
    layers: dict[str, FuzzyLayer], rulebase: RuleBase | None = None, figsize: tuple[float, float] | None = None
) -> Figure:
    """Memberships of every input (rows) of several controllers (columns, e.g. shared vs per rule), each panel
    with the envelope max_j mu_j shaded (its minimum is the coverage) and the report's numbers
    (:func:`neurofuzzy.fuzzy.interpretability.input_report`) in the title."""
    first = next(iter(layers.values()))
    base = layer_rulebase(first, rulebase)
    n_in = len(base.inputs)
    fig = Figure(figsize=figsize or (6.4 * len(layers), 3.3 * n_in), layout="constrained")
    axes = fig.subplots(n_in, len(layers), squeeze=False)
    for c, (name, layer) in enumerate(layers.items()):
        layer_rulebase(layer, base)
        for m, var in enumerate(base.inputs):
            ax = axes[m][c]
            r = input_report(layer, m)
            title = (f"{name}: {var.name}\norder {'kept' if r['order_kept'] else 'LOST'}, coverage "
                     f"{r['coverage']:.2f}, max neighbour similarity {r['largest_neighbour_similarity']:.2f}")
            _draw_memberships(ax, layer, base, m, title)
            x = np.linspace(*var.universe, 400)
            centres, widths, _ = _params(layer)
            envelope = np.max([gaussian(x, centres[n, m], widths[n, m]) for n in range(base.n_rules)], axis=0)
            ax.fill_between(x, 0, envelope, color="0.85", zorder=0, label="max membership")
    return fig


def controller_figures(layer: FuzzyLayer, before: FuzzyLayer | None = None) -> dict[str, Figure]:
    """The controller's figures for TensorBoard, sized to be legible at its default zoom (tag -> figure):
    memberships (tuned terms beside the presets), singletons and control surface."""
    return {
        "figures/memberships": plot_memberships(layer, before=before),
        "figures/singletons": plot_singletons(layer, before=before),
        "figures/control_surface": plot_control_surface(layer, before=before, resolution=61),
    }
