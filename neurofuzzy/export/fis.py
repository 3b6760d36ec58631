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

Numbers are written with ``repr`` (shortest text that reads back to the same float64), so the file is exact.
"""

from __future__ import annotations

import os
from pathlib import Path

from neurofuzzy.atomic import write_text_atomic
from neurofuzzy.export.fis_reader import FisFormatError, parse_fis, read_fis
from neurofuzzy.export.system import FuzzySystem, Variant, describe
from neurofuzzy.fuzzy.shared_layer import FuzzyLayer
from neurofuzzy.fuzzy.validity import require_valid


def _num(x: float) -> str:
    return repr(float(x))


def fis_text(system: FuzzySystem) -> str:
    """The ``.fis`` text of a :class:`FuzzySystem` (deterministic)."""
    lines = [
        "[System]",
        f"Name='{system.name}'",
        "Type='sugeno'",
        "Version=2.0",
        f"NumInputs={len(system.inputs)}",
        "NumOutputs=1",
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
        lines += [
            f"MF{j + 1}='{t.name}':'gaussmf',[{_num(t.width)} {_num(t.centre)}]" for j, t in enumerate(variable.terms)
        ]
    out = system.output
    lines += ["", "[Output1]", f"Name='{out.name}'"]
    lines += [f"Range=[{_num(out.range[0])} {_num(out.range[1])}]", f"NumMFs={len(out.terms)}"]
    lines += [f"MF{j + 1}='{t.name}':'constant',[{_num(t.value)}]" for j, t in enumerate(out.terms)]
    lines += ["", "[Rules]"]
    for ante, cons in system.rules:
        lines.append(" ".join(str(i + 1) for i in ante) + f", {cons + 1} (1) : 1")
    return "\n".join(lines) + "\n"


def write_fis(
    layer: FuzzyLayer, path: str | os.PathLike, name: str = "neurofuzzy", variant: Variant = "auto"
) -> Path:
    """Write ``layer`` as a ``.fis`` file, atomically (see :func:`neurofuzzy.export.system.describe`); a degenerate
    layer (:func:`neurofuzzy.fuzzy.validity.check_layer`) is refused and nothing is written."""
    require_valid(layer, f"{path}: not written")
    write_text_atomic(path, fis_text(describe(layer, name=name, variant=variant)))
    return Path(path)


# --- reading: neurofuzzy.export.fis_reader (re-exported here) ------------------------------------------

__all__ = ["FisFormatError", "fis_text", "parse_fis", "read_fis", "write_fis"]
