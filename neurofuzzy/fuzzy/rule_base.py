"""The rule base of a controller file: its variables, terms, output labels and rule table (docs/design.md §1, §6).

A :class:`RuleBase` is everything a controller file holds but the tuned numbers; reading a file gives one
(:mod:`neurofuzzy.fuzzy.controller_reader`), writing a layer uses one (:mod:`neurofuzzy.fuzzy.controller_writer`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

#: The controller file's format tag.
FORMAT = "neurofuzzy.controller/1"


class ControllerFileError(ValueError):
    """A controller file that cannot be read; the message names the file and the entry."""

    def __init__(self, path: str | os.PathLike, entry: str, problem: str) -> None:
        super().__init__(f"{path}: {entry}: {problem}")
        self.path, self.entry, self.problem = str(path), entry, problem


@dataclass(frozen=True)
class Term:
    """A linguistic term: a Gaussian of the given centre and width (standard deviation), or with ``slope`` a
    generalised bell 1 / (1 + |(x - centre) / width|^(2 slope)). A rule base's preset terms are Gaussians."""

    name: str
    centre: float
    width: float
    slope: float | None = None


@dataclass(frozen=True)
class InputVariable:
    """An input variable: its name, unit, universe ``(lo, hi)`` (input units) and terms, in order. The one type
    of "an input" for the rule base, the fuzzy-system description of the exports and the file readers."""

    name: str
    unit: str
    universe: tuple[float, float]
    terms: tuple[Term, ...]

    def term(self, name: str) -> Term:
        return next(t for t in self.terms if t.name == name)

    @property
    def range(self) -> tuple[float, float]:
        """The universe, as the .fis and .fll files call it."""
        return self.universe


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
