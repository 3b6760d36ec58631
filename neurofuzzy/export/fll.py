"""fuzzylite ``.fll`` files (the FuzzyLite Language; read by fuzzylite 6 C++ and pyfuzzylite 8).

A Takagi–Sugeno engine::

    Engine: neurofuzzy
    InputVariable: theta_obs
      enabled: true
      range: -90.0 90.0
      lock-range: false                  inputs outside the range are not clipped
      term: LL Gaussian -90.0 12.74      Gaussian MEAN SIGMA: exp(-(x - MEAN)^2 / (2 SIGMA^2))
      ...
    OutputVariable: theta_rep
      enabled: true
      range: -135.0 135.0
      lock-range: false                  the weighted average is never clipped to the range
      aggregation: none                  every fired rule counts on its own, equal constants are not merged
      defuzzifier: WeightedAverage TakagiSugeno
      default: nan                       the output when no rule fires (all firing strengths 0)
      lock-previous: false
      term: TGN Constant -135.0
      ...
    RuleBlock: rules
      enabled: true
      conjunction: AlgebraicProduct      product AND
      disjunction: none
      implication: none
      activation: General                every rule fires with its strength
      rule: if theta_obs is LL and d_obs is S then theta_rep is APP

Numbers are written with ``repr`` (shortest exact float64 text).
"""

from __future__ import annotations

import os
from pathlib import Path

from neurofuzzy.atomic import write_text_atomic
from neurofuzzy.export.system import FuzzySystem, Variant, describe
from neurofuzzy.fuzzy.shared_layer import FuzzyLayer
from neurofuzzy.fuzzy.validity import require_valid


def _num(x: float) -> str:
    return repr(float(x))


def fll_text(system: FuzzySystem) -> str:
    """The ``.fll`` text of a :class:`FuzzySystem` (deterministic)."""
    lines = [f"Engine: {system.name}"]
    for variable in system.inputs:
        lines += [
            f"InputVariable: {variable.name}",
            "  enabled: true",
            f"  range: {_num(variable.range[0])} {_num(variable.range[1])}",
            "  lock-range: false",
        ]
        lines += [f"  term: {t.name} Gaussian {_num(t.centre)} {_num(t.width)}" for t in variable.terms]
    out = system.output
    lines += [
        f"OutputVariable: {out.name}",
        "  enabled: true",
        f"  range: {_num(out.range[0])} {_num(out.range[1])}",
        "  lock-range: false",
        "  aggregation: none",
        "  defuzzifier: WeightedAverage TakagiSugeno",
        "  default: nan",
        "  lock-previous: false",
    ]
    lines += [f"  term: {t.name} Constant {_num(t.value)}" for t in out.terms]
    lines += [
        "RuleBlock: rules",
        "  enabled: true",
        "  conjunction: AlgebraicProduct",
        "  disjunction: none",
        "  implication: none",
        "  activation: General",
    ]
    for ante, cons in system.rules:
        condition = " and ".join(f"{v.name} is {v.terms[i].name}" for v, i in zip(system.inputs, ante, strict=True))
        lines.append(f"  rule: if {condition} then {out.name} is {out.terms[cons].name}")
    return "\n".join(lines) + "\n"


def write_fll(
    layer: FuzzyLayer, path: str | os.PathLike, name: str = "neurofuzzy", variant: Variant = "auto"
) -> Path:
    """Write ``layer`` as a fuzzylite ``.fll`` file, atomically; a degenerate layer
    (:func:`neurofuzzy.fuzzy.validity.check_layer`) is refused and nothing is written."""
    require_valid(layer, f"{path}: not written")
    write_text_atomic(path, fll_text(describe(layer, name=name, variant=variant)))
    return Path(path)
