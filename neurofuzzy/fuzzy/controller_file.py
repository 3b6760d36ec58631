"""The human-editable controller file (design.md §6): terms, output labels, the rule table, tuned rules.

A controller file is JSON with four parts (see ``data/paper_controller.json``)::

    "inputs":  [{"name", "unit", "universe": [lo, hi], "terms": [{"name", "centre", "width"}, ...]}, ...]
    "output":  {"name", "unit", "universe": [lo, hi], "labels": {"TGN": -135.0, ...}}
    "table":   {"rows": <input name>, "columns": <input name>, "header": [column terms],
                "grid": {<row term>: [one output label per column], ...}}
    "rules":   optional, written for a tuned controller: one entry per rule, in grid order (row by row),
               [{"rule": "r01", "if": {<input>: <term>, ...}, "then": <label>,
                 "centres": [...], "widths": [...], "singleton": [...]}, ...]

A controller with **shared terms** (:class:`~neurofuzzy.fuzzy.shared_layer.SharedTermLayer`) is written without
``"rules"``: ``"layout": "shared"``, each input's tuned terms once, and the tuned singletons beside the labels::

    "layout":      "shared"
    "constraints": true | false      whether the terms are kept a strong partition
    "inputs":      [{..., "terms": [preset terms], "tuned_terms": [{"name", "centre", "width"}, ...]}, ...]
    "table":       {..., "grid": {...labels...}, "singletons": {<row term>: [one number per column], ...}}

Without ``"rules"`` or ``"tuned_terms"`` every rule starts from its preset terms and label (the paper's file); with
``"rules"``, each rule's own tuned centres, widths and singleton are used, and ``"if"``/``"then"`` record the labels
it started from. :func:`load_controller` gives a :class:`~neurofuzzy.fuzzy.layer.TSFuzzyLayer` for a per-rule or
preset file and a :class:`~neurofuzzy.fuzzy.shared_layer.SharedTermLayer` for a shared one. The input
order of the layer is the order of ``"inputs"``; rule n is row ``n // n_columns``, column ``n % n_columns``.
Floats are written with ``repr``, so a saved layer loads back with bit-identical parameters and outputs.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from neurofuzzy.atomic import write_text_atomic
from neurofuzzy.fuzzy.generic_file import LAYOUT as GENERIC_LAYOUT
from neurofuzzy.fuzzy.generic_file import generic_document, read_generic
from neurofuzzy.fuzzy.layer import WIDTH_FLOOR, TSFuzzyLayer, require_paper_variant
from neurofuzzy.fuzzy.shared_layer import FuzzyLayer, SharedTermLayer
from neurofuzzy.fuzzy.validity import check_layer, require_valid
from neurofuzzy.shipped import shipped_path

FORMAT = "neurofuzzy.controller/1"
PAPER_CONTROLLER_PATH = shipped_path("paper_controller.json")  # package data; data/ in the repository


class ControllerFileError(ValueError):
    """A controller file that cannot be read; the message names the file and the entry."""

    def __init__(self, path: str | os.PathLike, entry: str, problem: str) -> None:
        super().__init__(f"{path}: {entry}: {problem}")
        self.path, self.entry, self.problem = str(path), entry, problem


@dataclass(frozen=True)
class Term:
    """A preset linguistic term: a Gaussian of the given centre and width (standard deviation)."""

    name: str
    centre: float
    width: float


@dataclass(frozen=True)
class InputVariable:
    name: str
    unit: str
    universe: tuple[float, float]
    terms: tuple[Term, ...]

    def term(self, name: str) -> Term:
        return next(t for t in self.terms if t.name == name)


@dataclass(frozen=True)
class RuleBase:
    """Everything in a controller file but the tuned numbers: variables, labels and the rule table.

    ``table[i][j]`` is the output label of the rule whose row input is term i and column input term j.
    """

    inputs: tuple[InputVariable, ...]
    output_name: str
    output_unit: str
    output_universe: tuple[float, float]
    labels: dict[str, float]
    row_input: int
    column_input: int
    table: tuple[tuple[str, ...], ...]

    @property
    def n_rules(self) -> int:
        return len(self.table) * len(self.table[0])

    def rule_terms(self, n: int) -> dict[str, str]:
        """Antecedent of rule n: input name -> term name."""
        i, j = divmod(n, len(self.table[0]))
        rows, cols = self.inputs[self.row_input], self.inputs[self.column_input]
        return {rows.name: rows.terms[i].name, cols.name: cols.terms[j].name}

    def rule_label(self, n: int) -> str:
        """Consequent label rule n started from."""
        i, j = divmod(n, len(self.table[0]))
        return self.table[i][j]

    def rule_name(self, n: int) -> str:
        return f"r{n + 1:02d}"

    def rule_term_indices(self) -> list[list[int]]:
        """``(N, M)`` index of the term each rule uses on each input (its cell of the table)."""
        out = []
        for n in range(self.n_rules):
            terms = self.rule_terms(n)
            out.append([[t.name for t in v.terms].index(terms[v.name]) for v in self.inputs])
        return out

    def preset_parameters(self) -> tuple[list[list[float]], list[list[float]], list[list[float]]]:
        """Centres (N, M), widths (N, M) and singletons (N, 1) of the untuned rules, as nested lists."""
        centres, widths, singletons = [], [], []
        for n in range(self.n_rules):
            terms = self.rule_terms(n)
            chosen = [v.term(terms[v.name]) for v in self.inputs]
            centres.append([t.centre for t in chosen])
            widths.append([t.width for t in chosen])
            singletons.append([self.labels[self.rule_label(n)]])
        return centres, widths, singletons


# --- reading ---------------------------------------------------------------------------------------------


class _Reader:
    """Typed access to the parsed JSON that raises :class:`ControllerFileError` naming the entry."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = path

    def fail(self, entry: str, problem: str) -> ControllerFileError:
        return ControllerFileError(self.path, entry, problem)

    def get(self, obj: dict, key: str, entry: str) -> Any:
        if key not in obj:
            raise self.fail(f"{entry}.{key}" if entry else key, "missing key")
        return obj[key]

    def obj(self, value: Any, entry: str) -> dict:
        if not isinstance(value, dict):
            raise self.fail(entry, f"expected an object, got {type(value).__name__}")
        return value

    def seq(self, value: Any, entry: str, length: int | None = None) -> list:
        if not isinstance(value, list):
            raise self.fail(entry, f"expected a list, got {type(value).__name__}")
        if length is not None and len(value) != length:
            raise self.fail(entry, f"expected {length} entries, got {len(value)}")
        return value

    def text(self, value: Any, entry: str) -> str:
        if not isinstance(value, str):
            raise self.fail(entry, f"expected a string, got {type(value).__name__}")
        return value

    def number(self, value: Any, entry: str, positive: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(entry, f"expected a number, got {type(value).__name__}")
        value = float(value)
        if not math.isfinite(value):
            raise self.fail(entry, f"expected a finite number, got {value}")
        if positive and value <= 0:
            raise self.fail(entry, f"expected a positive width, got {value}")
        return value

    def numbers(self, value: Any, entry: str, length: int, positive: bool = False) -> list[float]:
        items = self.seq(value, entry, length)
        return [self.number(v, f"{entry}[{i}]", positive) for i, v in enumerate(items)]


def _read_variable(r: _Reader, raw: Any, entry: str) -> InputVariable:
    raw = r.obj(raw, entry)
    name = r.text(r.get(raw, "name", entry), f"{entry}.name")
    unit = r.text(r.get(raw, "unit", entry), f"{entry}.unit")
    lo, hi = r.numbers(r.get(raw, "universe", entry), f"{entry}.universe", 2)
    if not lo < hi:
        raise r.fail(f"{entry}.universe", f"expected lo < hi, got [{lo}, {hi}]")
    raw_terms = r.seq(r.get(raw, "terms", entry), f"{entry}.terms")
    if not raw_terms:
        raise r.fail(f"{entry}.terms", "expected at least one term")
    terms = []
    for i, t in enumerate(raw_terms):
        e = f"{entry}.terms[{i}]"
        t = r.obj(t, e)
        terms.append(
            Term(
                r.text(r.get(t, "name", e), f"{e}.name"),
                r.number(r.get(t, "centre", e), f"{e}.centre"),
                r.number(r.get(t, "width", e), f"{e}.width", positive=True),
            )
        )
    names = [t.name for t in terms]
    if len(set(names)) != len(names):
        raise r.fail(f"{entry}.terms", f"duplicate term names in {names}")
    return InputVariable(name, unit, (lo, hi), tuple(terms))


def _read_rulebase(r: _Reader, doc: Any) -> RuleBase:
    doc = r.obj(doc, "(top level)")
    fmt = r.get(doc, "format", "")
    if fmt != FORMAT:
        raise r.fail("format", f"expected {FORMAT!r}, got {fmt!r}")
    raw_inputs = r.seq(r.get(doc, "inputs", ""), "inputs")
    if len(raw_inputs) != 2:
        raise r.fail("inputs", f"expected 2 input variables (a rule grid), got {len(raw_inputs)}")
    inputs = tuple(_read_variable(r, v, f"inputs[{i}]") for i, v in enumerate(raw_inputs))
    by_name = {v.name: i for i, v in enumerate(inputs)}

    out = r.obj(r.get(doc, "output", ""), "output")
    out_name = r.text(r.get(out, "name", "output"), "output.name")
    out_unit = r.text(r.get(out, "unit", "output"), "output.unit")
    out_universe = tuple(r.numbers(r.get(out, "universe", "output"), "output.universe", 2))
    raw_labels = r.obj(r.get(out, "labels", "output"), "output.labels")
    if not raw_labels:
        raise r.fail("output.labels", "expected at least one label")
    labels = {k: r.number(v, f"output.labels.{k}") for k, v in raw_labels.items()}

    table = r.obj(r.get(doc, "table", ""), "table")
    row_name = r.text(r.get(table, "rows", "table"), "table.rows")
    col_name = r.text(r.get(table, "columns", "table"), "table.columns")
    for key, name in (("rows", row_name), ("columns", col_name)):
        if name not in by_name:
            raise r.fail(f"table.{key}", f"unknown input {name!r}; inputs are {list(by_name)}")
    if row_name == col_name:
        raise r.fail("table.columns", "rows and columns must be different inputs")
    rows, cols = inputs[by_name[row_name]], inputs[by_name[col_name]]
    header = r.seq(r.get(table, "header", "table"), "table.header", len(cols.terms))
    expected_header = [t.name for t in cols.terms]
    if header != expected_header:
        raise r.fail("table.header", f"expected the terms of {col_name}, {expected_header}, got {header}")
    grid = r.obj(r.get(table, "grid", "table"), "table.grid")
    expected_rows = [t.name for t in rows.terms]
    if list(grid) != expected_rows:
        raise r.fail("table.grid", f"expected one row per term of {row_name}, {expected_rows}, got {list(grid)}")
    cells = []
    for row_term in expected_rows:
        entry = f"table.grid.{row_term}"
        row = r.seq(grid[row_term], entry, len(cols.terms))
        for j, label in enumerate(row):
            r.text(label, f"{entry}[{j}]")
            if label not in labels:
                raise r.fail(f"{entry}[{j}] ({cols.terms[j].name})", f"unknown output label {label!r}")
        cells.append(tuple(row))
    return RuleBase(
        inputs, out_name, out_unit, out_universe, labels,  # type: ignore[arg-type]
        by_name[row_name], by_name[col_name], tuple(cells),
    )


def _read_rules(r: _Reader, doc: dict, base: RuleBase) -> tuple[list, list, list]:
    raw_rules = r.seq(doc["rules"], "rules", base.n_rules)
    m = len(base.inputs)
    centres, widths, singletons = [], [], []
    for n, rule in enumerate(raw_rules):
        e = f"rules[{n}]"
        rule = r.obj(rule, e)
        started = r.obj(r.get(rule, "if", e), f"{e}.if")
        if started != base.rule_terms(n):
            raise r.fail(f"{e}.if", f"expected {base.rule_terms(n)} (its cell of the table), got {started}")
        then = r.text(r.get(rule, "then", e), f"{e}.then")
        if then != base.rule_label(n):
            raise r.fail(f"{e}.then", f"expected {base.rule_label(n)!r} (its cell of the table), got {then!r}")
        centres.append(r.numbers(r.get(rule, "centres", e), f"{e}.centres", m))
        widths.append(r.numbers(r.get(rule, "widths", e), f"{e}.widths", m, positive=True))
        singletons.append(r.numbers(r.get(rule, "singleton", e), f"{e}.singleton", 1))
    return centres, widths, singletons


#: What a binary file given as a controller most likely is, by its first bytes.
_BINARY_KINDS = ((b"PK\x03\x04", "a zip archive: a torch checkpoint?"), (b"\x80", "a pickle: a torch checkpoint?"))
_NOT_CONTROLLER = "is not a controller JSON file"
_HINT = "use the run folder's controller.json; a checkpoint.pt is read by train.py --resume"


def read_document(path: str | os.PathLike) -> tuple[_Reader, dict]:
    """The parsed JSON object of a controller file, or a one-line :class:`ControllerFileError` for a file that is
    missing, unreadable, binary (e.g. a ``checkpoint.pt``), empty, not JSON or not a JSON object."""
    r = _Reader(path)
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise r.fail("(file)", f"cannot read: {exc.strerror or exc}") from exc
    try:
        text = data.decode("utf-8-sig")  # -sig: a byte-order mark (Windows Notepad) is dropped
    except UnicodeDecodeError as exc:
        kind = next((k for magic, k in _BINARY_KINDS if data.startswith(magic)), "a binary file?")
        raise r.fail("(file)", f"{_NOT_CONTROLLER}: byte {exc.start} is not UTF-8 text ({kind} {_HINT})") from None
    if "\x00" in text:
        raise r.fail("(file)", f"{_NOT_CONTROLLER}: it holds NUL bytes (a binary file? {_HINT})")
    if not text.strip():
        raise r.fail("(file)", f"{_NOT_CONTROLLER}: the file is empty")
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise r.fail(f"line {exc.lineno} column {exc.colno}", f"not valid JSON: {exc.msg}") from exc
    if not isinstance(doc, dict):
        raise r.fail("(top level)", f"{_NOT_CONTROLLER}: expected a JSON object {{...}}, got {type(doc).__name__}")
    return r, doc


def _parse(path: str | os.PathLike) -> tuple[_Reader, dict, RuleBase, float, str | None]:
    r, doc = read_document(path)
    if doc.get("layout") == GENERIC_LAYOUT:
        raise r.fail("layout", "a generic controller (no rule table); load it with load_controller")
    base = _read_rulebase(r, doc)
    floor = r.number(doc.get("width_floor", WIDTH_FLOOR), "width_floor", positive=True)
    dtype_name = doc.get("dtype")
    if dtype_name is not None and dtype_name not in ("float32", "float64"):
        raise r.fail("dtype", f"expected 'float32' or 'float64', got {dtype_name!r}")
    return r, doc, base, floor, dtype_name


def _is_shared(doc: dict) -> bool:
    return doc.get("layout") == "shared" or any(isinstance(v, dict) and "tuned_terms" in v for v in doc["inputs"])


def _read_shared(r: _Reader, doc: dict, base: RuleBase, floor: float) -> tuple[list, list, list, bool]:
    """Tuned terms ``(T,)`` centres and widths, singletons ``(N, 1)`` in rule order, and the constraints flag."""
    if "rules" in doc:
        raise r.fail("rules", 'a "layout": "shared" file holds tuned terms, not per-rule "rules"')
    centres, widths = [], []
    for i, (raw, variable) in enumerate(zip(doc["inputs"], base.inputs, strict=True)):
        e = f"inputs[{i}].tuned_terms"
        terms = r.seq(r.get(raw, "tuned_terms", f"inputs[{i}]"), e, len(variable.terms))
        for j, (t, preset) in enumerate(zip(terms, variable.terms, strict=True)):
            ej = f"{e}[{j}]"
            t = r.obj(t, ej)
            name = r.text(r.get(t, "name", ej), f"{ej}.name")
            if name != preset.name:
                raise r.fail(f"{ej}.name", f"expected {preset.name!r} (the order of terms), got {name!r}")
            centres.append(r.number(r.get(t, "centre", ej), f"{ej}.centre"))
            w = r.number(r.get(t, "width", ej), f"{ej}.width", positive=True)
            if w < floor:
                raise r.fail(f"{ej}.width", f"width {w} is below width_floor {floor}")
            widths.append(w)
    table = doc["table"]
    grid = r.obj(r.get(table, "singletons", "table"), "table.singletons")
    rows = base.inputs[base.row_input]
    if list(grid) != [t.name for t in rows.terms]:
        raise r.fail("table.singletons", f"expected one row per term of {rows.name}, got {list(grid)}")
    n_cols = len(base.table[0])
    singletons = []
    for row_term, values in grid.items():
        singletons += [[v] for v in r.numbers(values, f"table.singletons.{row_term}", n_cols)]
    constrained = doc.get("constraints", True)
    if not isinstance(constrained, bool):
        raise r.fail("constraints", f"expected true or false, got {constrained!r}")
    return centres, widths, singletons, constrained


def read_controller_file(path: str | os.PathLike) -> tuple[RuleBase, tuple[list, list, list], float, str | None]:
    """Parse and validate a controller file.

    Returns:
        ``(rulebase, (centres, widths, singletons), width_floor, dtype_name)``; the parameters are nested
        lists of shapes (N, M), (N, M), (N, 1): tuned ones when the file has ``"rules"`` or tuned shared terms
        (expanded to every rule), else the presets.
    """
    r, doc, base, floor, dtype_name = _parse(path)
    if _is_shared(doc):
        centres, widths, singletons, _ = _read_shared(r, doc, base, floor)
        offsets = [sum(len(v.terms) for v in base.inputs[:m]) for m in range(len(base.inputs))]
        index = base.rule_term_indices()
        params = (
            [[centres[offsets[m] + j] for m, j in enumerate(row)] for row in index],
            [[widths[offsets[m] + j] for m, j in enumerate(row)] for row in index],
            singletons,
        )
        return base, params, floor, dtype_name
    params = _read_rules(r, doc, base) if "rules" in doc else base.preset_parameters()
    for n, ws in enumerate(params[1]):
        for m, w in enumerate(ws):
            if w < floor:
                raise r.fail(f"rules[{n}].widths[{m}]", f"width {w} is below width_floor {floor}")
    return base, params, floor, dtype_name


def shared_layer(
    base: RuleBase,
    constrained: bool = True,
    width_floor: float = WIDTH_FLOOR,
    dtype: torch.dtype | None = None,
    device: torch.device | str | None = None,
) -> SharedTermLayer:
    """A :class:`SharedTermLayer` laid out like ``base``'s table, with its preset terms and labels."""
    layer = SharedTermLayer(
        [len(v.terms) for v in base.inputs], base.rule_term_indices(), 1, [v.universe for v in base.inputs],
        constrained=constrained, width_floor=width_floor, device=device, dtype=dtype,
    )  # fmt: skip
    _, _, singletons = base.preset_parameters()
    with torch.no_grad():
        layer.term_centres.copy_(torch.tensor([t.centre for v in base.inputs for t in v.terms], dtype=torch.float64))
        layer.term_widths.copy_(torch.tensor([t.width for v in base.inputs for t in v.terms], dtype=torch.float64))
        layer.singletons.copy_(torch.tensor(singletons, dtype=torch.float64))
    layer.rulebase = base
    return layer


def load_controller(
    path: str | os.PathLike,
    dtype: torch.dtype | None = None,
    device: torch.device | str | None = None,
) -> FuzzyLayer:
    """Build the layer of a controller file (``dtype``: the file's, else torch's default).

    A shared-term file gives a :class:`SharedTermLayer`; a per-rule (``"rules"``) or preset-only file, like the
    paper's, gives a :class:`TSFuzzyLayer`; a generic file (:mod:`neurofuzzy.fuzzy.generic_file`) either, as saved.

    Raises:
        ControllerFileError: one line naming the file and the entry: a file that is not a controller JSON (binary,
            empty, not an object), a missing or mistyped entry, or numbers that make a degenerate controller
            (:func:`neurofuzzy.fuzzy.validity.check_layer`: centres far outside the universe, widths that vanish,
            absurd slopes, consequents beyond +-1e6, an output that is not finite).
    """
    layer = _load(path, dtype, device)
    if layer.singletons.dtype != torch.float64:  # the numbers as written, then as the dtype holds them
        _refuse_degenerate(path, _load(path, torch.float64, device))
    _refuse_degenerate(path, layer)
    return layer


def _refuse_degenerate(path: str | os.PathLike, layer: FuzzyLayer) -> None:
    problems = check_layer(layer)
    if problems:
        raise ControllerFileError(path, "(numbers)", f"a degenerate controller: {'; '.join(problems)}")


def _load(path: str | os.PathLike, dtype: torch.dtype | None, device: torch.device | str | None) -> FuzzyLayer:
    r, doc = read_document(path)
    if doc.get("layout") == GENERIC_LAYOUT:
        if doc.get("format") != FORMAT:
            raise r.fail("format", f"expected {FORMAT!r}, got {doc.get('format')!r}")
        dtype_name = doc.get("dtype")
        if dtype_name is not None and dtype_name not in ("float32", "float64"):
            raise r.fail("dtype", f"expected 'float32' or 'float64', got {dtype_name!r}")
        if dtype is None:
            dtype = getattr(torch, dtype_name) if dtype_name else torch.get_default_dtype()
        return read_generic(r, doc, dtype, device)
    r, doc, base, floor, dtype_name = _parse(path)
    if dtype is None:
        dtype = getattr(torch, dtype_name) if dtype_name else torch.get_default_dtype()
    if _is_shared(doc):
        centres, widths, singletons, constrained = _read_shared(r, doc, base, floor)
        layer = shared_layer(base, constrained, floor, dtype=dtype, device=device)
        with torch.no_grad():
            layer.term_centres.copy_(torch.tensor(centres, dtype=torch.float64))
            layer.term_widths.copy_(torch.tensor(widths, dtype=torch.float64))
            layer.singletons.copy_(torch.tensor(singletons, dtype=torch.float64))
        return layer
    base, parameters, floor, dtype_name = read_controller_file(path)
    return _per_rule_layer(base, parameters, floor, dtype=dtype, device=device)


def _per_rule_layer(
    base: RuleBase,
    parameters: tuple[list, list, list],
    width_floor: float = WIDTH_FLOOR,
    dtype: torch.dtype | None = None,
    device: torch.device | str | None = None,
) -> TSFuzzyLayer:
    """A per-rule layer of ``base`` holding ``parameters`` = (centres ``(N, M)``, widths ``(N, M)``,
    singletons ``(N, 1)``), nested lists of floats, with ``base`` as its rulebase."""
    centres, widths, singletons = parameters
    layer = TSFuzzyLayer(len(base.inputs), base.n_rules, 1, width_floor=width_floor, device=device, dtype=dtype)
    with torch.no_grad():
        layer.centres.copy_(torch.tensor(centres, dtype=torch.float64))
        layer.widths.copy_(torch.tensor(widths, dtype=torch.float64))
        layer.singletons.copy_(torch.tensor(singletons, dtype=torch.float64))
    layer.rulebase = base
    return layer


def paper_controller(dtype: torch.dtype | None = None, device: torch.device | str | None = None) -> TSFuzzyLayer:
    """The paper's untrained 21-rule controller: Table 1 with the preset terms of ``data/paper_controller.json``."""
    return load_controller(PAPER_CONTROLLER_PATH, dtype=dtype, device=device)  # type: ignore[return-value]


def build_controller(
    terms: str = "shared",
    constraints: bool = True,
    dtype: torch.dtype | None = None,
    device: torch.device | str | None = None,
) -> FuzzyLayer:
    """The untrained Table 1 controller to train: ``terms="shared"`` (7 + 3 shared terms, kept a strong partition
    when ``constraints``) or ``"per-rule"`` (the paper's 21 rules with their own Gaussians; ``constraints`` is then
    only the width floor)."""
    if terms == "per-rule":
        return paper_controller(dtype=dtype, device=device)
    if terms != "shared":
        raise ValueError(f"terms must be 'shared' or 'per-rule', got {terms!r}")
    base = paper_controller(dtype=torch.float64).rulebase
    return shared_layer(base, constrained=constraints, dtype=dtype, device=device)


# --- writing ---------------------------------------------------------------------------------------------


def layer_rulebase(layer: FuzzyLayer, rulebase: RuleBase | None = None) -> RuleBase:
    """``rulebase``, else the layer's own; checked to fit the layer's shape (raises ValueError otherwise)."""
    require_paper_variant(layer, "controller.json")
    base = rulebase if rulebase is not None else layer.rulebase
    if base is None:
        raise ValueError("this layer has no rulebase (load it from a controller file to give it one)")
    if (layer.n_rules, layer.n_inputs, layer.n_outputs) != (base.n_rules, len(base.inputs), 1):
        raise ValueError(
            f"layer has N={layer.n_rules}, M={layer.n_inputs}, K={layer.n_outputs}; "
            f"the rulebase needs N={base.n_rules}, M={len(base.inputs)}, K=1"
        )
    return base


def controller_document(layer: FuzzyLayer, rulebase: RuleBase | None = None) -> dict:
    """The JSON document of a tuned layer: its rule base plus every rule's own parameters (per-rule layer), or
    each input's tuned terms and the table's tuned singletons (shared terms); a layer without a rule base, or
    with gbell terms or linear consequents, gives the generic document (:mod:`neurofuzzy.fuzzy.generic_file`)."""
    paper_variant = layer.membership == "gaussian" and layer.order == 0
    if not paper_variant or (rulebase is None and layer.rulebase is None):
        if rulebase is not None:
            require_paper_variant(layer, "a controller.json with a rule table")
        return generic_document(layer, FORMAT)
    base = layer_rulebase(layer, rulebase)
    if isinstance(layer, SharedTermLayer):
        return _shared_document(layer, base)
    rows, cols = base.inputs[base.row_input], base.inputs[base.column_input]
    centres = layer.centres.detach().cpu().double().tolist()
    widths = layer.widths.detach().cpu().double().tolist()
    singletons = layer.singletons.detach().cpu().double().tolist()
    return {
        "format": FORMAT,
        "dtype": str(layer.centres.dtype).removeprefix("torch."),
        "width_floor": layer.width_floor,
        "inputs": [
            {
                "name": v.name,
                "unit": v.unit,
                "universe": list(v.universe),
                "terms": [{"name": t.name, "centre": t.centre, "width": t.width} for t in v.terms],
            }
            for v in base.inputs
        ],
        "output": {
            "name": base.output_name,
            "unit": base.output_unit,
            "universe": list(base.output_universe),
            "labels": dict(base.labels),
        },
        "table": {
            "rows": rows.name,
            "columns": cols.name,
            "header": [t.name for t in cols.terms],
            "grid": {t.name: list(row) for t, row in zip(rows.terms, base.table, strict=True)},
        },
        "rules": [
            {
                "rule": base.rule_name(n),
                "if": base.rule_terms(n),
                "then": base.rule_label(n),
                "centres": centres[n],
                "widths": widths[n],
                "singleton": singletons[n],
            }
            for n in range(base.n_rules)
        ],
    }


def _shared_document(layer: SharedTermLayer, base: RuleBase) -> dict:
    doc = controller_document(paper_like(base), base)
    del doc["rules"]
    centres = layer.term_centres.detach().cpu().double().tolist()
    widths = layer.term_widths.detach().cpu().double().tolist()
    singletons = layer.singletons.detach().cpu().double()[:, 0].tolist()
    out = {"format": FORMAT, "dtype": str(layer.singletons.dtype).removeprefix("torch."), "layout": "shared",
           "constraints": layer.constrained, "width_floor": layer.width_floor}
    for m, entry in enumerate(doc["inputs"]):
        s = layer.term_slice(m)
        entry["tuned_terms"] = [
            {"name": t.name, "centre": c, "width": w}
            for t, c, w in zip(base.inputs[m].terms, centres[s], widths[s], strict=True)
        ]
    n_cols = len(base.table[0])
    rows = base.inputs[base.row_input]
    doc["table"]["singletons"] = {t.name: singletons[i * n_cols : (i + 1) * n_cols] for i, t in enumerate(rows.terms)}
    return {**out, "inputs": doc["inputs"], "output": doc["output"], "table": doc["table"]}


def paper_like(base: RuleBase) -> TSFuzzyLayer:
    """An untrained per-rule layer of ``base`` (its preset terms and labels), float64."""
    return _per_rule_layer(base, base.preset_parameters(), dtype=torch.float64)


def format_document(doc: Any, indent: int = 0) -> str:
    """JSON text with short lists and flat objects on one line, so the table reads like the paper's."""
    pad, inner = "  " * indent, "  " * (indent + 1)
    flat = isinstance(doc, list | dict) and all(
        not isinstance(v, list | dict) for v in (doc.values() if isinstance(doc, dict) else doc)
    )
    if isinstance(doc, dict) and doc and not (flat and len(doc) <= 4):
        items = [f"{inner}{json.dumps(k)}: {format_document(v, indent + 1)}" for k, v in doc.items()]
        return "{\n" + ",\n".join(items) + "\n" + pad + "}"
    if isinstance(doc, list) and doc and not flat:
        return "[\n" + ",\n".join(inner + format_document(v, indent + 1) for v in doc) + "\n" + pad + "]"
    if isinstance(doc, dict):
        return "{" + ", ".join(f"{json.dumps(k)}: {json.dumps(v)}" for k, v in doc.items()) + "}"
    return json.dumps(doc)


def save_controller(layer: FuzzyLayer, path: str | os.PathLike, rulebase: RuleBase | None = None) -> None:
    """Save a (tuned) layer in the controller-file format, atomically; :func:`load_controller` reads it back.

    Raises:
        InvalidLayerError: (a ValueError) the layer's numbers are not finite or degenerate
            (:func:`neurofuzzy.fuzzy.validity.check_layer`); nothing is written.
    """
    require_valid(layer, f"{path}: not written")
    write_text_atomic(path, format_document(controller_document(layer, rulebase)) + "\n")
