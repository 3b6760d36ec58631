"""Checks that a layer's numbers make a usable controller: finite, and not degenerate.

A controller file or export may hold finite numbers that still make the layer useless: a centre at 1e308, a
width of 1e-300 (the squared distance overflows, the output is NaN), an absurd gbell slope, a singleton of 1e300.
:func:`check_layer` lists every such problem, naming the input and term (shared terms) or the rule (per-rule
parameters), and what was expected; the controller loader and every exporter refuse a layer with problems
(:func:`require_valid`), so nothing is written.

=================== ============================================================================================
parameter           expected
=================== ============================================================================================
every parameter     finite
centre              within :data:`CENTRE_MARGIN` universe widths of the input's universe (when the layer knows its
                    universes), and within +-:data:`~neurofuzzy.fuzzy.layer.INPUT_LIMIT` always
width               at least :data:`MIN_RELATIVE_WIDTH` of the universe's width (else :data:`MIN_WIDTH`)
gbell slope         in [:data:`~neurofuzzy.fuzzy.layer.SLOPE_FLOOR`, :data:`MAX_SLOPE`]
singleton, linear   at most :data:`MAX_CONSEQUENT` in magnitude
coefficient
output              finite on a probe grid over the universes and at +-INPUT_LIMIT
=================== ============================================================================================
"""

from __future__ import annotations

import itertools

import torch
from torch import nn

from neurofuzzy.fuzzy.layer import INPUT_LIMIT, SLOPE_FLOOR
from neurofuzzy.fuzzy.variables import known_universes, term_name, variables_of

#: Largest magnitude of a singleton or linear coefficient (output units).
MAX_CONSEQUENT = 1.0e6
#: Smallest width, as a fraction of its input's universe width.
MIN_RELATIVE_WIDTH = 1.0e-6
#: Smallest width, input units, for a layer that does not know its universes.
MIN_WIDTH = 1.0e-9
#: How far beyond its universe a centre may lie, in universe widths.
CENTRE_MARGIN = 100.0
#: Largest gbell slope b (beyond it the bell is a box whose log-membership overflows).
MAX_SLOPE = 1.0e3
#: Points per input of the probe grid (a random sample of :data:`MAX_PROBES` when the grid is larger).
PROBES_PER_INPUT = 9
MAX_PROBES = 4096
#: At most this many offenders are named per kind of problem.
NAMED = 3


class InvalidLayerError(ValueError):
    """A layer with non-finite or degenerate numbers; the message is one line."""


def _where(layer: nn.Module, kind: str, index: tuple[int, ...]) -> str:
    """``kind``: "term" (index (t,) into a shared layer's terms), "rule-input" ((n, m)) or "rule" ((n, k))."""
    variables = variables_of(layer)
    if kind == "term":
        t = index[0]
        m = max(i for i, off in enumerate(layer.offsets[:-1]) if off <= t)
        return f"input {variables.input_names[m]!r} term {term_name(layer, m, t - layer.offsets[m])!r}"
    base = getattr(layer, "rulebase", None)
    n = index[0]
    rule = base.rule_name(n) if base is not None and base.n_rules == layer.n_rules else f"rule {n + 1}"
    if kind == "rule-input":
        return f"{rule} input {variables.input_names[index[1]]!r}"
    return f"{rule} output {variables.output_names[index[1]]!r}" if layer.n_outputs > 1 else rule


def _report(problems: list[str], layer, kind: str, bad, values, what: str, expected: str) -> None:
    offenders = [tuple(int(i) for i in row) for row in bad.nonzero().tolist()]
    if not offenders:
        return
    parts = [f"{_where(layer, kind, index)}: {what} {float(values[index]):.6g}" for index in offenders[:NAMED]]
    more = f" (and {len(offenders) - NAMED} more)" if len(offenders) > NAMED else ""
    problems.append(f"{'; '.join(parts)}{more}: expected {expected}")


def check_layer(layer: nn.Module) -> list[str]:
    """Every problem of ``layer``'s numbers (see the module docstring), one string each; empty when usable."""
    problems: list[str] = []
    shared = hasattr(layer, "term_centres")
    with torch.no_grad():
        prefix = "term_" if shared else ""
        c = getattr(layer, f"{prefix}centres").detach().double().cpu()  # (T,) or (N, M)
        w = getattr(layer, f"{prefix}widths").detach().double().cpu()
        s = getattr(layer, f"{prefix}slopes")
        s = None if s is None else s.detach().double().cpu()
        r = layer.singletons.detach().double().cpu()  # (N, K)
        p = None if layer.coefficients is None else layer.coefficients.detach().double().cpu()  # (N, M, K)
    kind = "term" if shared else "rule-input"
    finite = "a finite number"
    for what, values in (("centre", c), ("width", w), ("slope", s)):
        if values is not None:
            _report(problems, layer, kind, ~torch.isfinite(values), values, what, finite)
    _report(problems, layer, "rule", ~torch.isfinite(r), r, "singleton", finite)
    if p is not None:
        bad = ~torch.isfinite(p).all(dim=1)  # (N, K)
        _report(problems, layer, "rule", bad, p.sum(dim=1), "linear coefficients summing to", finite)
    if problems:
        return problems  # the checks below would only repeat the non-finite numbers

    universes = known_universes(layer)
    if shared:
        counts = torch.tensor(layer.term_counts)
        input_of = torch.repeat_interleave(torch.arange(layer.n_inputs), counts)  # (T,)
    else:
        input_of = torch.arange(layer.n_inputs).expand_as(c)  # (N, M)
    if universes is not None:
        lo = torch.tensor([u[0] for u in universes], dtype=torch.float64)[input_of]
        hi = torch.tensor([u[1] for u in universes], dtype=torch.float64)[input_of]
        span = hi - lo
        far = (c < lo - CENTRE_MARGIN * span) | (c > hi + CENTRE_MARGIN * span) | (c.abs() > INPUT_LIMIT)
        _report(problems, layer, kind, far, c, "centre",
                f"within {CENTRE_MARGIN:g} universe widths of the universe and within +-{INPUT_LIMIT:g}")  # fmt: skip
        thin = w < MIN_RELATIVE_WIDTH * span
        _report(problems, layer, kind, thin, w, "width", f"at least {MIN_RELATIVE_WIDTH:g} of the universe's width")
    else:
        _report(problems, layer, kind, c.abs() > INPUT_LIMIT, c, "centre", f"within +-{INPUT_LIMIT:g}")
        _report(problems, layer, kind, w < MIN_WIDTH, w, "width", f"at least {MIN_WIDTH:g}")
    if s is not None:
        _report(problems, layer, kind, (s < SLOPE_FLOOR) | (s > MAX_SLOPE), s, "slope",
                f"a gbell slope in [{SLOPE_FLOOR:g}, {MAX_SLOPE:g}]")  # fmt: skip
    magnitude = f"at most {MAX_CONSEQUENT:g} in magnitude"
    _report(problems, layer, "rule", r.abs() > MAX_CONSEQUENT, r, "singleton", magnitude)
    if p is not None:
        big = (p.abs() > MAX_CONSEQUENT).any(dim=1)  # (N, K)
        _report(problems, layer, "rule", big, p.abs().amax(dim=1), "largest linear coefficient", magnitude)
    if not problems:
        problems += _probe(layer, universes or variables_of(layer).universes)
    return problems


def probe_points(universes, seed: int = 0) -> torch.Tensor:
    """``(P, M)`` float64 points: a grid over the universes (a random sample of it when large) and the corners of
    the box +-INPUT_LIMIT."""
    axes = [torch.linspace(lo, hi, PROBES_PER_INPUT, dtype=torch.float64) for lo, hi in universes]
    m = len(axes)
    if PROBES_PER_INPUT**m <= MAX_PROBES:
        grid = torch.cartesian_prod(*axes).reshape(-1, m)
    else:
        g = torch.Generator().manual_seed(seed)
        lows = torch.tensor([lo for lo, _ in universes], dtype=torch.float64)
        highs = torch.tensor([hi for _, hi in universes], dtype=torch.float64)
        grid = lows + (highs - lows) * torch.rand(MAX_PROBES, m, generator=g, dtype=torch.float64)
    corners = list(itertools.islice(itertools.product((-INPUT_LIMIT, INPUT_LIMIT), repeat=m), 64))
    return torch.cat([grid, torch.tensor(corners, dtype=torch.float64)])


def _probe(layer: nn.Module, universes) -> list[str]:
    x = probe_points(universes)
    chunk = max(1, 2_000_000 // (layer.n_rules * layer.n_inputs))  # a (chunk, N, M) broadcast at a time
    with torch.no_grad():
        like = {"dtype": layer.singletons.dtype, "device": layer.singletons.device}
        y = torch.cat([layer(part.to(**like)).double().cpu() for part in x.split(chunk)])  # (P, K)
    bad = ~torch.isfinite(y).all(dim=1)
    if not bad.any():
        return []
    first = [f"{v:.6g}" for v in x[bad][0].tolist()]
    return [f"output: not finite at {int(bad.sum())} of {len(x)} probe inputs, e.g. x = [{', '.join(first)}]: "
            "expected a finite output everywhere"]  # fmt: skip


def require_valid(layer: nn.Module, what: str) -> None:
    """Raise :class:`InvalidLayerError` (one line: ``what``, then every problem) unless :func:`check_layer` is empty.

    ``what`` names the file or export refused, e.g. ``"out/controller.fis: not written"``.
    """
    problems = check_layer(layer)
    if problems:
        raise InvalidLayerError(f"{what}: the controller is degenerate: {'; '.join(problems)}")
