"""The human-editable controller file (docs/design.md §6): terms, output labels, the rule table, tuned rules.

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

The file's parts: the rule base (:mod:`neurofuzzy.fuzzy.rule_base`), reading and building
(:mod:`neurofuzzy.fuzzy.controller_reader`), writing (:mod:`neurofuzzy.fuzzy.controller_writer`); this module
gathers their public names.
"""

from neurofuzzy.fuzzy.controller_reader import (
    PAPER_CONTROLLER_PATH,
    build_controller,
    load_controller,
    paper_controller,
    paper_like,
    read_controller_file,
    read_document,
    shared_layer,
)
from neurofuzzy.fuzzy.controller_writer import controller_document, format_document, layer_rulebase, save_controller
from neurofuzzy.fuzzy.rule_base import FORMAT, ControllerFileError, InputVariable, RuleBase, Term

__all__ = [
    "FORMAT",
    "PAPER_CONTROLLER_PATH",
    "ControllerFileError",
    "InputVariable",
    "RuleBase",
    "Term",
    "build_controller",
    "controller_document",
    "format_document",
    "layer_rulebase",
    "load_controller",
    "paper_controller",
    "paper_like",
    "read_controller_file",
    "read_document",
    "save_controller",
    "shared_layer",
]
