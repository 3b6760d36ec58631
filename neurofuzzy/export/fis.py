"""MATLAB / Octave ``.fis`` files: write a controller, and read one (ours or Octave ``writefis``'s) back.

The layout written (accepted by Octave's fuzzy-logic-toolkit ``readfis`` and MATLAB's)::

    [System]
    Name='neurofuzzy'
    Type='sugeno'
    Version=2.0
    NumInputs=2
    NumOutputs=1
    NumRules=21
    AndMethod='prod'          product AND (firing strength u_n = prod_m mu_nm)
    OrMethod='probor'         unused (every rule is an AND)
    ImpMethod='prod'          unused by a zero-order Sugeno system
    AggMethod='sum'           Octave merges rules whose constants are equal with this; 'sum' keeps the
                              weighted average exact ('max' would drop weight)
    DefuzzMethod='wtaver'     y = sum u_n c_n / sum u_n (the height method)

    [Input1]
    Name='theta_obs'
    Range=[-90.0 90.0]
    NumMFs=7
    MF1='LL':'gaussmf',[12.74 -90.0]      gaussmf parameters are [sigma centre]
    ...
    [Output1]
    Name='theta_rep'
    Range=[-135.0 135.0]
    NumMFs=15
    MF1='TGN':'constant',[-135.0]
    ...
    [Rules]
    1 1, 11 (1) : 1                      MF index per input, output MF index, (weight) : 1 = AND

Any other layer (gbell terms ``'gbellmf',[a b c]``, linear outputs ``'linear',[p_1 ... p_M r]`` — MATLAB's order:
coefficients, then the constant —, several outputs, per-rule terms ``r1`` ...) is written from the same
description (:func:`neurofuzzy.export.system.layer_system`): each output one MF per rule, rule n naming MF n of
every output. Numbers are written with ``repr`` (shortest text that reads back to the same float64), so the file
is exact. (Octave's fuzzy-logic-toolkit 0.4.6 reads only integer gbell slopes b; MATLAB takes any.)
"""

from __future__ import annotations

import os
from pathlib import Path

from neurofuzzy.atomic import write_text_atomic
from neurofuzzy.export.fis_reader import FisFormatError, parse_fis, read_fis
from neurofuzzy.export.system import FuzzySystem, Variant, format_number, layer_system, system_of
from neurofuzzy.fuzzy.shared_layer import FuzzyLayer
from neurofuzzy.fuzzy.validity import require_valid

_num = format_number


def _input_mf(term) -> str:  # noqa: ANN001 - a Term
    if term.slope is None:
        return f"'gaussmf',[{_num(term.width)} {_num(term.centre)}]"
    return f"'gbellmf',[{_num(term.width)} {_num(term.slope)} {_num(term.centre)}]"


def _output_mf(term) -> str:  # noqa: ANN001 - an OutputTerm
    if term.coefficients is None:
        return f"'constant',[{_num(term.value)}]"
    return f"'linear',[{' '.join(_num(v) for v in [*term.coefficients, term.value])}]"


def fis_text(system: FuzzySystem) -> str:
    """The ``.fis`` text of a :class:`FuzzySystem` (deterministic)."""
    lines = [
        "[System]",
        f"Name='{system.name}'",
        "Type='sugeno'",
        "Version=2.0",
        f"NumInputs={len(system.inputs)}",
        f"NumOutputs={len(system.outputs)}",
        f"NumRules={len(system.rules)}",
        "AndMethod='prod'",
        "OrMethod='probor'",
        "ImpMethod='prod'",
        "AggMethod='sum'",
        "DefuzzMethod='wtaver'",
    ]
    for m, variable in enumerate(system.inputs):
        lines += ["", f"[Input{m + 1}]", f"Name='{variable.name}'"]
        lines += [f"Range=[{_num(variable.range[0])} {_num(variable.range[1])}]", f"NumMFs={len(variable.terms)}"]
        lines += [f"MF{j + 1}='{t.name}':{_input_mf(t)}" for j, t in enumerate(variable.terms)]
    for k, out in enumerate(system.outputs):
        lines += ["", f"[Output{k + 1}]", f"Name='{out.name}'"]
        lines += [f"Range=[{_num(out.range[0])} {_num(out.range[1])}]", f"NumMFs={len(out.terms)}"]
        lines += [f"MF{j + 1}='{t.name}':{_output_mf(t)}" for j, t in enumerate(out.terms)]
    lines += ["", "[Rules]"]
    for ante, cons in system.rules:
        lines.append(" ".join(str(i + 1) for i in ante) + ", " + " ".join(str(i + 1) for i in cons) + " (1) : 1")
    return "\n".join(lines) + "\n"


def write_fis(
    layer: FuzzyLayer, path: str | os.PathLike, name: str = "neurofuzzy", variant: Variant = "auto", **names
) -> Path:
    """Write ``layer`` as a ``.fis`` file, atomically (:func:`neurofuzzy.export.system.system_of`: a Table-1
    controller by :func:`~neurofuzzy.export.system.describe`, any other layer by
    :func:`~neurofuzzy.export.system.layer_system`, whose keyword arguments ``names`` takes); a degenerate layer
    (:func:`neurofuzzy.fuzzy.validity.check_layer`) is refused and nothing is written."""
    require_valid(layer, f"{path}: not written")
    write_text_atomic(path, fis_text(system_of(layer, name=name, variant=variant, **names)))
    return Path(path)


def layer_fis_text(layer: FuzzyLayer, name: str = "neurofuzzy", **names) -> str:
    """The ``.fis`` text of any layer in the generic layout (:func:`~neurofuzzy.export.system.layer_system`,
    whose keyword arguments ``names`` takes: ``input_names``, ``output_names``, ``universes``)."""
    return fis_text(layer_system(layer, name, **names))


def write_layer_fis(layer: FuzzyLayer, path: str | os.PathLike, **names) -> Path:
    """Write :func:`layer_fis_text` to ``path`` atomically; a degenerate layer is refused, nothing written."""
    require_valid(layer, f"{path}: not written")
    write_text_atomic(path, layer_fis_text(layer, **names))
    return Path(path)


# --- reading: neurofuzzy.export.fis_reader (re-exported here) ------------------------------------------

__all__ = ["FisFormatError", "fis_text", "layer_fis_text", "parse_fis", "read_fis", "write_fis", "write_layer_fis"]
