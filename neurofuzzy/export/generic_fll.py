"""fuzzylite ``.fll`` text of *any* layer: Gaussian or gbell terms, constant or linear outputs, one or several
outputs — the counterpart of :mod:`neurofuzzy.export.generic_fis` (``fll.py`` writes the robot's Table-1 engines).

Inputs: a :class:`~neurofuzzy.fuzzy.shared_layer.SharedTermLayer` writes each input's terms once, a per-rule
:class:`~neurofuzzy.fuzzy.layer.TSFuzzyLayer` one term per rule (``r1`` ...). ``Gaussian MEAN SIGMA`` or
``Bell CENTER WIDTH SLOPE`` (fuzzylite's Bell is 1 / (1 + |(x - c) / w|^(2 s)), MATLAB's ``gbellmf``). Each
output has one term per rule: ``Constant r`` or ``Linear p_1 ... p_M r`` (fuzzylite's order: one coefficient per
input variable of the engine, then the constant). Rule n: ``if x1 is mf1 and ... then y1 is rule1 and y2 is
rule1``. Product AND, ``WeightedAverage TakagiSugeno``, ``aggregation: none``, nothing clipped
(``lock-range: false``), ``default: nan`` when no rule fires. Names and ranges come from
:func:`neurofuzzy.fuzzy.variables.variables_of` unless given. Numbers carry 17 significant digits.

Note: the fuzzylite 6 C++ tool fires a rule only when its strength exceeds 1e-6 (see tests/test_export_fll.py);
pyfuzzylite fires every rule.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import torch

from neurofuzzy.atomic import write_text_atomic
from neurofuzzy.export.system import check_name
from neurofuzzy.fuzzy.shared_layer import FuzzyLayer, SharedTermLayer
from neurofuzzy.fuzzy.validity import require_valid
from neurofuzzy.fuzzy.variables import term_name, variables_of


def _num(x: float) -> str:
    return f"{float(x):.17g}"


def _rows(t: torch.Tensor) -> list:
    return t.detach().cpu().double().tolist()


def layer_fll_text(
    layer: FuzzyLayer,
    name: str = "neurofuzzy",
    input_names: Sequence[str] | None = None,
    output_names: Sequence[str] | None = None,
    universes: Sequence[tuple[float, float]] | None = None,
) -> str:
    """The ``.fll`` text of ``layer`` (any membership, order and number of outputs K).

    Raises:
        ValueError: a name with spaces, quotes or brackets, or a count of names / universes that does not fit.
    """
    v = variables_of(layer)
    input_names = list(input_names) if input_names is not None else list(v.input_names)
    output_names = list(output_names) if output_names is not None else list(v.output_names)
    universes = list(universes) if universes is not None else list(v.universes)
    m_in, k_out, n_rules = layer.n_inputs, layer.n_outputs, layer.n_rules
    if len(input_names) != m_in or len(output_names) != k_out or len(universes) != m_in:
        raise ValueError(f"expected {m_in} input names and universes and {k_out} output names, got "
                         f"{input_names}, {universes} and {output_names}")  # fmt: skip
    if len(set(input_names + output_names)) != m_in + k_out:
        raise ValueError(f"variable names must be unique, got {input_names + output_names}")
    for n in [name, *input_names, *output_names]:
        check_name(n, "engine and variable names")
    shared = isinstance(layer, SharedTermLayer)
    if shared:
        c, w = _rows(layer.term_centres), _rows(layer.term_widths)
        s = _rows(layer.term_slopes) if layer.term_slopes is not None else None
        terms = [list(range(layer.offsets[m], layer.offsets[m + 1])) for m in range(m_in)]
        names = [[term_name(layer, m, j) for j in range(len(terms[m]))] for m in range(m_in)]
        rule_terms = (layer.rule_index.cpu() - torch.tensor(layer.offsets[:-1])).tolist()  # (N, M)
    else:
        c, w = _rows(layer.centres.T.reshape(-1)), _rows(layer.widths.T.reshape(-1))  # input m's terms together
        s = _rows(layer.slopes.T.reshape(-1)) if layer.slopes is not None else None
        terms = [list(range(m * n_rules, (m + 1) * n_rules)) for m in range(m_in)]
        names = [[f"r{n + 1}" for n in range(n_rules)] for _ in range(m_in)]
        rule_terms = [[n] * m_in for n in range(n_rules)]
    for m in range(m_in):
        for t in names[m]:
            check_name(t, "term names")
    r = _rows(layer.singletons)  # (N, K)
    p = _rows(layer.coefficients.permute(0, 2, 1)) if layer.coefficients is not None else None  # (N, K, M)

    lines = [f"Engine: {name}"]
    for m in range(m_in):
        lo, hi = universes[m]
        lines += [f"InputVariable: {input_names[m]}", "  enabled: true", f"  range: {_num(lo)} {_num(hi)}",
                  "  lock-range: false"]  # fmt: skip
        for j, i in enumerate(terms[m]):
            shape = f"Gaussian {_num(c[i])} {_num(w[i])}"
            if s is not None:
                shape = f"Bell {_num(c[i])} {_num(w[i])} {_num(s[i])}"
            lines.append(f"  term: {names[m][j]} {shape}")
    for k in range(k_out):
        lo, hi = min(row[k] for row in r), max(row[k] for row in r)
        lines += [f"OutputVariable: {output_names[k]}", "  enabled: true",
                  f"  range: {_num(lo)} {_num(max(hi, lo + 1e-9))}", "  lock-range: false", "  aggregation: none",
                  "  defuzzifier: WeightedAverage TakagiSugeno", "  default: nan",
                  "  lock-previous: false"]  # fmt: skip
        for n in range(n_rules):
            if p is None:
                lines.append(f"  term: rule{n + 1} Constant {_num(r[n][k])}")
            else:
                lines.append(f"  term: rule{n + 1} Linear {' '.join(_num(x) for x in [*p[n][k], r[n][k]])}")
    lines += ["RuleBlock: rules", "  enabled: true", "  conjunction: AlgebraicProduct", "  disjunction: none",
              "  implication: none", "  activation: General"]  # fmt: skip
    for n in range(n_rules):
        condition = " and ".join(f"{input_names[m]} is {names[m][j]}" for m, j in enumerate(rule_terms[n]))
        conclusion = " and ".join(f"{output_names[k]} is rule{n + 1}" for k in range(k_out))
        lines.append(f"  rule: if {condition} then {conclusion}")
    return "\n".join(lines) + "\n"


def write_layer_fll(layer: FuzzyLayer, path: str | os.PathLike, **names) -> Path:
    """Write :func:`layer_fll_text` to ``path`` atomically (keyword arguments as for it); a degenerate layer
    (:func:`neurofuzzy.fuzzy.validity.check_layer`) is refused and nothing is written."""
    require_valid(layer, f"{path}: not written")
    write_text_atomic(path, layer_fll_text(layer, **names))
    return Path(path)
