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

from neurofuzzy.atomic import write_text_atomic
from neurofuzzy.export.layer_terms import layer_terms
from neurofuzzy.fuzzy.shared_layer import FuzzyLayer
from neurofuzzy.fuzzy.validity import require_valid


def _num(x: float) -> str:
    return f"{float(x):.17g}"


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
    t = layer_terms(layer, name, input_names, output_names, universes)
    c, w, s, r, p = t.centres, t.widths, t.slopes, t.singletons, t.coefficients
    input_names, output_names, names = t.input_names, t.output_names, t.term_names
    lines = [f"Engine: {name}"]
    for m in range(len(input_names)):
        lo, hi = t.universes[m]
        lines += [f"InputVariable: {input_names[m]}", "  enabled: true", f"  range: {_num(lo)} {_num(hi)}",
                  "  lock-range: false"]  # fmt: skip
        for j, i in enumerate(t.terms[m]):
            shape = f"Gaussian {_num(c[i])} {_num(w[i])}"
            if s is not None:
                shape = f"Bell {_num(c[i])} {_num(w[i])} {_num(s[i])}"
            lines.append(f"  term: {names[m][j]} {shape}")
    for k in range(len(output_names)):
        lo, hi = min(row[k] for row in r), max(row[k] for row in r)
        lines += [f"OutputVariable: {output_names[k]}", "  enabled: true",
                  f"  range: {_num(lo)} {_num(max(hi, lo + 1e-9))}", "  lock-range: false", "  aggregation: none",
                  "  defuzzifier: WeightedAverage TakagiSugeno", "  default: nan",
                  "  lock-previous: false"]  # fmt: skip
        for n in range(len(r)):
            if p is None:
                lines.append(f"  term: rule{n + 1} Constant {_num(r[n][k])}")
            else:
                lines.append(f"  term: rule{n + 1} Linear {' '.join(_num(x) for x in [*p[n][k], r[n][k]])}")
    lines += ["RuleBlock: rules", "  enabled: true", "  conjunction: AlgebraicProduct", "  disjunction: none",
              "  implication: none", "  activation: General"]  # fmt: skip
    for n in range(len(r)):
        condition = " and ".join(f"{input_names[m]} is {names[m][j]}" for m, j in enumerate(t.rule_terms[n]))
        conclusion = " and ".join(f"{output_names[k]} is rule{n + 1}" for k in range(len(output_names)))
        lines.append(f"  rule: if {condition} then {conclusion}")
    return "\n".join(lines) + "\n"


def write_layer_fll(layer: FuzzyLayer, path: str | os.PathLike, **names) -> Path:
    """Write :func:`layer_fll_text` to ``path`` atomically (keyword arguments as for it); a degenerate layer
    (:func:`neurofuzzy.fuzzy.validity.check_layer`) is refused and nothing is written."""
    require_valid(layer, f"{path}: not written")
    write_text_atomic(path, layer_fll_text(layer, **names))
    return Path(path)
