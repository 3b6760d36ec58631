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

import torch

from neurofuzzy.atomic import write_text_atomic
from neurofuzzy.export.system import check_name
from neurofuzzy.fuzzy.shared_layer import FuzzyLayer, SharedTermLayer
from neurofuzzy.fuzzy.validity import require_valid
from neurofuzzy.fuzzy.variables import term_name, variables_of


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
    m_in, k_out, n_rules = layer.n_inputs, layer.n_outputs, layer.n_rules
    v = variables_of(layer)
    input_names = list(input_names) if input_names is not None else list(v.input_names)
    output_names = list(output_names) if output_names is not None else list(v.output_names)
    universes = list(universes) if universes is not None else list(v.universes)
    if len(input_names) != m_in or len(output_names) != k_out:
        raise ValueError(f"expected {m_in} input and {k_out} output names, got {input_names} and {output_names}")
    if len(universes) != m_in:
        raise ValueError(f"expected {m_in} universes (lo, hi), got {len(universes)}")
    for n in [name, *input_names, *output_names]:
        check_name(n, "system and variable names")
    with torch.no_grad():
        shared = isinstance(layer, SharedTermLayer)
        if shared:
            centres, widths = layer.term_centres.detach().double(), layer.term_widths.detach().double()
            slopes = layer.term_slopes.detach().double() if layer.term_slopes is not None else None
            terms = [list(range(layer.offsets[m], layer.offsets[m + 1])) for m in range(m_in)]
            rule_terms = (layer.rule_index - torch.tensor(layer.offsets[:-1], device=layer.rule_index.device)).tolist()
        else:
            centres = layer.centres.detach().double().T.reshape(-1)  # input-major: input m's terms together
            widths = layer.widths.detach().double().T.reshape(-1)
            slopes = layer.slopes.detach().double().T.reshape(-1) if layer.slopes is not None else None
            terms = [list(range(m * n_rules, (m + 1) * n_rules)) for m in range(m_in)]
            rule_terms = [[n] * m_in for n in range(n_rules)]
        r = layer.singletons.detach().double()  # (N, K)
        p = layer.coefficients.detach().double() if layer.coefficients is not None else None  # (N, M, K)
    lines = [
        "[System]", f"Name='{name}'", "Type='sugeno'", "Version=2.0", f"NumInputs={m_in}", f"NumOutputs={k_out}",
        f"NumRules={n_rules}", "AndMethod='prod'", "OrMethod='probor'", "ImpMethod='prod'", "AggMethod='sum'",
        "DefuzzMethod='wtaver'",
    ]  # fmt: skip
    for m in range(m_in):
        idx = terms[m]
        lo, hi = universes[m]
        lines += ["", f"[Input{m + 1}]", f"Name='{input_names[m]}'", f"Range=[{_num(lo)} {_num(hi)}]"]
        lines.append(f"NumMFs={len(idx)}")
        for j, i in enumerate(idx):
            slope = float(slopes[i]) if slopes is not None else None
            mf = _mf(layer.membership, float(centres[i]), float(widths[i]), slope)
            term = check_name(term_name(layer, m, j), "term names") if shared else f"r{j + 1}"
            lines.append(f"MF{j + 1}='{term}':{mf}")
    for k in range(k_out):
        lo, hi = float(r[:, k].min()), float(r[:, k].max())
        lines += ["", f"[Output{k + 1}]", f"Name='{output_names[k]}'", f"Range=[{_num(lo)} {_num(max(hi, lo + 1e-9))}]"]
        lines.append(f"NumMFs={n_rules}")
        for n in range(n_rules):
            if p is None:
                lines.append(f"MF{n + 1}='rule{n + 1}':'constant',[{_num(r[n, k])}]")
            else:
                values = " ".join(_num(v) for v in [*p[n, :, k].tolist(), float(r[n, k])])
                lines.append(f"MF{n + 1}='rule{n + 1}':'linear',[{values}]")
    lines += ["", "[Rules]"]
    for n in range(n_rules):
        ante = " ".join(str(j + 1) for j in rule_terms[n])
        cons = " ".join(str(n + 1) for _ in range(k_out))
        lines.append(f"{ante}, {cons} (1) : 1")
    return "\n".join(lines) + "\n"


def write_layer_fis(layer: FuzzyLayer, path: str | os.PathLike, **names) -> Path:
    """Write :func:`layer_fis_text` to ``path`` atomically; keyword arguments as for it. A degenerate layer
    (:func:`neurofuzzy.fuzzy.validity.check_layer`) is refused and nothing is written."""
    require_valid(layer, f"{path}: not written")
    write_text_atomic(path, layer_fis_text(layer, **names))
    return Path(path)
