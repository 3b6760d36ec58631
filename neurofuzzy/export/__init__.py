"""Exports of a (tuned) controller: rule tables, MATLAB/Octave ``.fis`` and fuzzylite ``.fll`` (docs/design.md §6).

``export_all(layer, out_dir)`` writes, each atomically:

================== =====================================================================================
``rules.md``       the tuned Table 1, the per-rule detail (:func:`neurofuzzy.export.tables.rules_markdown`) and
                   the interpretability report (:mod:`neurofuzzy.fuzzy.interpretability`)
``rules.csv``      the tuned 3 × 7 grid (:func:`neurofuzzy.export.tables.rules_csv`)
``controller.fis`` MATLAB / Octave Sugeno system (:mod:`neurofuzzy.export.fis`)
``controller.fll`` fuzzylite Takagi–Sugeno engine (:mod:`neurofuzzy.export.fll`)
================== =====================================================================================

Every layer is first described once (:class:`~neurofuzzy.export.system.FuzzySystem`): a Table-1 controller by
:func:`~neurofuzzy.export.system.describe`, any other layer (gbell terms, linear consequents, several outputs:
an ``ANFISRegressor``'s ``layer_``, a generic ``controller.json`` or ``.fis``) by
:func:`~neurofuzzy.export.system.layer_system`; one writer per format writes either. The rule tables, laid out
like Table 1, are written for Table-1 controllers only (:data:`SKIPPED` says why). A degenerate layer
(:func:`neurofuzzy.fuzzy.validity.check_layer`) is refused before anything is written.

Command line: ``python -m neurofuzzy.export CONTROLLER --to DIR``.
"""

from __future__ import annotations

import os
from pathlib import Path

from neurofuzzy.atomic import write_text_atomic
from neurofuzzy.export.fis import (
    FisFormatError,
    fis_text,
    layer_fis_text,
    parse_fis,
    read_fis,
    write_fis,
    write_layer_fis,
)
from neurofuzzy.export.fll import fll_text, layer_fll_text, write_fll, write_layer_fll
from neurofuzzy.export.system import (
    FuzzySystem,
    Variant,
    describe,
    is_table_controller,
    layer_system,
    system_of,
    to_layer,
)
from neurofuzzy.export.tables import rules_csv, rules_markdown
from neurofuzzy.fuzzy.extraction import extract_rules
from neurofuzzy.fuzzy.interpretability import interpretability_report, report_markdown
from neurofuzzy.fuzzy.shared_layer import FuzzyLayer
from neurofuzzy.fuzzy.validity import InvalidLayerError, require_valid

__all__ = [
    "FisFormatError",
    "FuzzySystem",
    "InvalidLayerError",
    "is_table_controller",
    "layer_system",
    "system_of",
    "layer_fis_text",
    "layer_fll_text",
    "describe",
    "export_all",
    "fis_text",
    "fll_text",
    "parse_fis",
    "read_fis",
    "rules_csv",
    "rules_markdown",
    "to_layer",
    "to_onnx",
    "write_fis",
    "write_fll",
    "write_layer_fis",
    "write_layer_fll",
]

#: Why the rule tables are not written for a generic layer.
SKIPPED = "rules.md, rules.csv: not written (the rule tables are laid out like Table 1: two inputs, one output, " \
    "Gaussian terms, constant rules, and a rule table)"


def __getattr__(name: str):
    """``neurofuzzy.export.to_onnx`` is imported on first use, so that the core import needs no ``onnx``."""
    if name == "to_onnx":
        from neurofuzzy.export.onnx import to_onnx

        return to_onnx
    raise AttributeError(f"module 'neurofuzzy.export' has no attribute {name!r}")


def export_all(
    layer: FuzzyLayer, out_dir: str | os.PathLike, name: str = "neurofuzzy", variant: Variant = "auto"
) -> dict[str, Path]:
    """Write rules.md, rules.csv, controller.fis and controller.fll of ``layer`` into ``out_dir`` (a generic layer:
    controller.fis and controller.fll only, see the module docstring).

    Args:
        layer: any layer; a Table-1 controller (:func:`is_table_controller`) gets the rule tables too.
        out_dir: created if missing.
        name: system name inside .fis / .fll.
        variant: term layout of .fis / .fll, see :func:`neurofuzzy.export.system.describe`.

    Returns:
        file name -> path written, e.g. ``{"rules.md": Path(".../rules.md"), ...}``.

    Raises:
        InvalidLayerError: (a ValueError) non-finite or degenerate numbers; nothing is written.
        ValueError: a bad name, or ``variant`` other than "auto" for a generic layer.
    """
    out = Path(out_dir)
    require_valid(layer, f"{out}: nothing written")
    system = system_of(layer, name=name, variant=variant)
    if not is_table_controller(layer):
        return _write_all(out, {"controller.fis": fis_text(system), "controller.fll": fll_text(system)})
    extraction = extract_rules(layer)
    texts = {
        "rules.md": rules_markdown(extraction, shared=layer.shares_terms)
        + "\n" + report_markdown(interpretability_report(layer)),
        "rules.csv": rules_csv(extraction),
        "controller.fis": fis_text(system),
        "controller.fll": fll_text(system),
    }
    return _write_all(out, texts)


def _write_all(out: Path, texts: dict[str, str]) -> dict[str, Path]:
    written = {}
    for file_name, text in texts.items():
        write_text_atomic(out / file_name, text)
        written[file_name] = out / file_name
    return written
