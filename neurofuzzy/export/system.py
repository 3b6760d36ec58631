"""A tool-neutral description of a zero-order TS controller, from which the .fis and .fll texts are written.

Two term layouts (design.md §6):

- **shared terms**: an input keeps its preset terms (LL ... LR, S M L) when every rule's Gaussian on it still
  equals its preset term exactly; the output keeps the 15 labels when every singleton still equals its preset
  label's value. This is the layout of the paper's untrained controller.
- **per rule**: otherwise each rule owns one term of that variable (the paper's P = 2NM + KN parameters),
  named ``r07_SL``: the rule, then the preset term (or label) its tuned parameter now resembles most
  (:mod:`neurofuzzy.fuzzy.extraction`). Rule n then uses term n + 1 of every per-rule variable.

The choice is made per variable, so a controller whose widths and centres are tuned but whose singletons are
not keeps the 15 shared output labels. A :class:`~neurofuzzy.fuzzy.shared_layer.SharedTermLayer` always has shared
input terms: its tuned terms, under their linguistic names (7 + 3 terms, 21 rules, like Table 1); importing such a
file gives a shared-term layer back (:func:`to_layer`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import torch

from neurofuzzy.fuzzy.controller_file import InputVariable, RuleBase, Term
from neurofuzzy.fuzzy.extraction import extract_rules, stored
from neurofuzzy.fuzzy.layer import WIDTH_FLOOR, TSFuzzyLayer, require_paper_variant
from neurofuzzy.fuzzy.shared_layer import FuzzyLayer, PartitionConstraints, SharedTermLayer, project_partition_

Variant = Literal["auto", "shared", "per-rule"]


@dataclass(frozen=True)
class ConstantTerm:
    name: str
    value: float


@dataclass(frozen=True)
class SystemInput:
    name: str
    range: tuple[float, float]
    terms: tuple[Term, ...]


@dataclass(frozen=True)
class SystemOutput:
    name: str
    range: tuple[float, float]
    terms: tuple[ConstantTerm, ...]


@dataclass(frozen=True)
class FuzzySystem:
    """Inputs with Gaussian terms, one output with constant terms, and rules as 0-based term indices.

    ``rules[n] = (antecedent, consequent)``: ``antecedent[m]`` is the index of rule n's term in input m,
    ``consequent`` the index of its constant in the output. Product AND, weighted-average defuzzification.
    """

    name: str
    inputs: tuple[SystemInput, ...]
    output: SystemOutput
    rules: tuple[tuple[tuple[int, ...], int], ...]


def _fits(value: float, preset: float, dtype: torch.dtype) -> bool:
    """Whether a parameter of the layer still equals its preset value, as stored in the layer's dtype."""
    return value == stored(preset, dtype)


#: Characters a .fis / .fll name may not hold (they delimit the files' fields).
FORBIDDEN_IN_NAMES = frozenset(" \t'\"=:,[]()%#")


def check_name(name: str, what: str) -> str:
    """``name``, or a ValueError naming ``what`` when it is empty or holds a :data:`FORBIDDEN_IN_NAMES` character."""
    if not name or any(ch in FORBIDDEN_IN_NAMES for ch in name):
        raise ValueError(f"{what} must be non-empty without spaces, quotes or brackets, got {name!r}")
    return name


def describe(layer: FuzzyLayer, name: str = "neurofuzzy", variant: Variant = "auto") -> FuzzySystem:
    """The :class:`FuzzySystem` of ``layer`` (numbers are the layer's own, exactly, as float64).

    Args:
        layer: a layer with K = 1; with a rulebase the names are linguistic, without it generic (``in1``,
            ``r01``...).
        name: the system's name (no spaces or quotes).
        variant: ``"auto"`` (shared terms per variable where they still hold, else per rule), ``"shared"``
            (raise if some variable is no longer shared) or ``"per-rule"``.

    Raises:
        ValueError: K != 1, a bad name, or ``"shared"`` asked of a tuned controller.
    """
    require_paper_variant(layer, ".fis/.fll export")
    if layer.n_outputs != 1:
        raise ValueError(f".fis/.fll export supports one output (K = 1), got K = {layer.n_outputs}")
    check_name(name, "system name")
    if variant not in ("auto", "shared", "per-rule"):
        raise ValueError(f"variant must be 'auto', 'shared' or 'per-rule', got {variant!r}")
    centres = layer.centres.detach().cpu().double().tolist()  # (N, M)
    widths = layer.widths.detach().cpu().double().tolist()  # (N, M)
    singletons = [row[0] for row in layer.singletons.detach().cpu().double().tolist()]  # (N,)
    base = layer.rulebase
    n_rules = layer.n_rules
    if base is None:
        if variant == "shared":
            raise ValueError("the shared-term variant needs a layer with a rulebase")
        inputs = tuple(
            SystemInput(
                f"in{m + 1}",
                _span([centres[n][m] for n in range(n_rules)], [widths[n][m] for n in range(n_rules)]),
                tuple(Term(f"r{n + 1:02d}", centres[n][m], widths[n][m]) for n in range(n_rules)),
            )
            for m in range(layer.n_inputs)
        )
        lo, hi = min(singletons), max(singletons)
        output = SystemOutput(
            "out1",
            (lo, hi) if lo < hi else (lo - 1.0, hi + 1.0),
            tuple(ConstantTerm(f"r{n + 1:02d}", c) for n, c in enumerate(singletons)),
        )
        rules = tuple(((n,) * layer.n_inputs, n) for n in range(n_rules))
        return FuzzySystem(name, inputs, output, rules)

    extraction = extract_rules(layer, base)
    dtype = layer.singletons.dtype
    antecedent_index: list[list[int]] = [[0] * len(base.inputs) for _ in range(n_rules)]
    inputs = []
    for m, variable in enumerate(base.inputs):
        universe = (float(variable.universe[0]), float(variable.universe[1]))
        if layer.shares_terms and variant != "per-rule":
            tuned_c = layer.term_centres.detach().cpu().double()[layer.term_slice(m)].tolist()
            tuned_w = layer.term_widths.detach().cpu().double()[layer.term_slice(m)].tolist()
            terms = tuple(Term(t.name, c, w) for t, c, w in zip(variable.terms, tuned_c, tuned_w, strict=True))
            for n, row in enumerate(base.rule_term_indices()):
                antecedent_index[n][m] = row[m]
            inputs.append(SystemInput(variable.name, universe, terms))
            continue
        started = [variable.term(base.rule_terms(n)[variable.name]) for n in range(n_rules)]
        shared = all(
            _fits(centres[n][m], t.centre, dtype) and _fits(widths[n][m], t.width, dtype)
            for n, t in enumerate(started)
        )
        if variant == "shared" and not shared:
            raise ValueError(f"input {variable.name!r} no longer has shared terms (some rule's Gaussian was tuned)")
        if shared and variant != "per-rule":
            terms = tuple(_stored_term(t, dtype) for t in variable.terms)
            index = {t.name: i for i, t in enumerate(variable.terms)}
            for n, t in enumerate(started):
                antecedent_index[n][m] = index[t.name]
        else:
            terms = tuple(
                Term(f"{base.rule_name(n)}_{r.antecedents[m].term}", centres[n][m], widths[n][m])
                for n, r in enumerate(extraction.rules)
            )
            for n in range(n_rules):
                antecedent_index[n][m] = n
        # The universe as range: Octave's evalfis refuses inputs outside it, fuzzylite does not clip them.
        inputs.append(SystemInput(variable.name, universe, terms))

    labels = list(base.labels)
    shared_out = all(_fits(singletons[n], base.labels[base.rule_label(n)], dtype) for n in range(n_rules))
    if variant == "shared" and not shared_out:
        raise ValueError(f"output {base.output_name!r} no longer has shared labels (some singleton was tuned)")
    if shared_out and variant != "per-rule":
        constants = tuple(ConstantTerm(k, stored(v, dtype)) for k, v in base.labels.items())
        consequents = [labels.index(base.rule_label(n)) for n in range(n_rules)]
    else:
        constants = tuple(
            ConstantTerm(f"{base.rule_name(n)}_{r.label}", singletons[n]) for n, r in enumerate(extraction.rules)
        )
        consequents = list(range(n_rules))
    values = [c.value for c in constants]
    out_range = (min(base.output_universe[0], *values), max(base.output_universe[1], *values))
    output = SystemOutput(base.output_name, out_range, constants)
    rules = tuple((tuple(antecedent_index[n]), consequents[n]) for n in range(n_rules))
    return FuzzySystem(name, tuple(inputs), output, rules)


def _stored_term(term: Term, dtype: torch.dtype) -> Term:
    """A preset term with its numbers as the layer stores them (so the file matches the layer exactly)."""
    return Term(term.name, stored(term.centre, dtype), stored(term.width, dtype))


def _span(centres: list[float], widths: list[float]) -> tuple[float, float]:
    """A range for a variable with no universe: the centres +- 3 widths."""
    return (min(c - 3 * w for c, w in zip(centres, widths, strict=True)),
            max(c + 3 * w for c, w in zip(centres, widths, strict=True)))


def to_layer(
    system: FuzzySystem,
    dtype: torch.dtype | None = None,
    device: torch.device | str | None = None,
) -> FuzzyLayer:
    """Build a layer from a system: a :class:`SharedTermLayer` when it is laid out like Table 1
    (:func:`rulebase_of`; kept a strong partition when its terms already are one), else a :class:`TSFuzzyLayer`
    without a rule base."""
    n_rules, n_inputs = len(system.rules), len(system.inputs)
    base = rulebase_of(system)
    singletons = [[system.output.terms[cons].value] for _, cons in system.rules]
    smallest = min(t.width for v in system.inputs for t in v.terms)
    floor = min(WIDTH_FLOOR, smallest)
    if base is not None:
        layer = SharedTermLayer(
            [len(v.terms) for v in system.inputs], [list(ante) for ante, _ in system.rules], 1,
            [v.range for v in system.inputs], constrained=_is_partition(system, floor), width_floor=floor,
            device=device, dtype=dtype,
        )  # fmt: skip
        with torch.no_grad():
            terms = [t for v in system.inputs for t in v.terms]
            layer.term_centres.copy_(torch.tensor([t.centre for t in terms], dtype=torch.float64))
            layer.term_widths.copy_(torch.tensor([t.width for t in terms], dtype=torch.float64))
            layer.singletons.copy_(torch.tensor(singletons, dtype=torch.float64))
        layer.rulebase = base
        return layer
    centres = [[system.inputs[m].terms[ante[m]].centre for m in range(n_inputs)] for ante, _ in system.rules]
    widths = [[system.inputs[m].terms[ante[m]].width for m in range(n_inputs)] for ante, _ in system.rules]
    layer = TSFuzzyLayer(n_inputs, n_rules, 1, width_floor=floor, device=device, dtype=dtype)
    with torch.no_grad():
        layer.centres.copy_(torch.tensor(centres, dtype=torch.float64))
        layer.widths.copy_(torch.tensor(widths, dtype=torch.float64))
        layer.singletons.copy_(torch.tensor(singletons, dtype=torch.float64))
    return layer


def _is_partition(system: FuzzySystem, floor: float) -> bool:
    """Whether every input's terms already satisfy the strong-partition constraints on its range."""
    for v in system.inputs:
        c = torch.tensor([[t.centre for t in v.terms]], dtype=torch.float64)
        w = torch.tensor([[t.width for t in v.terms]], dtype=torch.float64)
        c2, w2 = c.clone(), w.clone()
        project_partition_(c2, w2, PartitionConstraints.for_universe(*v.range, len(v.terms)), floor)
        if not (torch.allclose(c, c2, rtol=0, atol=1e-9) and torch.allclose(w, w2, rtol=0, atol=1e-9)):
            return False
    return True


def rulebase_of(system: FuzzySystem) -> RuleBase | None:
    """The :class:`RuleBase` of a shared-term system laid out like Table 1, else ``None``.

    It exists when there are 2 inputs with shared terms (unique names), the rules cover the grid exactly once
    in the controller file's order (rule n: term ``n % n0`` of input 0, the column, and term ``n // n0`` of
    input 1, the row), and the output constants have unique names (they become the labels). Units are not in
    the file formats, so they are left empty.
    """
    if len(system.inputs) != 2:
        return None
    n0, n1 = (len(v.terms) for v in system.inputs)
    if len(system.rules) != n0 * n1:
        return None
    for n, (ante, _) in enumerate(system.rules):
        if tuple(ante) != (n % n0, n // n0):
            return None
    names = [[t.name for t in v.terms] for v in system.inputs] + [[t.name for t in system.output.terms]]
    if any(len(set(ns)) != len(ns) for ns in names):
        return None
    inputs = tuple(
        InputVariable(v.name, "", v.range, v.terms)
        for v in system.inputs
    )
    labels = {t.name: t.value for t in system.output.terms}
    out_names = [system.output.terms[cons].name for _, cons in system.rules]
    table = tuple(tuple(out_names[i * n0 + j] for j in range(n0)) for i in range(n1))
    return RuleBase(inputs, system.output.name, "", system.output.range, labels, 1, 0, table)
