"""A tool-neutral description of a zero-order TS controller, from which the .fis and .fll texts are written.

Two term layouts (docs/design.md §6):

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

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import torch

from neurofuzzy.fuzzy.controller_file import InputVariable, RuleBase, Term
from neurofuzzy.fuzzy.extraction import extract_rules, stored
from neurofuzzy.fuzzy.layer import WIDTH_FLOOR, TSFuzzyLayer, require_paper_variant
from neurofuzzy.fuzzy.shared_layer import FuzzyLayer, PartitionConstraints, SharedTermLayer, project_partition_
from neurofuzzy.fuzzy.variables import attach_variables, term_name, variables_of

Variant = Literal["auto", "shared", "per-rule"]


@dataclass(frozen=True)
class OutputTerm:
    """An output MF: a constant ``value`` (r), or with ``coefficients`` (p_1 ... p_M) the linear p . x + r."""

    name: str
    value: float
    coefficients: tuple[float, ...] | None = None


#: The zero-order output term (the name the Table-1 writers used).
ConstantTerm = OutputTerm


@dataclass(frozen=True)
class SystemOutput:
    name: str
    range: tuple[float, float]
    terms: tuple[OutputTerm, ...]


@dataclass(frozen=True)
class FuzzySystem:
    """A Takagi–Sugeno system as the file formats list it: inputs with terms, outputs with MFs, rules as
    0-based indices. Product AND, weighted-average defuzzification. The one description every writer and reader
    of ``.fis`` and ``.fll`` uses, for every layer variant.

    ``rules[n] = (antecedent, consequents)``: ``antecedent[m]`` is the index of rule n's term in input m,
    ``consequents[k]`` the index of its MF in output k. ``membership`` is the inputs' family (``"gaussian"``:
    terms without slopes; ``"gbell"``: every term has one). Inputs are
    :class:`~neurofuzzy.fuzzy.rule_base.InputVariable` (the rule base's type).
    """

    name: str
    inputs: tuple[InputVariable, ...]
    outputs: tuple[SystemOutput, ...]
    rules: tuple[tuple[tuple[int, ...], tuple[int, ...]], ...]
    membership: str = "gaussian"

    @property
    def output(self) -> SystemOutput:
        """The output of a one-output system."""
        if len(self.outputs) != 1:
            raise ValueError(f"the system has {len(self.outputs)} outputs, not one")
        return self.outputs[0]

    @property
    def order(self) -> int:
        """1 when some output MF is linear, else 0."""
        return int(any(t.coefficients is not None for out in self.outputs for t in out.terms))

    @property
    def paper_form(self) -> bool:
        """Gaussian inputs and one constant output: the form of the robot's controllers."""
        return self.membership == "gaussian" and len(self.outputs) == 1 and self.order == 0


def system_input(name: str, universe: tuple[float, float], terms: tuple[Term, ...]) -> InputVariable:
    """An input of a :class:`FuzzySystem` (the file formats have no unit)."""
    return InputVariable(name, "", (float(universe[0]), float(universe[1])), tuple(terms))


def format_number(x: float) -> str:
    """A number in a .fis or .fll file: ``repr``, the shortest text that reads back to the same float64."""
    return repr(float(x))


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
            system_input(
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
        rules = tuple(((n,) * layer.n_inputs, (n,)) for n in range(n_rules))
        return FuzzySystem(name, inputs, (output,), rules)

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
            inputs.append(system_input(variable.name, universe, terms))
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
        inputs.append(system_input(variable.name, universe, terms))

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
    rules = tuple((tuple(antecedent_index[n]), (consequents[n],)) for n in range(n_rules))
    return FuzzySystem(name, tuple(inputs), (output,), rules)


def _stored_term(term: Term, dtype: torch.dtype) -> Term:
    """A preset term with its numbers as the layer stores them (so the file matches the layer exactly)."""
    return Term(term.name, stored(term.centre, dtype), stored(term.width, dtype))


def _span(centres: list[float], widths: list[float]) -> tuple[float, float]:
    """A range for a variable with no universe: the centres +- 3 widths."""
    return (min(c - 3 * w for c, w in zip(centres, widths, strict=True)),
            max(c + 3 * w for c, w in zip(centres, widths, strict=True)))


def layer_system(
    layer: FuzzyLayer,
    name: str = "neurofuzzy",
    input_names: Sequence[str] | None = None,
    output_names: Sequence[str] | None = None,
    universes: Sequence[tuple[float, float]] | None = None,
) -> FuzzySystem:
    """The :class:`FuzzySystem` of *any* layer (any membership, order and number of outputs K), as the files list
    it: a shared-term layer gives each input's terms once (named by the layer, else ``mf1`` ...), a per-rule layer
    one term per rule and input (``r1`` ...); each output has one MF per rule (``rule1`` ...), constant or linear,
    and rule n names its terms and its MF n of every output. Names and universes come from
    :func:`neurofuzzy.fuzzy.variables.variables_of` unless given; an output's range is its constants' range.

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

    def rows(t: torch.Tensor | None) -> list | None:
        return None if t is None else t.detach().cpu().double().tolist()

    if layer.shares_terms:
        c, w, sl = rows(layer.term_centres), rows(layer.term_widths), rows(layer.term_slopes)
        spans = [range(layer.offsets[m], layer.offsets[m + 1]) for m in range(m_in)]
        names = [[term_name(layer, m, j) for j in range(len(spans[m]))] for m in range(m_in)]
        antecedents = (layer.rule_index.cpu() - torch.tensor(layer.offsets[:-1])).tolist()  # (N, M)
    else:  # input-major: input m's N terms together
        c, w = rows(layer.centres.T.reshape(-1)), rows(layer.widths.T.reshape(-1))
        sl = rows(None if layer.slopes is None else layer.slopes.T.reshape(-1))
        spans = [range(m * n_rules, (m + 1) * n_rules) for m in range(m_in)]
        names = [[f"r{n + 1}" for n in range(n_rules)] for _ in range(m_in)]
        antecedents = [[n] * m_in for n in range(n_rules)]
    inputs = []
    for m in range(m_in):
        terms = tuple(Term(check_name(names[m][j], "term names"), c[i], w[i], None if sl is None else sl[i])
                      for j, i in enumerate(spans[m]))  # fmt: skip
        inputs.append(system_input(input_names[m], universes[m], terms))
    r, p = rows(layer.singletons), rows(None if layer.coefficients is None else layer.coefficients.permute(0, 2, 1))
    outputs = []
    for k in range(k_out):
        terms = tuple(OutputTerm(f"rule{n + 1}", r[n][k], None if p is None else tuple(p[n][k]))
                      for n in range(n_rules))  # fmt: skip
        lo, hi = min(row[k] for row in r), max(row[k] for row in r)
        outputs.append(SystemOutput(output_names[k], (lo, max(hi, lo + 1e-9)), terms))
    rules = tuple((tuple(antecedents[n]), (n,) * k_out) for n in range(n_rules))
    return FuzzySystem(name, tuple(inputs), tuple(outputs), rules, layer.membership)


def is_table_controller(layer: FuzzyLayer) -> bool:
    """Whether ``layer`` is one of the robot's Table-1 controllers (Gaussian, zero order, K = 1, a rule base)."""
    return layer.membership == "gaussian" and layer.order == 0 and layer.n_outputs == 1 and layer.rulebase is not None


def system_of(layer: FuzzyLayer, name: str = "neurofuzzy", variant: Variant = "auto", **names) -> FuzzySystem:
    """The description the writers take: :func:`describe` for a Table-1 controller (linguistic names, shared or
    per-rule terms by ``variant``), else :func:`layer_system` (``names``: ``input_names``, ``output_names``,
    ``universes``)."""
    if is_table_controller(layer) and not names:
        return describe(layer, name=name, variant=variant)
    if variant != "auto":
        raise ValueError(f"variant {variant!r} applies to Table-1 controllers; this layer is generic")
    return layer_system(layer, name, **names)


def to_layer(
    system: FuzzySystem,
    dtype: torch.dtype | None = None,
    device: torch.device | str | None = None,
) -> FuzzyLayer:
    """Build a layer from a system, with its variables' names and ranges attached (``layer.variables``):

    - laid out like Table 1 (:func:`rulebase_of`): a :class:`SharedTermLayer` with that rule base, kept a strong
      partition when its terms already are one;
    - *per rule* (input m has N terms and rule n uses term n of every input): a :class:`TSFuzzyLayer`;
    - otherwise a :class:`SharedTermLayer` whose rules use the named terms.
    """
    n_rules, m_in, k_out = len(system.rules), len(system.inputs), len(system.outputs)
    base = rulebase_of(system)
    smallest = min(t.width for v in system.inputs for t in v.terms)
    kwargs = {"width_floor": min(WIDTH_FLOOR, smallest), "dtype": dtype, "device": device,
              "membership": system.membership, "order": system.order}  # fmt: skip
    per_rule = base is None and all(len(v.terms) == n_rules for v in system.inputs) and all(
        ante == (n,) * m_in for n, (ante, _) in enumerate(system.rules)
    )
    if per_rule:
        layer = TSFuzzyLayer(m_in, n_rules, k_out, **kwargs)
        terms = [[v.terms[n] for v in system.inputs] for n in range(n_rules)]  # (N, M)
    else:
        constrained = base is not None and _is_partition(system, kwargs["width_floor"])
        layer = SharedTermLayer([len(v.terms) for v in system.inputs], [list(a) for a, _ in system.rules], k_out,
                                [v.range for v in system.inputs], constrained=constrained, **kwargs)  # fmt: skip
        terms = [t for v in system.inputs for t in v.terms]  # (T,)
    f64 = {"dtype": torch.float64}

    def field(pick) -> torch.Tensor:  # noqa: ANN001 - a term -> number
        return torch.tensor([[pick(t) for t in row] for row in terms] if per_rule else [pick(t) for t in terms], **f64)

    consequents = [[system.outputs[k].terms[cons[k]] for k in range(k_out)] for _, cons in system.rules]  # (N, K)
    with torch.no_grad():
        (layer.centres if per_rule else layer.term_centres).copy_(field(lambda t: t.centre))
        (layer.widths if per_rule else layer.term_widths).copy_(field(lambda t: t.width))
        if system.membership == "gbell":
            (layer.slopes if per_rule else layer.term_slopes).copy_(field(lambda t: t.slope))
        layer.singletons.copy_(torch.tensor([[t.value for t in row] for row in consequents], **f64))
        if layer.coefficients is not None:
            p = [[t.coefficients or (0.0,) * m_in for t in row] for row in consequents]  # (N, K, M)
            layer.coefficients.copy_(torch.tensor(p, **f64).permute(0, 2, 1))
    if base is not None:
        layer.rulebase = base
        return layer
    term_names = None if per_rule else [[t.name for t in v.terms] for v in system.inputs]
    ranges = [v.range if v.range[0] < v.range[1] else (v.range[0] - 1.0, v.range[1] + 1.0) for v in system.inputs]
    attach_variables(layer, [v.name for v in system.inputs], ranges, [v.name for v in system.outputs], term_names)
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
    if len(system.inputs) != 2 or not system.paper_form:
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
    inputs = system.inputs
    labels = {t.name: t.value for t in system.output.terms}
    out_names = [system.output.terms[cons[0]].name for _, cons in system.rules]
    table = tuple(tuple(out_names[i * n0 + j] for j in range(n0)) for i in range(n1))
    return RuleBase(inputs, system.output.name, "", system.output.range, labels, 1, 0, table)
