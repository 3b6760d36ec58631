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

Any other layer is written from the same description (:func:`neurofuzzy.export.system.layer_system`): ``Bell
CENTRE WIDTH SLOPE`` terms, ``Linear p_1 ... p_M r`` outputs, several output variables (rule n concludes MF n of
each). Numbers are written with ``repr`` (shortest exact float64 text).
"""

from __future__ import annotations

import os
from pathlib import Path

from neurofuzzy.atomic import write_text_atomic
from neurofuzzy.export.system import FuzzySystem, Variant, format_number, layer_system, system_of
from neurofuzzy.fuzzy.shared_layer import FuzzyLayer
from neurofuzzy.fuzzy.validity import require_valid

_num = format_number


def _input_term(term) -> str:  # noqa: ANN001 - a Term
    if term.slope is None:
        return f"Gaussian {_num(term.centre)} {_num(term.width)}"
    return f"Bell {_num(term.centre)} {_num(term.width)} {_num(term.slope)}"


def _output_term(term) -> str:  # noqa: ANN001 - an OutputTerm
    if term.coefficients is None:
        return f"Constant {_num(term.value)}"
    return f"Linear {' '.join(_num(v) for v in [*term.coefficients, term.value])}"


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
        lines += [f"  term: {t.name} {_input_term(t)}" for t in variable.terms]
    for out in system.outputs:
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
        lines += [f"  term: {t.name} {_output_term(t)}" for t in out.terms]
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
        conclusion = " and ".join(f"{o.name} is {o.terms[i].name}" for o, i in zip(system.outputs, cons, strict=True))
        lines.append(f"  rule: if {condition} then {conclusion}")
    return "\n".join(lines) + "\n"


def write_fll(
    layer: FuzzyLayer, path: str | os.PathLike, name: str = "neurofuzzy", variant: Variant = "auto", **names
) -> Path:
    """Write ``layer`` as a fuzzylite ``.fll`` file, atomically (:func:`neurofuzzy.export.system.system_of`); a
    degenerate layer (:func:`neurofuzzy.fuzzy.validity.check_layer`) is refused and nothing is written."""
    require_valid(layer, f"{path}: not written")
    write_text_atomic(path, fll_text(system_of(layer, name=name, variant=variant, **names)))
    return Path(path)


def layer_fll_text(layer: FuzzyLayer, name: str = "neurofuzzy", **names) -> str:
    """The ``.fll`` text of any layer in the generic layout (:func:`~neurofuzzy.export.system.layer_system`,
    whose keyword arguments ``names`` takes: ``input_names``, ``output_names``, ``universes``)."""
    return fll_text(layer_system(layer, name, **names))


def write_layer_fll(layer: FuzzyLayer, path: str | os.PathLike, **names) -> Path:
    """Write :func:`layer_fll_text` to ``path`` atomically; a degenerate layer is refused, nothing written."""
    require_valid(layer, f"{path}: not written")
    write_text_atomic(path, layer_fll_text(layer, **names))
    return Path(path)
