"""Any layer's numbers laid out as a fuzzy-system file lists them: what the generic ``.fis`` and ``.fll`` writers
(:mod:`neurofuzzy.export.generic_fis`, :mod:`neurofuzzy.export.generic_fll`) both write, each in its own syntax.

A :class:`~neurofuzzy.fuzzy.shared_layer.SharedTermLayer` gives each input's terms once (named by the layer, else
``mf1`` ...), a per-rule :class:`~neurofuzzy.fuzzy.layer.TSFuzzyLayer` one term per rule and input (``r1`` ...).
Names and universes come from :func:`neurofuzzy.fuzzy.variables.variables_of` unless given.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch

from neurofuzzy.export.system import check_name
from neurofuzzy.fuzzy.shared_layer import FuzzyLayer
from neurofuzzy.fuzzy.variables import term_name, variables_of


@dataclass(frozen=True)
class LayerTerms:
    """A layer's variables, terms and rules as float64 Python lists (M inputs, K outputs, N rules).

    ``terms[m]`` lists input m's entries of the flat ``centres`` / ``widths`` / ``slopes`` (``slopes`` is ``None``
    for Gaussian terms), named ``term_names[m]``; ``rule_terms[n][m]`` is rule n's term of input m (0-based, within
    ``terms[m]``); ``singletons[n][k]`` is r of rule n, output k; ``coefficients[n][k]`` the M values p of a
    first-order rule (``None`` for zero order).
    """

    input_names: list[str]
    output_names: list[str]
    universes: list[tuple[float, float]]
    centres: list[float]
    widths: list[float]
    slopes: list[float] | None
    terms: list[list[int]]
    term_names: list[list[str]]
    rule_terms: list[list[int]]
    singletons: list[list[float]]
    coefficients: list[list[list[float]]] | None


def _rows(t: torch.Tensor) -> list:
    return t.detach().cpu().double().tolist()


def layer_terms(
    layer: FuzzyLayer,
    name: str,
    input_names: Sequence[str] | None = None,
    output_names: Sequence[str] | None = None,
    universes: Sequence[tuple[float, float]] | None = None,
) -> LayerTerms:
    """The :class:`LayerTerms` of ``layer``, its names checked as file names (``name`` is the system's).

    Raises:
        ValueError: a name with spaces, quotes or brackets, repeated variable names, or a count of names /
            universes that does not fit the layer.
    """
    v = variables_of(layer)
    input_names = list(input_names) if input_names is not None else list(v.input_names)
    output_names = list(output_names) if output_names is not None else list(v.output_names)
    universes = [tuple(map(float, u)) for u in (universes if universes is not None else v.universes)]
    m_in, k_out, n_rules = layer.n_inputs, layer.n_outputs, layer.n_rules
    if len(input_names) != m_in or len(output_names) != k_out or len(universes) != m_in:
        raise ValueError(f"expected {m_in} input names and universes and {k_out} output names, got "
                         f"{input_names}, {universes} and {output_names}")  # fmt: skip
    if len(set(input_names + output_names)) != m_in + k_out:
        raise ValueError(f"variable names must be unique, got {input_names + output_names}")
    for n in [name, *input_names, *output_names]:
        check_name(n, "system and variable names")
    if layer.shares_terms:
        slopes = layer.term_slopes
        centres, widths = _rows(layer.term_centres), _rows(layer.term_widths)
        terms = [list(range(layer.offsets[m], layer.offsets[m + 1])) for m in range(m_in)]
        term_names = [[term_name(layer, m, j) for j in range(len(terms[m]))] for m in range(m_in)]
        rule_terms = (layer.rule_index.cpu() - torch.tensor(layer.offsets[:-1])).tolist()  # (N, M)
    else:  # input-major: input m's N terms together
        slopes = layer.slopes.T.reshape(-1) if layer.slopes is not None else None
        centres, widths = _rows(layer.centres.T.reshape(-1)), _rows(layer.widths.T.reshape(-1))
        terms = [list(range(m * n_rules, (m + 1) * n_rules)) for m in range(m_in)]
        term_names = [[f"r{n + 1}" for n in range(n_rules)] for _ in range(m_in)]
        rule_terms = [[n] * m_in for n in range(n_rules)]
    for names in term_names:
        for t in names:
            check_name(t, "term names")
    p = layer.coefficients  # (N, M, K) or None
    return LayerTerms(
        input_names, output_names, universes, centres, widths, None if slopes is None else _rows(slopes), terms,
        term_names, rule_terms, _rows(layer.singletons), None if p is None else _rows(p.permute(0, 2, 1)),
    )  # fmt: skip
