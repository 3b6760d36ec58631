"""Writing a (tuned) layer as a controller file (docs/design.md §6); the format is described in
:mod:`neurofuzzy.fuzzy.controller_file`. Floats are written with ``repr``: a saved layer loads back bit for bit.
"""

from __future__ import annotations

import json
import os
from typing import Any

from neurofuzzy.atomic import write_text_atomic
from neurofuzzy.fuzzy.controller_reader import paper_like
from neurofuzzy.fuzzy.generic_file import generic_document
from neurofuzzy.fuzzy.layer import require_paper_variant
from neurofuzzy.fuzzy.rule_base import FORMAT, RuleBase
from neurofuzzy.fuzzy.shared_layer import FuzzyLayer, SharedTermLayer
from neurofuzzy.fuzzy.validity import require_valid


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
    if layer.shares_terms:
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
