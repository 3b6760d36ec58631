"""Reading a controller file into a layer, and building the paper's controller (docs/design.md §6).

The format is described in :mod:`neurofuzzy.fuzzy.controller_file`. Every problem of a file is a
:class:`~neurofuzzy.fuzzy.rule_base.ControllerFileError` naming the file and the entry.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import torch

from neurofuzzy.fuzzy.generic_file import LAYOUT as GENERIC_LAYOUT
from neurofuzzy.fuzzy.generic_file import read_generic
from neurofuzzy.fuzzy.layer import WIDTH_FLOOR, TSFuzzyLayer
from neurofuzzy.fuzzy.rule_base import FORMAT, ControllerFileError, InputVariable, RuleBase, Term
from neurofuzzy.fuzzy.shared_layer import FuzzyLayer, SharedTermLayer
from neurofuzzy.fuzzy.validity import check_layer
from neurofuzzy.shipped import shipped_path

PAPER_CONTROLLER_PATH = shipped_path("paper_controller.json")  # package data; data/ in the repository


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
        text = data.decode("utf-8")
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


def paper_like(base: RuleBase) -> TSFuzzyLayer:
    """An untrained per-rule layer of ``base`` (its preset terms and labels), float64."""
    return _per_rule_layer(base, base.preset_parameters(), dtype=torch.float64)
