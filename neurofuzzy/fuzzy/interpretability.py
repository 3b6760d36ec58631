"""How readable a controller still is: a per-input report on its terms, for either layout.

For every input the report gives

- ``order_kept``: the terms are still in their linguistic order (LL < ML < ... < LR by centre). Per rule: every
  Gaussian of a rule in term j's column (or row) has its centre left of every Gaussian of term j + 1's;
- ``coverage``: the smallest, over the universe, of the largest membership (0: some input value belongs to no
  term; the paper's presets: 0.5);
- ``largest_neighbour_similarity``: the largest Jaccard similarity
  (:func:`~neurofuzzy.fuzzy.extraction.jaccard_similarity`) between a Gaussian of term j
  and one of term j + 1 (1: two neighbours have become indistinguishable);
- ``crossings``: for each neighbouring pair (j, j + 1), the membership at which they cross between their centres,
  exp(-d^2 / (2 (b_j + b_{j+1})^2)) (the presets: 0.5); per rule, the lowest over the pairs of rules' Gaussians.

For shared terms also the tuned terms and whether the strong partition holds (``constraints_hold``); for per-rule
controllers also the counts of :mod:`neurofuzzy.fuzzy.extraction`: rules whose Gaussians resemble another term
than their cell's, cells no rule names, cells named twice, Gaussians with a similarity below
:data:`SPIKE_SIMILARITY` to every term, widths at the floor.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np

from neurofuzzy.fuzzy.controller_file import layer_rulebase
from neurofuzzy.fuzzy.extraction import extract_rules, gaussian, jaccard_similarity
from neurofuzzy.fuzzy.shared_layer import FuzzyLayer

#: A tuned Gaussian less similar than this to every preset term counts as a spike.
SPIKE_SIMILARITY = 0.02
#: Points of the grid on which coverage is measured.
COVERAGE_POINTS = 4001


def _groups(layer: FuzzyLayer, m: int) -> list[list[tuple[float, float]]]:
    """The Gaussians (centre, width) of input m, grouped by the term of their cell, in term order."""
    base = layer_rulebase(layer)
    n_terms = len(base.inputs[m].terms)
    if layer.shares_terms:
        s = layer.term_slice(m)
        c = layer.term_centres.detach().cpu().double()[s].tolist()
        w = layer.term_widths.detach().cpu().double()[s].tolist()
        return [[(c[j], w[j])] for j in range(n_terms)]
    centres = layer.centres.detach().cpu().double()[:, m].tolist()
    widths = layer.widths.detach().cpu().double()[:, m].tolist()
    groups: list[list[tuple[float, float]]] = [[] for _ in range(n_terms)]
    for n, row in enumerate(base.rule_term_indices()):
        groups[row[m]].append((centres[n], widths[n]))
    return groups


def input_report(layer: FuzzyLayer, m: int) -> dict[str, Any]:
    """The report of input m (see the module docstring)."""
    variable = layer_rulebase(layer).inputs[m]
    groups = _groups(layer, m)
    everything = [g for group in groups for g in group]
    x = np.linspace(*variable.universe, COVERAGE_POINTS)
    envelope = np.max([gaussian(x, c, w) for c, w in everything], axis=0)
    order_kept, similarity, crossings = True, 0.0, []
    for left, right in itertools.pairwise(groups):
        order_kept &= max(c for c, _ in left) < min(c for c, _ in right)
        similarity = max(
            similarity,
            max(jaccard_similarity(ca, wa, cb, wb, variable.universe) for (ca, wa), (cb, wb) in
                itertools.product(left, right)),
        )  # fmt: skip
        crossings.append(min(math.exp(-0.5 * ((cb - ca) / (wa + wb)) ** 2)
                             for (ca, wa), (cb, wb) in itertools.product(left, right)))  # fmt: skip
    report: dict[str, Any] = {
        "order_kept": bool(order_kept),
        "coverage": float(envelope.min()),
        "largest_neighbour_similarity": float(similarity),
        "crossings": [float(c) for c in crossings],
    }
    if layer.shares_terms:
        report["terms"] = [
            {"name": t.name, "centre": group[0][0], "width": group[0][1]}
            for t, group in zip(variable.terms, groups, strict=True)
        ]
    return report


def interpretability_report(layer: FuzzyLayer) -> dict[str, Any]:
    """The whole report of a controller with a rule base: JSON-ready (plain numbers, strings, lists, dicts)."""
    base = layer_rulebase(layer)
    shared = layer.shares_terms
    report: dict[str, Any] = {
        "layout": "shared" if shared else "per-rule",
        "parameters": sum(p.numel() for p in layer.parameters()),
        "inputs": {v.name: input_report(layer, m) for m, v in enumerate(base.inputs)},
    }
    if shared:
        report["constrained"] = layer.constrained
        report["constraints_hold"] = layer.constraint_violations() == [] if layer.constraints else None
    else:
        extraction = extract_rules(layer)
        report["moved_rules"] = len(extraction.moved_rules)
        report["empty_cells"] = len(extraction.empty_cells())
        report["duplicate_cells"] = len(extraction.duplicate_cells())
        report["spikes"] = sum(
            1 for r in extraction.rules for a in r.antecedents if a.similarity < SPIKE_SIMILARITY
        )
        report["widths_at_floor"] = int((layer.widths.detach() <= layer.width_floor * (1 + 1e-9)).sum())
    return report


def report_markdown(report: dict[str, Any]) -> str:
    """The report as Markdown (a section of ``rules.md``)."""
    lines = ["## Interpretability", ""]
    layout = report["layout"]
    lines.append(f"Layout: **{layout}** ({report['parameters']} parameters)."
                 + (f" Strong partition: {'kept' if report.get('constraints_hold') else 'not kept'}"
                    f"{' (constrained)' if report.get('constrained') else ' (unconstrained)'}." if layout == "shared"
                    else ""))  # fmt: skip
    lines += ["", "| input | order kept | coverage | largest neighbour similarity | crossings |"]
    lines.append("|---|---|---|---|---|")
    for name, r in report["inputs"].items():
        crossings = ", ".join(f"{c:.2f}" for c in r["crossings"])
        lines.append(f"| {name} | {'yes' if r['order_kept'] else 'no'} | {r['coverage']:.3f} | "
                     f"{r['largest_neighbour_similarity']:.3f} | {crossings} |")  # fmt: skip
    if layout == "per-rule":
        lines += [
            "",
            f"- rules whose Gaussians resemble another term than their cell's: {report['moved_rules']} of 21",
            f"- cells named by no rule: {report['empty_cells']}; cells named by several: {report['duplicate_cells']}",
            f"- Gaussians with similarity below {SPIKE_SIMILARITY} to every term: {report['spikes']}",
            f"- widths at the floor: {report['widths_at_floor']}",
        ]
    else:
        lines += ["", "Tuned terms (centre, width):", ""]
        for name, r in report["inputs"].items():
            terms = ", ".join(f"{t['name']} ({t['centre']:.4g}, {t['width']:.4g})" for t in r["terms"])
            lines.append(f"- {name}: {terms}")
    return "\n".join(lines) + "\n"
