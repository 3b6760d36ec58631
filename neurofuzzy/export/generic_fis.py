"""MATLAB / Octave ``.fis`` text of *any* fitted layer: Gaussian or gbell terms, constant or linear outputs, one
or several outputs — what :func:`neurofuzzy.export.fis.fis_text` (the robot's named Table-1 controllers) does not
cover, e.g. an :class:`~neurofuzzy.estimator.ANFISRegressor`'s ``layer_``.

Inputs: a :class:`~neurofuzzy.fuzzy.shared_layer.SharedTermLayer` writes each input's terms once (``mf1`` ...),
a per-rule :class:`~neurofuzzy.fuzzy.layer.TSFuzzyLayer` one term per rule and input (``r1`` ...). Each output has
one MF per rule, ``'constant',[r]`` or ``'linear',[p_1 ... p_M r]`` (MATLAB's order: coefficients, then the
constant), and rule n names its terms and its output MF n. ``gaussmf`` is ``[sigma centre]``, ``gbellmf``
``[a b c]``. The system is Sugeno with product AND and weighted-average defuzzification, as the layer computes.
Names, term names and ranges are the given ones, else the layer's own
(:func:`neurofuzzy.fuzzy.variables.variables_of`: its universes, else each input's centres +- 2 widths; Octave's
evalfis refuses inputs outside a Range), and each output's range is its consequents' range.
:func:`neurofuzzy.export.fis.read_fis` reads the file back into the same layer (same outputs to rounding, names and
universes kept). Numbers carry 17 significant digits. (Octave's fuzzy-logic-toolkit 0.4.6 reads only integer gbell
slopes b; MATLAB takes any.)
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


def _mf(membership: str, centre: float, width: float, slope: float | None) -> str:
    if membership == "gaussian":
        return f"'gaussmf',[{_num(width)} {_num(centre)}]"
    return f"'gbellmf',[{_num(width)} {_num(slope)} {_num(centre)}]"


def layer_fis_text(
    layer: FuzzyLayer,
    name: str = "neurofuzzy",
    input_names: Sequence[str] | None = None,
    output_names: Sequence[str] | None = None,
    universes: Sequence[tuple[float, float]] | None = None,
) -> str:
    """The ``.fis`` text of ``layer`` (any membership, order and number of outputs K).

    Raises:
        ValueError: a name with spaces, quotes or brackets, or a count of names / universes that does not fit.
    """
    t = layer_terms(layer, name, input_names, output_names, universes)
    m_in, k_out, n_rules = len(t.input_names), len(t.output_names), len(t.singletons)
    r, p = t.singletons, t.coefficients
    lines = [
        "[System]", f"Name='{name}'", "Type='sugeno'", "Version=2.0", f"NumInputs={m_in}", f"NumOutputs={k_out}",
        f"NumRules={n_rules}", "AndMethod='prod'", "OrMethod='probor'", "ImpMethod='prod'", "AggMethod='sum'",
        "DefuzzMethod='wtaver'",
    ]  # fmt: skip
    for m in range(m_in):
        lo, hi = t.universes[m]
        lines += ["", f"[Input{m + 1}]", f"Name='{t.input_names[m]}'", f"Range=[{_num(lo)} {_num(hi)}]"]
        lines.append(f"NumMFs={len(t.terms[m])}")
        for j, i in enumerate(t.terms[m]):
            slope = t.slopes[i] if t.slopes is not None else None
            lines.append(f"MF{j + 1}='{t.term_names[m][j]}':{_mf(layer.membership, t.centres[i], t.widths[i], slope)}")
    for k in range(k_out):
        lo, hi = min(row[k] for row in r), max(row[k] for row in r)
        span = f"Range=[{_num(lo)} {_num(max(hi, lo + 1e-9))}]"
        lines += ["", f"[Output{k + 1}]", f"Name='{t.output_names[k]}'", span]
        lines.append(f"NumMFs={n_rules}")
        for n in range(n_rules):
            if p is None:
                lines.append(f"MF{n + 1}='rule{n + 1}':'constant',[{_num(r[n][k])}]")
            else:
                values = " ".join(_num(v) for v in [*p[n][k], r[n][k]])
                lines.append(f"MF{n + 1}='rule{n + 1}':'linear',[{values}]")
    lines += ["", "[Rules]"]
    for n in range(n_rules):
        ante = " ".join(str(j + 1) for j in t.rule_terms[n])
        cons = " ".join(str(n + 1) for _ in range(k_out))
        lines.append(f"{ante}, {cons} (1) : 1")
    return "\n".join(lines) + "\n"


def write_layer_fis(layer: FuzzyLayer, path: str | os.PathLike, **names) -> Path:
    """Write :func:`layer_fis_text` to ``path`` atomically; keyword arguments as for it. A degenerate layer
    (:func:`neurofuzzy.fuzzy.validity.check_layer`) is refused and nothing is written."""
    require_valid(layer, f"{path}: not written")
    write_text_atomic(path, layer_fis_text(layer, **names))
    return Path(path)
