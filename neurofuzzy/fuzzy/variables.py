"""Names and universes of a layer's variables, for the files a generic layer is saved and exported to.

A layer built from data (:func:`neurofuzzy.fuzzy.grid.grid_layer`, an ``ANFISRegressor``'s ``layer_``) or read
from a generic file carries a :class:`LayerVariables` as its ``variables`` attribute; :func:`variables_of` gives
it, or defaults for a bare layer: inputs ``x1`` ... ``xM``, outputs ``y1`` ... ``yK``, and universes from the
layer's own universes (a :class:`~neurofuzzy.fuzzy.shared_layer.SharedTermLayer` may have them) else from its
terms (each input's centres +- 2 widths). A layer with a rule base (the robot's) takes its names from it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch
from torch import nn


@dataclass(frozen=True)
class LayerVariables:
    """``input_names`` (M), ``universes`` ((lo, hi) per input, input units), ``output_names`` (K), and optionally
    the names of each input's shared terms (``term_names[m][j]``; ``None``: ``mf1`` ...)."""

    input_names: tuple[str, ...]
    universes: tuple[tuple[float, float], ...]
    output_names: tuple[str, ...]
    term_names: tuple[tuple[str, ...], ...] | None = None


def attach_variables(
    layer: nn.Module,
    input_names: Sequence[str] | None = None,
    universes: Sequence[tuple[float, float]] | None = None,
    output_names: Sequence[str] | None = None,
    term_names: Sequence[Sequence[str]] | None = None,
) -> nn.Module:
    """Set ``layer.variables`` (missing parts from :func:`variables_of`); returns ``layer``.

    Raises:
        ValueError: a count that does not fit the layer, or a universe that is not lo < hi.
    """
    default = variables_of(layer, own=False)
    names = tuple(str(n) for n in input_names) if input_names is not None else default.input_names
    spans = tuple((float(lo), float(hi)) for lo, hi in universes) if universes is not None else default.universes
    outs = tuple(str(n) for n in output_names) if output_names is not None else default.output_names
    if len(names) != layer.n_inputs or len(spans) != layer.n_inputs or len(outs) != layer.n_outputs:
        raise ValueError(
            f"expected {layer.n_inputs} input names and universes and {layer.n_outputs} output names, "
            f"got {len(names)}, {len(spans)} and {len(outs)}"
        )
    for lo, hi in spans:
        if not lo < hi:
            raise ValueError(f"a universe must be (lo, hi) with lo < hi, got ({lo}, {hi})")
    terms = None if term_names is None else tuple(tuple(str(t) for t in ts) for ts in term_names)
    if terms is not None and tuple(len(ts) for ts in terms) != tuple(getattr(layer, "term_counts", ())):
        raise ValueError(f"term names {terms} do not fit the layer's term counts {getattr(layer, 'term_counts', None)}")
    layer.variables = LayerVariables(names, spans, outs, terms)
    return layer


def known_universes(layer: nn.Module) -> tuple[tuple[float, float], ...] | None:
    """The universes the layer was given (its ``variables``, rule base or own ``universes``), else ``None``."""
    for source in (getattr(layer, "variables", None), getattr(layer, "rulebase", None)):
        if source is not None and getattr(source, "universes", None) is not None:
            return tuple(source.universes)
        if source is not None and hasattr(source, "inputs") and len(source.inputs) == layer.n_inputs:
            return tuple(tuple(map(float, v.universe)) for v in source.inputs)
    universes = getattr(layer, "universes", None)
    return None if universes is None else tuple(universes)


def term_name(layer: nn.Module, m: int, j: int) -> str:
    """Name of shared term j of input m (``mf{j + 1}`` when the layer has none)."""
    names = variables_of(layer).term_names
    return names[m][j] if names is not None else f"mf{j + 1}"


def variables_of(layer: nn.Module, own: bool = True) -> LayerVariables:
    """The layer's :class:`LayerVariables` (its ``variables`` when ``own`` and set, else from its rule base,
    else the defaults described in the module docstring)."""
    given = getattr(layer, "variables", None) if own else None
    if given is not None:
        return given
    base = getattr(layer, "rulebase", None)
    if base is not None and len(base.inputs) == layer.n_inputs and layer.n_outputs == 1:
        terms = tuple(tuple(t.name for t in v.terms) for v in base.inputs)
        return LayerVariables(
            tuple(v.name for v in base.inputs), tuple(tuple(map(float, v.universe)) for v in base.inputs),
            (base.output_name,), terms if tuple(map(len, terms)) == getattr(layer, "term_counts", None) else None,
        )  # fmt: skip
    universes = getattr(layer, "universes", None)
    if universes is None:
        with torch.no_grad():
            c, w = layer.centres.detach().double().cpu(), layer.widths.detach().double().cpu()  # (N, M)
            lo, hi = (c - 2 * w).amin(0).tolist(), (c + 2 * w).amax(0).tolist()
        universes = tuple((a, b) if a < b else (a - 1.0, b + 1.0) for a, b in zip(lo, hi, strict=True))
    names = tuple(f"x{m + 1}" for m in range(layer.n_inputs))
    return LayerVariables(names, tuple(universes), tuple(f"y{k + 1}" for k in range(layer.n_outputs)))
