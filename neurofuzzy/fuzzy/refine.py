"""More named terms: a rule base with one more term on an input, its table grown by a named row or column.

Issue 19 item 4: where the controller needs more capacity it gets another linguistic term (a fourth ``d_obs``
term, say), not per-rule copies, so the tuned controller stays a table. :func:`insert_term` puts the new term
midway between a term and its right neighbour; its width makes it cross both at 0.5, and the terms are then
mapped onto the strong-partition constraints by the trainers' own projection
(:func:`~neurofuzzy.fuzzy.shared_layer.project_partition_`; only the neighbours' widths move), so the untrained
layer already satisfies them. The new row (or column) of the table starts from its two neighbours: each cell is
the output label nearest the mean of the neighbours' labels, a tie going to the label of the neighbour nearer the
universe's low end (for ``d_obs``: the nearer obstacle, the stronger turn).
"""

from __future__ import annotations

import dataclasses

import torch

from neurofuzzy.fuzzy.layer import crossing_width
from neurofuzzy.fuzzy.rule_base import RuleBase, Term
from neurofuzzy.fuzzy.shared_layer import PartitionConstraints, project_partition_

#: The tie-break tolerance between two labels' distances to a mean, in output units.
TIE = 1e-9


class AddedTermError(ValueError):
    """An ``--add-terms`` entry that cannot be parsed or inserted; the message says why."""


def parse_added_terms(text: str) -> list[tuple[str, str, str]]:
    """``"d_obs:S:MS,theta_obs:EZ:ER"`` -> ``[(input, after, name), ...]``; empty text gives none.

    Raises:
        AddedTermError: an entry that is not three non-empty ``:``-separated names.
    """
    out = []
    for entry in (e.strip() for e in text.split(",")):
        if not entry:
            continue
        parts = [p.strip() for p in entry.split(":")]
        if len(parts) != 3 or not all(parts):
            raise AddedTermError(f"{entry!r}: expected INPUT:AFTER:NAME (e.g. d_obs:S:MS)")
        out.append((parts[0], parts[1], parts[2]))
    return out


def _nearest_label(labels: dict[str, float], value: float, prefer: float) -> str:
    """The label nearest ``value``; of two equally near, the one nearer ``prefer``."""
    return min(labels, key=lambda k: (round(abs(labels[k] - value) / TIE), abs(labels[k] - prefer)))


def insert_term(base: RuleBase, input_name: str, after: str, name: str) -> RuleBase:
    """``base`` with term ``name`` inserted on input ``input_name`` between term ``after`` and the next one.

    Raises:
        AddedTermError: no such input, no such term, ``after`` is the last term, or ``name`` is taken.
    """
    m = next((i for i, v in enumerate(base.inputs) if v.name == input_name), None)
    if m is None:
        raise AddedTermError(f"the rule base has no input {input_name!r} (inputs: {[v.name for v in base.inputs]})")
    if m not in (base.row_input, base.column_input):
        raise AddedTermError(f"input {input_name!r} is neither the table's rows nor its columns")
    var = base.inputs[m]
    names = [t.name for t in var.terms]
    if after not in names:
        raise AddedTermError(f"input {input_name!r} has no term {after!r} (terms: {names})")
    i = names.index(after)
    if i == len(names) - 1:
        raise AddedTermError(f"term {after!r} is {input_name!r}'s last: a new term goes between two terms")
    if name in names:
        raise AddedTermError(f"input {input_name!r} already has a term {name!r}")
    left, right = var.terms[i], var.terms[i + 1]
    centre = (left.centre + right.centre) / 2
    new = Term(name, centre, crossing_width(centre - left.centre))
    terms = _onto_partition([*var.terms[: i + 1], new, *var.terms[i + 1 :]], var.universe)
    inputs = list(base.inputs)
    inputs[m] = dataclasses.replace(var, terms=tuple(terms))

    def between(a: str, b: str) -> str:  # the cell between neighbouring cells labelled a (lower side) and b
        return _nearest_label(base.labels, (base.labels[a] + base.labels[b]) / 2, base.labels[a])

    table = [list(row) for row in base.table]
    if m == base.row_input:
        table.insert(i + 1, [between(a, b) for a, b in zip(table[i], table[i + 1], strict=True)])
    else:
        for row in table:
            row.insert(i + 1, between(row[i], row[i + 1]))
    return dataclasses.replace(base, inputs=tuple(inputs), table=tuple(tuple(r) for r in table))


def _onto_partition(terms: list[Term], universe: tuple[float, float]) -> list[Term]:
    """The terms mapped onto the strong-partition constraints of their universe
    (:func:`~neurofuzzy.fuzzy.shared_layer.project_partition_`: for a midway insertion only widths move)."""
    centres = torch.tensor([[t.centre for t in terms]], dtype=torch.float64)
    widths = torch.tensor([[t.width for t in terms]], dtype=torch.float64)
    project_partition_(centres, widths, PartitionConstraints.for_universe(universe[0], universe[1], len(terms)))
    return [dataclasses.replace(t, centre=c, width=w) for t, c, w in zip(terms, centres[0].tolist(),
                                                                         widths[0].tolist(), strict=True)]  # fmt: skip


def refine(base: RuleBase, added: list[tuple[str, str, str]]) -> RuleBase:
    """``base`` with each ``(input, after, name)`` of ``added`` inserted in turn (:func:`insert_term`)."""
    for input_name, after, name in added:
        base = insert_term(base, input_name, after, name)
    return base


__all__ = ["AddedTermError", "insert_term", "parse_added_terms", "refine"]
