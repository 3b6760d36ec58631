"""Grid partition from data (MATLAB ``genfis`` with ``GridPartition``), and the affine change of units that
turns a layer fitted on standardised data into one that reads the raw data.

:func:`grid_layer` spreads T_m terms evenly over each input's range [lo_m, hi_m], with widths from the spacing
d = (hi - lo) / (T - 1) so that neighbours cross at membership 0.5 (Gaussian: s = :func:`crossing_width` (d);
gbell: a = d / 2, slope 2, as ``genfis``), and one rule per cell of the grid: N = prod_m T_m rules, consequents 0.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import torch

from neurofuzzy.fuzzy.layer import TSFuzzyLayer, crossing_width
from neurofuzzy.fuzzy.shared_layer import FuzzyLayer, SharedTermLayer
from neurofuzzy.fuzzy.variables import LayerVariables, attach_variables

#: Largest grid :func:`grid_layer` builds (the rule count grows as T^M).
MAX_RULES = 4096


def grid_terms(lo: float, hi: float, n_terms: int, membership: str) -> tuple[list[float], float]:
    """Centres and the common width of ``n_terms`` terms spread over [lo, hi] (one term: the middle, covering
    the range at membership 0.5 at its ends)."""
    if not hi > lo:  # a constant input: a unit range around its value
        lo, hi = lo - 0.5, hi + 0.5
    if n_terms == 1:
        return [(lo + hi) / 2], ((hi - lo) / 2 if membership == "gbell" else crossing_width(hi - lo))
    spacing = (hi - lo) / (n_terms - 1)
    centres = [lo + i * spacing for i in range(n_terms)]
    return centres, (spacing / 2 if membership == "gbell" else crossing_width(spacing))


def grid_layer(
    lows: Sequence[float],
    highs: Sequence[float],
    n_terms: int | Sequence[int],
    n_outputs: int = 1,
    *,
    membership: str = "gaussian",
    order: int = 0,
    shared_terms: bool = True,
    width_floor: float = 1e-6,
    device: torch.device | str | None = None,
    dtype: torch.dtype | None = None,
) -> FuzzyLayer:
    """A layer with one rule per cell of the grid of terms over the box [lows, highs] (``(M,)`` each).

    Args:
        n_terms: T, for every input or one per input.
        shared_terms: a :class:`SharedTermLayer` (2 sum T + N K [+ N M K] parameters) or a :class:`TSFuzzyLayer`
            whose every rule holds its own copy of its cell's terms (the paper's per-rule layout).
        width_floor: in input units.

    Raises:
        ValueError: a count below 1, or more than :data:`MAX_RULES` rules.
    """
    m = len(lows)
    counts = [int(n_terms)] * m if isinstance(n_terms, int) else [int(t) for t in n_terms]
    if len(counts) != m or min(counts, default=0) < 1:
        raise ValueError(f"n_terms must be >= 1 for each of the {m} inputs, got {n_terms!r}")
    n_rules = math.prod(counts)
    if n_rules > MAX_RULES:
        raise ValueError(f"a grid of {' x '.join(map(str, counts))} terms has {n_rules} rules (at most {MAX_RULES})")
    table = torch.tensor(list(itertools.product(*[range(t) for t in counts])), dtype=torch.long)  # (N, M)
    terms = [grid_terms(float(lo), float(hi), t, membership) for lo, hi, t in zip(lows, highs, counts, strict=True)]
    centres = torch.tensor([c for cs, _ in terms for c in cs], dtype=torch.float64)  # (T,)
    widths = torch.tensor([w for cs, w in terms for _ in cs], dtype=torch.float64)
    kwargs = {"width_floor": width_floor, "device": device, "dtype": dtype, "membership": membership, "order": order}
    if shared_terms:
        layer = SharedTermLayer(counts, table, n_outputs, constrained=False, **kwargs)
        with torch.no_grad():
            layer.term_centres.copy_(centres)
            layer.term_widths.copy_(widths.clamp_min(width_floor))
    else:
        layer = TSFuzzyLayer(m, n_rules, n_outputs, **kwargs)
        offsets = torch.tensor([sum(counts[:i]) for i in range(m)], dtype=torch.long)
        index = table + offsets
        with torch.no_grad():
            layer.centres.copy_(centres[index])
            layer.widths.copy_(widths[index].clamp_min(width_floor))
    with torch.no_grad():
        layer.singletons.zero_()
    pairs = zip(lows, highs, strict=True)
    spans = [(float(lo), float(hi)) if hi > lo else (float(lo) - 0.5, float(hi) + 0.5) for lo, hi in pairs]
    return attach_variables(layer, universes=spans)  # the box is the inputs' universes, for saving and export


@torch.no_grad()
def to_raw_units_(
    layer: FuzzyLayer,
    x_mean: torch.Tensor,
    x_scale: torch.Tensor,
    y_mean: torch.Tensor,
    y_scale: torch.Tensor,
) -> FuzzyLayer:
    """Rewrite, in place, a layer fitted on x' = (x - x_mean) / x_scale, y' = (y - y_mean) / y_scale so that it
    maps raw x to raw y with the same output (exactly, to rounding).

    Centres c = x_mean + x_scale c', widths s = x_scale s' (both families; slopes are unit-free), and with the
    weights summing to 1, y = y_mean + y_scale y': r = y_mean + y_scale (r' - sum_m p'_m x_mean_m / x_scale_m),
    p_m = y_scale p'_m / x_scale_m. The width floor scales with the smallest x_scale. Shapes ``(M,)``, ``(K,)``.
    """
    x_mean, x_scale = x_mean.to(layer.singletons), x_scale.to(layer.singletons)
    y_mean, y_scale = y_mean.to(layer.singletons), y_scale.to(layer.singletons)
    if layer.shares_terms:
        counts = torch.tensor(layer.term_counts, device=x_mean.device)
        input_of_term = torch.repeat_interleave(torch.arange(layer.n_inputs, device=x_mean.device), counts)
        mean, scale = x_mean[input_of_term], x_scale[input_of_term]
        layer.term_centres.mul_(scale).add_(mean)
        layer.term_widths.mul_(scale)
    else:
        layer.centres.mul_(x_scale).add_(x_mean)
        layer.widths.mul_(x_scale)
    if layer.coefficients is not None:
        p = layer.coefficients / x_scale.view(1, -1, 1)  # (N, M, K): p'_m / x_scale_m
        layer.singletons.sub_(torch.einsum("nmk,m->nk", p, x_mean))
        layer.coefficients.copy_(p * y_scale)
    layer.singletons.mul_(y_scale).add_(y_mean)
    layer.width_floor = layer.width_floor * float(x_scale.min())
    v = getattr(layer, "variables", None)
    if v is not None:
        mean, scale = x_mean.tolist(), x_scale.tolist()
        spans = tuple((m + s * lo, m + s * hi) for (lo, hi), m, s in zip(v.universes, mean, scale, strict=True))
        layer.variables = LayerVariables(v.input_names, spans, v.output_names, v.term_names)
    return layer
