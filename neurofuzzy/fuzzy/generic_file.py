"""The controller file of a *generic* layer (no Table-1 rule base: any number of inputs and outputs, Gaussian or
gbell terms, order 0 or 1), e.g. an ``ANFISRegressor``'s ``layer_`` or a layer read from a generic ``.fis``.

Shared terms (:class:`~neurofuzzy.fuzzy.shared_layer.SharedTermLayer`)::

    {"format": "neurofuzzy.controller/1", "layout": "generic", "terms": "shared", "dtype": "float64",
     "membership": "gbell", "order": 1, "width_floor": 0.001,
     "inputs":  [{"name": "x1", "universe": [lo, hi],
                  "terms": [{"name": "mf1", "centre": c, "width": a, "slope": b}, ...]}, ...],
     "outputs": [{"name": "y1"}, ...],
     "rules":   [{"if": ["mf1", "mf2"], "constant": [r_1 ... r_K], "coefficients": [[p_1 ... p_M], ...K]}, ...]}

``"if"`` names one term per input, in the order of ``"inputs"``; ``"slope"`` only for gbell, ``"coefficients"``
only for order 1 (one list of M per output). Per-rule terms (:class:`~neurofuzzy.fuzzy.layer.TSFuzzyLayer`,
``"terms": "per-rule"``): the inputs have no ``"terms"``, and each rule holds its own ``"centres"``,
``"widths"`` (and ``"slopes"``) lists of M instead of ``"if"``. Floats are written with ``repr``: a saved layer
loads back with bit-identical parameters. Names and universes come from :func:`neurofuzzy.fuzzy.variables.variables_of`
and are given back to the loaded layer (``layer.variables``).
"""

from __future__ import annotations

import torch

from neurofuzzy.fuzzy.layer import TSFuzzyLayer
from neurofuzzy.fuzzy.memberships import MEMBERSHIPS
from neurofuzzy.fuzzy.shared_layer import FuzzyLayer, SharedTermLayer
from neurofuzzy.fuzzy.variables import attach_variables, term_name, variables_of

LAYOUT = "generic"


def _rows(t: torch.Tensor) -> list:
    return t.detach().cpu().double().tolist()


def generic_document(layer: FuzzyLayer, format_name: str) -> dict:
    """The JSON document of any layer (see the module docstring)."""
    v = variables_of(layer)
    shared = layer.shares_terms
    doc = {
        "format": format_name, "layout": LAYOUT, "terms": "shared" if shared else "per-rule",
        "dtype": str(layer.singletons.dtype).removeprefix("torch."), "membership": layer.membership,
        "order": layer.order, "width_floor": layer.width_floor,
    }  # fmt: skip
    inputs = [{"name": name, "universe": list(u)} for name, u in zip(v.input_names, v.universes, strict=True)]
    singletons = _rows(layer.singletons)  # (N, K)
    coefficients = None if layer.coefficients is None else _rows(layer.coefficients.permute(0, 2, 1))  # (N, K, M)
    rules = [{} for _ in range(layer.n_rules)]
    if shared:
        c, w = _rows(layer.term_centres), _rows(layer.term_widths)
        s = None if layer.term_slopes is None else _rows(layer.term_slopes)
        for m, entry in enumerate(inputs):
            entry["terms"] = []
            for j, t in enumerate(range(layer.offsets[m], layer.offsets[m + 1])):
                term = {"name": term_name(layer, m, j), "centre": c[t], "width": w[t]}
                if s is not None:
                    term["slope"] = s[t]
                entry["terms"].append(term)
        index = (layer.rule_index.cpu() - torch.tensor(layer.offsets[:-1])).tolist()  # (N, M)
        for n, rule in enumerate(rules):
            rule["if"] = [inputs[m]["terms"][j]["name"] for m, j in enumerate(index[n])]
    else:
        c, w = _rows(layer.centres), _rows(layer.widths)
        s = None if layer.slopes is None else _rows(layer.slopes)
        for n, rule in enumerate(rules):
            rule["centres"], rule["widths"] = c[n], w[n]
            if s is not None:
                rule["slopes"] = s[n]
    for n, rule in enumerate(rules):
        rule["constant"] = singletons[n]
        if coefficients is not None:
            rule["coefficients"] = coefficients[n]
    return {**doc, "inputs": inputs, "outputs": [{"name": name} for name in v.output_names], "rules": rules}


def read_generic(r, doc: dict, dtype: torch.dtype | None, device) -> FuzzyLayer:
    """The layer of a generic document; ``r`` is the controller file's reader (its errors name the entry)."""
    membership = r.text(r.get(doc, "membership", ""), "membership")
    if membership not in MEMBERSHIPS:
        raise r.fail("membership", f"expected one of {list(MEMBERSHIPS)}, got {membership!r}")
    order = r.get(doc, "order", "")
    if order not in (0, 1) or isinstance(order, bool):
        raise r.fail("order", f"expected 0 or 1, got {order!r}")
    layout = r.get(doc, "terms", "")
    if layout not in ("shared", "per-rule"):
        raise r.fail("terms", f"expected 'shared' or 'per-rule', got {layout!r}")
    floor = r.number(r.get(doc, "width_floor", ""), "width_floor", positive=True)
    gbell = membership == "gbell"

    raw_inputs = r.seq(r.get(doc, "inputs", ""), "inputs")
    if not raw_inputs:
        raise r.fail("inputs", "expected at least one input")
    names, universes, term_names, terms = [], [], [], []
    for m, raw in enumerate(raw_inputs):
        e = f"inputs[{m}]"
        raw = r.obj(raw, e)
        names.append(r.text(r.get(raw, "name", e), f"{e}.name"))
        lo, hi = r.numbers(r.get(raw, "universe", e), f"{e}.universe", 2)
        if not lo < hi:
            raise r.fail(f"{e}.universe", f"expected lo < hi, got [{lo}, {hi}]")
        universes.append((lo, hi))
        if layout == "shared":
            raw_terms = r.seq(r.get(raw, "terms", e), f"{e}.terms")
            if not raw_terms:
                raise r.fail(f"{e}.terms", "expected at least one term")
            these = []
            for j, t in enumerate(raw_terms):
                ej = f"{e}.terms[{j}]"
                t = r.obj(t, ej)
                these.append((
                    r.text(r.get(t, "name", ej), f"{ej}.name"), r.number(r.get(t, "centre", ej), f"{ej}.centre"),
                    r.number(r.get(t, "width", ej), f"{ej}.width", positive=True),
                    r.number(r.get(t, "slope", ej), f"{ej}.slope", positive=True) if gbell else None,
                ))  # fmt: skip
            term_names.append([t[0] for t in these])
            if len(set(term_names[-1])) != len(these):
                raise r.fail(f"{e}.terms", f"duplicate term names in {term_names[-1]}")
            terms.append(these)
    if len(set(names)) != len(names):
        raise r.fail("inputs", f"duplicate input names in {names}")
    raw_outputs = r.seq(r.get(doc, "outputs", ""), "outputs")
    if not raw_outputs:
        raise r.fail("outputs", "expected at least one output")
    outputs = [r.text(r.get(r.obj(o, f"outputs[{k}]"), "name", f"outputs[{k}]"), f"outputs[{k}].name")
               for k, o in enumerate(raw_outputs)]  # fmt: skip
    m_in, k_out = len(names), len(outputs)

    raw_rules = r.seq(r.get(doc, "rules", ""), "rules")
    if not raw_rules:
        raise r.fail("rules", "expected at least one rule")
    table, premises, singletons, coefficients = [], [], [], []
    for n, rule in enumerate(raw_rules):
        e = f"rules[{n}]"
        rule = r.obj(rule, e)
        if layout == "shared":
            chosen = r.seq(r.get(rule, "if", e), f"{e}.if", m_in)
            row = []
            for m, name in enumerate(chosen):
                if name not in term_names[m]:
                    raise r.fail(f"{e}.if[{m}]", f"expected a term of {names[m]!r} ({term_names[m]}), got {name!r}")
                row.append(term_names[m].index(name))
            table.append(row)
        else:
            premises.append([
                r.numbers(r.get(rule, "centres", e), f"{e}.centres", m_in),
                r.numbers(r.get(rule, "widths", e), f"{e}.widths", m_in, positive=True),
                r.numbers(r.get(rule, "slopes", e), f"{e}.slopes", m_in, positive=True) if gbell else None,
            ])  # fmt: skip
        singletons.append(r.numbers(r.get(rule, "constant", e), f"{e}.constant", k_out))
        if order:
            rows = r.seq(r.get(rule, "coefficients", e), f"{e}.coefficients", k_out)
            coefficients.append([r.numbers(p, f"{e}.coefficients[{k}]", m_in) for k, p in enumerate(rows)])

    f64 = {"dtype": torch.float64}
    kwargs = {"width_floor": floor, "dtype": dtype, "device": device, "membership": membership, "order": order}
    with torch.no_grad():
        if layout == "shared":
            layer = SharedTermLayer([len(t) for t in terms], table, k_out, universes, constrained=False, **kwargs)
            flat = [t for ts in terms for t in ts]
            layer.term_centres.copy_(torch.tensor([t[1] for t in flat], **f64))
            layer.term_widths.copy_(torch.tensor([t[2] for t in flat], **f64))
            if gbell:
                layer.term_slopes.copy_(torch.tensor([t[3] for t in flat], **f64))
        else:
            layer = TSFuzzyLayer(m_in, len(raw_rules), k_out, **kwargs)
            layer.centres.copy_(torch.tensor([p[0] for p in premises], **f64))
            layer.widths.copy_(torch.tensor([p[1] for p in premises], **f64))
            if gbell:
                layer.slopes.copy_(torch.tensor([p[2] for p in premises], **f64))
        layer.singletons.copy_(torch.tensor(singletons, **f64))
        if order:
            layer.coefficients.copy_(torch.tensor(coefficients, **f64).permute(0, 2, 1))  # (N, K, M) -> (N, M, K)
    attach_variables(layer, names, universes, outputs, term_names if layout == "shared" else None)
    return layer
