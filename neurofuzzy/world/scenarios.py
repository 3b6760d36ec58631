"""Scenario suites (docs/design.md §5): a start pose, a target and one or several circular obstacles per scenario.

A scenario file is a CSV with the columns below (an optional ``id`` column; extra columns are ignored).
Angles in radians, REP 103 (x forward, y left, counter-clockwise positive):

================  =======  ==================================================
column            unit     meaning
================  =======  ==================================================
``start_x``       units    start position of the reference point (rear axle)
``start_y``       units
``start_theta``   rad      start heading
``goal_x``        units    target position
``goal_y``        units
``obstacle_x``    units    obstacle centre
``obstacle_y``    units
``obstacle_r``    units    obstacle radius, > 0
``id``            text     optional name; default ``row<N>`` (N from 1)
``obstacles``     WKT      optional: obstacles of any shape (:mod:`neurofuzzy.world.shapes`)
================  =======  ==================================================

Several obstacles: the k-th obstacle (k = 2, 3, ...) adds the group ``obstacle<k>_x, obstacle<k>_y,
obstacle<k>_r``, its three cells left empty where a scenario has fewer. A file without such groups is the
one-obstacle case and loads as before.

**Shapes.** An optional ``obstacles`` column holds one WKT geometry per row (``POLYGON``, ``MULTIPOLYGON``,
``LINESTRING``, ``MULTILINESTRING``, a ``GEOMETRYCOLLECTION`` of them; units, world frame), e.g.
``POLYGON ((40 -5, 60 -5, 60 5, 40 5, 40 -5))`` or ``LINESTRING (0 10, 100 10)`` for a wall; an empty cell is
none. In a row with shapes the first disc's three cells may be left empty (a world without discs). A file
without the column loads as before.

The shipped suites in ``data/scenarios/`` are made by this module's command line::

    python -m neurofuzzy.world.scenarios --n 300 --seed 1 --out data/scenarios/train.csv
    python -m neurofuzzy.world.scenarios --n 300 --seed 2 --out data/scenarios/validation.csv
    python -m neurofuzzy.world.scenarios --n 300 --seed 3 --out data/scenarios/test.csv
    python -m neurofuzzy.world.scenarios --canonical --out data/scenarios/canonical.csv
    python -m neurofuzzy.world.scenarios --cluttered --n 300 --seed 11 --out data/scenarios/cluttered-train.csv
    python -m neurofuzzy.world.scenarios --cluttered --n 300 --seed 12 --out data/scenarios/cluttered-validation.csv
    python -m neurofuzzy.world.scenarios --cluttered --n 300 --seed 13 --out data/scenarios/cluttered-test.csv
"""

from __future__ import annotations

import csv
import math
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass, fields
from pathlib import Path

import torch

from neurofuzzy.atomic import atomic_path
from neurofuzzy.shipped import shipped_path
from neurofuzzy.world.obstacles import Obstacles, clearance, pad_discs, segments_from_padded
from neurofuzzy.world.shapes import parse_shapes, shapes_tensor
from neurofuzzy.world.table_files import MAGNITUDE_LIMIT, MAGNITUDE_TEXT, delimiter_problem, not_a_regular_file

#: The numeric columns of a scenario file, in order.
COLUMNS = ("start_x", "start_y", "start_theta", "goal_x", "goal_y", "obstacle_x", "obstacle_y", "obstacle_r")

SCENARIO_DIR = shipped_path("scenarios")  # the shipped suites (package data; data/scenarios in the repository)
CANONICAL_PATH = SCENARIO_DIR / "canonical.csv"
TRAIN_PATH = SCENARIO_DIR / "train.csv"
VALIDATION_PATH = SCENARIO_DIR / "validation.csv"
TEST_PATH = SCENARIO_DIR / "test.csv"
CLUTTERED_TRAIN_PATH = SCENARIO_DIR / "cluttered-train.csv"
CLUTTERED_VALIDATION_PATH = SCENARIO_DIR / "cluttered-validation.csv"
CLUTTERED_TEST_PATH = SCENARIO_DIR / "cluttered-test.csv"

#: The optional column of WKT shapes.
SHAPES_COLUMN = "obstacles"
#: ``obstacle<k>_x`` etc. for k >= 2.
_GROUP = re.compile(r"^obstacle(\d+)_(x|y|r)$")
#: A start heading in radians lies within +-2 pi (a little slack); one in degrees is beyond it but near 0.
HEADING_LIMIT = 2 * math.pi + 1e-6


def obstacle_columns(k: int) -> tuple[str, str, str]:
    """The three columns of the k-th obstacle (k from 1): ``obstacle_x, ...`` for k = 1, else ``obstacle<k>_x, ...``."""
    stem = "obstacle" if k == 1 else f"obstacle{k}"
    return (f"{stem}_x", f"{stem}_y", f"{stem}_r")


class ScenarioFileError(ValueError):
    """A scenario file that cannot be used; the message names the file, the row and the column."""

    def __init__(self, path: str | os.PathLike, row: int | None, column: str | None, problem: str) -> None:
        where = str(path)
        if row is not None:
            where += f", row {row} (line {row + 1})"
        if column is not None:
            where += f", column {column!r}"
        super().__init__(f"{where}: {problem}")
        self.path, self.row, self.column, self.problem = str(path), row, column, problem


@dataclass
class Scenarios:
    """R scenarios as ``(R,)`` tensors (float64 when loaded or generated); see the module table for units.

    The fields are the file's columns: ``obstacle_x, obstacle_y, obstacle_r`` the first obstacle of every
    scenario, ``extra_obstacles`` ``(R, K-1, 3)`` ``[x, y, r]`` the 2nd to K-th, a NaN row where a scenario has
    fewer (None: one obstacle each), ``shapes`` the WKT cells. :meth:`obstacles` converts them, once, to the
    :class:`~neurofuzzy.world.obstacles.Obstacles` that everything downstream takes.
    """

    start_x: torch.Tensor
    start_y: torch.Tensor
    start_theta: torch.Tensor
    goal_x: torch.Tensor
    goal_y: torch.Tensor
    obstacle_x: torch.Tensor
    obstacle_y: torch.Tensor
    obstacle_r: torch.Tensor
    ids: list[str]
    extra_obstacles: torch.Tensor | None = None
    shapes: list[str] | None = None

    def __post_init__(self) -> None:
        n = len(self.ids)
        for name in COLUMNS:
            t = getattr(self, name)
            if t.dim() != 1 or t.shape[0] != n:
                raise ValueError(f"Scenarios.{name}: expected shape ({n},), got {tuple(t.shape)}")
        e = self.extra_obstacles
        if e is not None:
            if e.dim() != 3 or e.shape[0] != n or e.shape[2] != 3:
                raise ValueError(f"Scenarios.extra_obstacles: expected shape ({n}, K-1, 3), got {tuple(e.shape)}")
            if e.shape[1] == 0:
                self.extra_obstacles = None
        if self.shapes is not None:
            if len(self.shapes) != n:
                raise ValueError(f"Scenarios.shapes: expected {n} WKT cells, got {len(self.shapes)}")
            if not any(t.strip() for t in self.shapes):
                self.shapes = None

    @property
    def needs_world(self) -> bool:
        """True when a scenario has a shape or no first disc (the simulator does not compact such batches)."""
        return self.shapes is not None or bool(torch.isnan(self.obstacle_r).any())

    def obstacles(self) -> Obstacles:
        """Every obstacle as one :class:`~neurofuzzy.world.obstacles.Obstacles` (device and dtype of the
        scenarios): the discs ``(R, K, 3)`` (padding and an empty first disc masked) and the shapes' segments —
        the file's columns converted once, for the simulator, the expert and the metrics."""
        first = torch.stack([self.obstacle_x, self.obstacle_y, self.obstacle_r], dim=-1)  # (R, 3)
        world = Obstacles.from_columns(first, self.extra_obstacles)
        if self.shapes is None:
            return world
        seg, pid = shapes_tensor(self.shapes, dtype=self.start_x.dtype, device=self.start_x.device)
        return world.with_segments(*segments_from_padded(seg, pid))

    @property
    def max_obstacles(self) -> int:
        """K: the largest number of discs of any scenario (1 without extra obstacles)."""
        return 1 if self.extra_obstacles is None else 1 + self.extra_obstacles.shape[1]

    @property
    def n_obstacles(self) -> torch.Tensor:
        """``(R,)`` int64: how many discs each scenario has."""
        first = torch.stack([self.obstacle_x, self.obstacle_y, self.obstacle_r], dim=-1)
        return pad_discs(first, self.extra_obstacles)[1].sum(dim=-1)

    def _extra(self, fn) -> dict:  # noqa: ANN001 - applies fn to extra_obstacles when there are any
        return {} if self.extra_obstacles is None else {"extra_obstacles": fn(self.extra_obstacles)}

    def __len__(self) -> int:
        return len(self.ids)

    def tensors(self) -> dict[str, torch.Tensor]:
        """The eight ``(R,)`` tensors by column name."""
        return {name: getattr(self, name) for name in COLUMNS}

    def select(self, index: int | slice | Sequence[int] | torch.Tensor) -> Scenarios:
        """A sub-suite: an int, a slice, a list of ints or an index / bool tensor."""
        if isinstance(index, int):
            index = [index]
        if isinstance(index, slice):
            picked = list(range(len(self)))[index]
        else:
            idx = torch.as_tensor(index)
            if idx.dtype == torch.bool:
                idx = torch.nonzero(idx).flatten()
            picked = idx.tolist()
        pos = torch.tensor(picked, dtype=torch.long, device=self.start_x.device)
        extra = self._extra(lambda e: _trim(e[pos.to(e.device)]))
        if self.shapes is not None:
            extra["shapes"] = [self.shapes[i] for i in picked]
        return Scenarios(**{k: v[pos] for k, v in self.tensors().items()}, ids=[self.ids[i] for i in picked], **extra)

    def to(self, device: torch.device | str | None = None, dtype: torch.dtype | None = None) -> Scenarios:
        """A copy on ``device`` with floating ``dtype`` (None keeps the current one)."""
        extra = self._extra(lambda e: e.to(device=device, dtype=dtype))
        if self.shapes is not None:
            extra["shapes"] = list(self.shapes)
        return Scenarios(
            **{k: v.to(device=device, dtype=dtype) for k, v in self.tensors().items()}, ids=list(self.ids), **extra
        )

    @staticmethod
    def concat(parts: Sequence[Scenarios]) -> Scenarios:
        """Join several suites into one (one-obstacle and cluttered ones alike: the others pad with NaN)."""
        k = max(p.max_obstacles for p in parts)
        extra = {}
        if k > 1:
            rows = []
            for p in parts:
                e = p.extra_obstacles
                if e is None:
                    e = p.start_x.new_empty((len(p), 0, 3))
                pad = e.new_full((len(p), k - 1 - e.shape[1], 3), math.nan)
                rows.append(torch.cat([e, pad], dim=1))
            extra = {"extra_obstacles": torch.cat(rows)}
        if any(p.shapes is not None for p in parts):
            extra["shapes"] = [t for p in parts for t in (p.shapes or [""] * len(p))]
        return Scenarios(
            **{name: torch.cat([getattr(p, name) for p in parts]) for name in COLUMNS},
            ids=[i for p in parts for i in p.ids],
            **extra,
        )


def _trim(extra: torch.Tensor) -> torch.Tensor | None:
    """Drop trailing all-NaN obstacle slots (None when no extra obstacle is left)."""
    present = ~torch.isnan(extra).any(dim=-1)  # (R, K-1)
    used = torch.nonzero(present.any(dim=0)).flatten()
    k = int(used.max()) + 1 if used.numel() else 0
    return extra[:, :k] if k else None


def _check_geometry(s: Scenarios, path: str | os.PathLike) -> None:
    """Refuse non-positive radii and obstacles covering the start or the goal (row numbers from 1)."""
    obstacles = [(1, s.obstacle_x, s.obstacle_y, s.obstacle_r)]
    if s.extra_obstacles is not None:
        e = s.extra_obstacles
        obstacles += [(k + 2, e[:, k, 0], e[:, k, 1], e[:, k, 2]) for k in range(e.shape[1])]
    for k, ox, oy, r in obstacles:
        present = ~torch.isnan(r)
        bad_r = present & ~(r > 0)
        col = obstacle_columns(k)[2]
        for name, px, py in (("start", s.start_x, s.start_y), ("goal", s.goal_x, s.goal_y)):
            covered = present & (torch.hypot(px - ox, py - oy) <= r)
            for i in torch.nonzero(covered & ~bad_r).flatten().tolist()[:1]:
                raise ScenarioFileError(
                    path,
                    i + 1,
                    col,
                    f"the obstacle (centre {ox[i].item():g}, {oy[i].item():g}, radius "
                    f"{r[i].item():g}) covers the {name} ({px[i].item():g}, {py[i].item():g})",
                )
        for i in torch.nonzero(bad_r).flatten().tolist()[:1]:
            raise ScenarioFileError(path, i + 1, col, f"expected a radius > 0, got {r[i].item():g}")


def _check_shapes(s: Scenarios, path: str | os.PathLike) -> None:
    """Refuse a start or a goal inside a polygon or on a wall."""
    if s.shapes is None:
        return
    seg, pid = shapes_tensor(s.shapes)
    world = Obstacles.from_discs(s.start_x.new_zeros((len(s), 0, 3))).with_segments(*segments_from_padded(seg, pid))
    for name, px, py in (("start", s.start_x, s.start_y), ("goal", s.goal_x, s.goal_y)):
        for i in torch.nonzero(clearance(world, px, py) <= 0).flatten().tolist()[:1]:
            raise ScenarioFileError(path, i + 1, SHAPES_COLUMN, f"the {name} ({px[i].item():g}, {py[i].item():g}) "
                                    "is inside a polygon or on a wall")  # fmt: skip


def _number(path: Path, row_no: int, column: str, raw: str) -> float:
    """The cell as a float: finite, a heading within +-2 pi (radians), any other value within +-1e6 units."""
    try:
        v = float(raw)
    except ValueError:
        raise ScenarioFileError(path, row_no, column, f"expected a number, got {raw!r}") from None
    if not math.isfinite(v):
        raise ScenarioFileError(path, row_no, column, f"expected a finite number, got {raw!r}")
    if column == "start_theta" and abs(v) > HEADING_LIMIT:
        raise ScenarioFileError(
            path, row_no, column, f"{raw} is not a heading in radians (|start_theta| <= 2 pi expected); scenario "
            f"files hold radians (docs/design.md §5): was it written in degrees?"
        )  # fmt: skip
    if abs(v) > MAGNITUDE_LIMIT:
        raise ScenarioFileError(path, row_no, column, f"{raw} is beyond any workspace (|value| <= {MAGNITUDE_TEXT})")
    return v


def _check_start_goal_apart(s: Scenarios, path: str | os.PathLike) -> None:
    """Refuse a scenario whose start is its goal: nothing to navigate, and SPL's L_opt / max(L_opt, L) is 0/0."""
    same = torch.nonzero((s.start_x == s.goal_x) & (s.start_y == s.goal_y)).flatten().tolist()
    for i in same[:1]:
        raise ScenarioFileError(
            path, i + 1, "goal_x", f"the goal is the start ({s.goal_x[i].item():g}, {s.goal_y[i].item():g}): "
            "a scenario needs a goal away from its start"
        )  # fmt: skip


def _unique_id(path: Path, row_no: int, ident: str, seen: dict[str, int]) -> str:
    """``ident``, refused when an earlier row has it: ids name the drive files and figures made of a suite."""
    if ident in seen:
        raise ScenarioFileError(
            path, row_no, "id", f"the id {ident!r} is already the id of row {seen[ident]}: each scenario needs "
            "its own (rows without an id are named row<N>)"
        )  # fmt: skip
    seen[ident] = row_no
    return ident


def _groups(path: Path, header: list[str]) -> list[tuple[str, str, str]]:
    """The extra obstacle groups of a header, k = 2, 3, ... in order; an incomplete group is an error."""
    ks = sorted({int(m.group(1)) for h in header if (m := _GROUP.match(h)) and int(m.group(1)) >= 2})
    groups = []
    for k in ks:
        cols = obstacle_columns(k)
        for c in cols:
            if c not in header:
                raise ScenarioFileError(path, None, c, f"missing column: obstacle {k} needs {', '.join(cols)}")
        groups.append(cols)
    return groups


def load_scenarios(path: str | os.PathLike) -> Scenarios:
    """Read a scenario CSV into float64 tensors; raise :class:`ScenarioFileError` naming row and column.

    Extra obstacle groups (``obstacle<k>_x, _y, _r``, k >= 2) are read into ``extra_obstacles``; a group's
    three cells are all filled or all empty.
    """
    path = Path(path)
    if (why := not_a_regular_file(path)) is not None:  # stat before open: a FIFO would block forever
        raise ScenarioFileError(path, None, None, why)
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:  # -sig: tolerate a spreadsheet's BOM
            reader = csv.DictReader(f)
            header = [h.strip() for h in (reader.fieldnames or [])]
            reader.fieldnames = header
            missing = [c for c in COLUMNS if c not in header]
            if missing and (problem := delimiter_problem(header)):
                raise ScenarioFileError(path, None, None, problem)
            if missing:
                raise ScenarioFileError(path, None, missing[0], f"missing column (the header has {header})")
            groups = _groups(path, header)
            values: dict[str, list[float]] = {c: [] for c in COLUMNS}
            extra: list[list[list[float]]] = []
            ids: list[str] = []
            seen: dict[str, int] = {}
            shapes: list[str] = []
            for row_no, row in enumerate(reader, start=1):
                shape = (row.get(SHAPES_COLUMN) or "").strip()
                if shape:
                    try:
                        parse_shapes(shape)
                    except ValueError as e:
                        raise ScenarioFileError(path, row_no, SHAPES_COLUMN, str(e)) from None
                shapes.append(shape)
                no_disc = shape and not any((row.get(c) or "").strip() for c in COLUMNS[5:])
                for c in COLUMNS:
                    raw = (row.get(c) or "").strip()
                    values[c].append(math.nan if no_disc and c in COLUMNS[5:] else _number(path, row_no, c, raw))
                cells = []
                for cols in groups:
                    raws = [(row.get(c) or "").strip() for c in cols]
                    if not any(raws):
                        cells.append([math.nan] * 3)
                        continue
                    for c, raw in zip(cols, raws, strict=True):
                        if not raw:
                            raise ScenarioFileError(
                                path, row_no, c, f"incomplete obstacle: fill all of {', '.join(cols)} or none"
                            )
                    cells.append([_number(path, row_no, c, raw) for c, raw in zip(cols, raws, strict=True)])
                extra.append(cells)
                ident = (row.get("id") or "").strip() if "id" in header else ""
                ids.append(_unique_id(path, row_no, ident or f"row{row_no}", seen))
    except OSError as e:
        raise ScenarioFileError(path, None, None, f"cannot read: {e}") from e
    except UnicodeDecodeError as e:
        raise ScenarioFileError(path, None, None, f"not a UTF-8 text file (byte {e.start}): is it binary?") from e
    except csv.Error as e:
        raise ScenarioFileError(path, None, None, f"not a CSV file: {e}") from e
    if not ids:
        raise ScenarioFileError(path, None, None, "no scenarios (only a header)")
    more = {}
    if groups:
        trimmed = _trim(torch.tensor(extra, dtype=torch.float64))  # (R, K-1, 3)
        if trimmed is not None:
            more = {"extra_obstacles": trimmed}
    if any(shapes):
        more["shapes"] = shapes
    s = Scenarios(**{c: torch.tensor(values[c], dtype=torch.float64) for c in COLUMNS}, ids=ids, **more)
    _check_start_goal_apart(s, path)
    _check_geometry(s, path)
    _check_shapes(s, path)
    return s


def load_suites(paths: str | os.PathLike | Sequence[str | os.PathLike]) -> Scenarios:
    """Several scenario files as one suite, in order: a sequence of paths, or one string of paths joined by
    commas (``"data/scenarios/train.csv,data/scenarios/cluttered-train.csv"``)."""
    if isinstance(paths, (str, os.PathLike)):
        paths = [p.strip() for p in str(paths).split(",") if p.strip()]
    return Scenarios.concat([load_scenarios(p) for p in paths])


#: Both kinds of suite as one comma-separated setting (the run's validation default; aggregation uses the first).
DEFAULT_AGGREGATION_SUITES = f"{TRAIN_PATH},{CLUTTERED_TRAIN_PATH}"
DEFAULT_VALIDATION_SUITES = f"{VALIDATION_PATH},{CLUTTERED_VALIDATION_PATH}"


def save_scenarios(scenarios: Scenarios, path: str | os.PathLike) -> None:
    """Write a scenario CSV atomically (``id`` first, full float64 precision; empty cells for absent obstacles)."""
    cols = {c: getattr(scenarios, c).detach().to("cpu", torch.float64).tolist() for c in COLUMNS}
    k = scenarios.max_obstacles
    extra = [] if k == 1 else scenarios.extra_obstacles.detach().to("cpu", torch.float64).tolist()
    head = ["id", *COLUMNS, *(c for j in range(2, k + 1) for c in obstacle_columns(j))]
    head += [SHAPES_COLUMN] if scenarios.shapes is not None else []
    with atomic_path(path) as tmp, open(tmp, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(head)
        for i, ident in enumerate(scenarios.ids):
            more = []
            for x, y, r in extra[i] if extra else []:
                more += ["", "", ""] if math.isnan(r) else [repr(x), repr(y), repr(r)]
            more += [scenarios.shapes[i]] if scenarios.shapes is not None else []
            first = ["" if math.isnan(cols[c][i]) else repr(cols[c][i]) for c in COLUMNS]
            w.writerow((ident, *first, *more))


def canonical_scenario() -> Scenarios:
    """The paper's Fig. 7 setting: source at the origin facing the target, 100 units ahead, and an obstacle of
    radius 10 slightly off the straight line between them (so the avoidance side is unambiguous)."""
    one = {
        "start_x": 0.0,
        "start_y": 0.0,
        "start_theta": 0.0,
        "goal_x": 100.0,
        "goal_y": 0.0,
        "obstacle_x": 50.0,
        "obstacle_y": 2.0,
        "obstacle_r": 10.0,
    }
    return Scenarios(**{k: torch.tensor([v], dtype=torch.float64) for k, v in one.items()}, ids=["canonical"])


#: The generators live in :mod:`neurofuzzy.world.scenario_generators`; these names stay importable from here.
_GENERATED = ("GeneratorParams", "generate_scenarios", "ClutterParams", "generate_cluttered")


def __getattr__(name: str):  # noqa: ANN202 - PEP 562 lazy re-export (the generators import this module)
    if name in _GENERATED:
        from neurofuzzy.world import scenario_generators

        return getattr(scenario_generators, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def main(argv: Sequence[str] | None = None) -> None:
    """Command line: write a generated suite or the canonical scenario (:func:`scenario_generators.main`)."""
    from neurofuzzy.world.scenario_generators import main as generate_main

    generate_main(argv)


if __name__ == "__main__":
    main()

# dataclass field order must match COLUMNS + ids (positional construction above relies on it).
assert tuple(f.name for f in fields(Scenarios))[: len(COLUMNS) + 1] == (*COLUMNS, "ids")
