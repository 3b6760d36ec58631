"""Drive files (design.md §4) and the demonstration data set the trainer learns from.

A **drive file** is a CSV, one row per time step, angles in radians (REP 103). Row ``i`` holds the pose
*before* step ``i`` and the steering angle commanded at it:

==================================================  =======  ================================================
column                                              unit     meaning
==================================================  =======  ================================================
``t``                                               s        time, strictly increasing
``x``, ``y``                                        units    position of the front-wheel reference point
``theta``                                           rad      heading, counter-clockwise positive
``phi``                                             rad      steering angle commanded at this step
``v``                                               units/s  forward speed
``goal_x``, ``goal_y``                              units    target (constant within a drive)
``obstacle_x``, ``obstacle_y``, ``obstacle_r``      units    obstacle circle (constant within a drive, r > 0)
``theta_des`` (optional)                            rad      the heading the expert meant to hold (its intent)
==================================================  =======  ================================================

Several obstacles: the k-th (k = 2, 3, ...) adds ``obstacle<k>_x, obstacle<k>_y, obstacle<k>_r``, constant within
the drive, its three cells empty in every row where a drive has fewer; the inputs are then those of the nearest
obstacle surface in view (:func:`neurofuzzy.world.navigation.perceive_scene`).

Other columns are allowed and ignored. A folder of drive files (``*.csv``, read in name order) is a data set.

From each row the loader derives the inputs ``theta_obs`` (deg) and ``d_obs`` (units) with
:func:`neurofuzzy.world.navigation.perceive`, and the target ``theta_rep`` (deg): the repulsive angle that, through
the composition and steering law, reproduces the commanded ``phi``
(:func:`neurofuzzy.world.navigation.invert_steering`).
What it leaves out is counted, never dropped silently (:class:`LoadSummary`):

- rows where the obstacle is **unseen** carry no target for the repulsive controller;
- at a **saturated** step (``|phi|`` at the steering limit) ``phi`` only bounds ``theta_rep``. If the drive
  has a ``theta_des`` column (the scripted expert writes one) the target there is the expert's intent,
  ``theta_rep = degrees(wrap(theta_att - theta_des))``; otherwise the row is left out.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, NamedTuple

import numpy as np
import pandas as pd
import torch
from torch.utils.data import Dataset

from neurofuzzy.atomic import atomic_path
from neurofuzzy.safe_paths import same_file
from neurofuzzy.world.heading_check import heading_mismatch
from neurofuzzy.world.navigation import (
    DEFAULT_CONFIG,
    RobotConfig,
    attraction_angle,
    invert_steering,
    perceive_scene,
    steer,
    theta_rep_for_heading,
)
from neurofuzzy.world.scene import Scene
from neurofuzzy.world.table_files import MAGNITUDE_LIMIT, MAGNITUDE_TEXT, delimiter_problem, not_a_regular_file, plain

#: The columns every drive file has, in the order they are written.
DRIVE_COLUMNS: tuple[str, ...] = (
    "t",
    "x",
    "y",
    "theta",
    "phi",
    "v",
    "goal_x",
    "goal_y",
    "obstacle_x",
    "obstacle_y",
    "obstacle_r",
)
#: Columns that must not change within a drive.
CONSTANT_COLUMNS: tuple[str, ...] = ("goal_x", "goal_y", "obstacle_x", "obstacle_y", "obstacle_r")
#: Optional column: the heading (rad) the expert meant to hold; labels saturated steps.
INTENT_COLUMN = "theta_des"
#: ``|phi| >= phi_max - SATURATION_ATOL`` (rad) counts as saturated; covers files rounded to 6 decimals.
SATURATION_ATOL = 1e-6
#: Where ``theta_des`` is given, it must reproduce ``phi`` through the steering law to this many radians.
INTENT_TOLERANCE = 1e-3
#: Columns whose magnitude is bounded by :data:`MAGNITUDE_LIMIT` (positions, radius, speed).
MAGNITUDE_COLUMNS: tuple[str, ...] = ("x", "y", "v", "goal_x", "goal_y", "obstacle_x", "obstacle_y", "obstacle_r")
#: A heading in radians lies within +-2 pi (the simulator and the expert wrap it into [-pi, pi); a little slack
#: for unwrapped files); a heading in degrees is beyond it in all but a few degrees around 0.
HEADING_LIMIT = 2 * math.pi + 1e-6
#: No car steers beyond +-90 degrees; a steering angle written in degrees is beyond pi / 2 as soon as it turns.
STEERING_LIMIT = math.pi / 2 + 1e-6
#: ``(column, limit, the limit as the message writes it)`` of the unit check.
ANGLE_LIMITS = (("theta", HEADING_LIMIT, "2 pi"), ("theta_des", HEADING_LIMIT, "2 pi"), ("phi", STEERING_LIMIT, "pi/2"))

SaturatedPolicy = Literal["intent", "drop"]


class DriveFileError(ValueError):
    """A drive file (or folder of them) that cannot be read; the message names file, row and column."""


# --- one drive -------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Drive:
    """One validated drive file. Per-step columns are ``(T,)`` float64 tensors; the scene is scalars."""

    path: Path
    t: torch.Tensor
    x: torch.Tensor
    y: torch.Tensor
    theta: torch.Tensor
    phi: torch.Tensor
    v: torch.Tensor
    goal_x: float
    goal_y: float
    obstacle_x: float
    obstacle_y: float
    obstacle_r: float
    theta_des: torch.Tensor | None = None
    extra_obstacles: tuple[tuple[float, float, float], ...] = ()

    def __len__(self) -> int:
        return self.t.shape[0]

    def scene_at(self) -> Scene:
        """Every row's pose with the drive's target and obstacles, a :class:`~neurofuzzy.world.scene.Scene` of
        ``(T,)`` tensors (obstacles ``(T, K, 3)`` when there are several)."""
        first = [self.scene(c) for c in ("obstacle_x", "obstacle_y", "obstacle_r")]
        obstacles = mask = None
        if self.extra_obstacles:
            table = torch.tensor([[self.obstacle_x, self.obstacle_y, self.obstacle_r], *self.extra_obstacles],
                                 dtype=self.t.dtype)  # (K, 3)  # fmt: skip
            obstacles = table.expand(len(self), -1, -1)
            mask = torch.ones(obstacles.shape[:2], dtype=torch.bool)
        return Scene(self.x, self.y, self.theta, self.scene("goal_x"), self.scene("goal_y"), *first, obstacles, mask)

    def scene(self, name: str) -> torch.Tensor:
        """A constant column (e.g. ``"goal_x"``) broadcast to ``(T,)``."""
        return torch.full_like(self.t, getattr(self, name))


def _where(path: Path, row: int, column: str) -> str:
    """``file, row N (line L), column 'c'`` with N counting data rows from 1 and L the CSV line."""
    return f"{path}: row {row + 1} (line {row + 2}), column {column!r}"


def _validate(frame: pd.DataFrame, path: Path) -> dict[str, np.ndarray]:
    """Check a drive's frame; return its numeric columns as float64 arrays. Raises :class:`DriveFileError`."""
    missing = [c for c in DRIVE_COLUMNS if c not in frame.columns]
    if missing and (problem := delimiter_problem(list(frame.columns))):
        raise DriveFileError(f"{path}: {problem}")
    if missing:
        raise DriveFileError(
            f"{path}: missing column(s) {', '.join(map(repr, missing))}; a drive file needs {', '.join(DRIVE_COLUMNS)}"
        )
    if len(frame) == 0:
        raise DriveFileError(f"{path}: the file has no rows (a drive needs at least one time step)")
    wanted = list(DRIVE_COLUMNS) + ([INTENT_COLUMN] if INTENT_COLUMN in frame.columns else [])
    values: dict[str, np.ndarray] = {}
    for column in wanted:
        raw = frame[column]
        numeric = pd.to_numeric(raw, errors="coerce").to_numpy(dtype=np.float64, copy=True)
        bad = ~np.isfinite(numeric)
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            text = raw.iloc[row]
            if not isinstance(text, str) and not pd.isna(text):
                what = f"{plain(text)}, which is not finite"
            elif pd.isna(text) or text.strip() == "":
                what = "an empty cell (NaN)"
            elif np.isnan(numeric[row]) and not _is_nan_text(text):
                what = f"{text!r}, which is not a number"
            else:
                what = f"{text!r}, which is not finite"
            raise DriveFileError(f"{_where(path, row, column)}: expected a finite number, got {what}")
        values[column] = numeric
    t = values["t"]
    steps = np.flatnonzero(np.diff(t) <= 0)
    if steps.size:
        row = int(steps[0]) + 1
        raise DriveFileError(
            f"{_where(path, row, 't')}: time must increase, got {plain(t[row])} after {plain(t[row - 1])}"
        )
    _check_plausible(values, path)
    for column in CONSTANT_COLUMNS:
        col = values[column]
        changed = np.flatnonzero(col != col[0])
        if changed.size:
            row = int(changed[0])
            raise DriveFileError(
                f"{_where(path, row, column)}: {column} must be constant within a drive, got {plain(col[row])} "
                f"after {plain(col[0])} in row 1"
            )
    values["_groups"] = _extra_groups(frame, path)  # type: ignore[assignment]
    return values


def _first(bad: np.ndarray) -> int | None:
    rows = np.flatnonzero(bad)
    return int(rows[0]) if rows.size else None


def _check_plausible(values: Mapping[str, np.ndarray], path: Path) -> None:
    """Refuse values no drive can have: a radius or speed <= 0, magnitudes beyond :data:`MAGNITUDE_LIMIT`,
    and angles that cannot be radians (degrees written by mistake; see :data:`HEADING_LIMIT`)."""
    for column, what in (("obstacle_r", "the radius must be positive"), ("v", "the forward speed must be > 0")):
        if (row := _first(values[column] <= 0)) is not None:
            raise DriveFileError(f"{_where(path, row, column)}: {what}, got {plain(values[column][row])}")
    for column in MAGNITUDE_COLUMNS:
        if (row := _first(np.abs(values[column]) > MAGNITUDE_LIMIT)) is not None:
            raise DriveFileError(
                f"{_where(path, row, column)}: {plain(values[column][row])} is beyond any workspace "
                f"(|{column}| <= {MAGNITUDE_TEXT} expected)"
            )
    for column, limit, bound in ANGLE_LIMITS:
        if column in values and (row := _first(np.abs(values[column]) > limit)) is not None:
            raise DriveFileError(
                f"{_where(path, row, column)}: {plain(values[column][row])} is not an angle in radians "
                f"(|{column}| <= {bound} expected); drive files hold radians (design.md §4): was it written in "
                f"degrees?"
            )
    if (mismatch := heading_mismatch(values["x"], values["y"], values["theta"])) is not None:  # small degrees
        raise DriveFileError(f"{_where(path, mismatch[0], 'theta')}: {mismatch[1]}; drive files hold radians "
                             "(design.md §4): was it written in degrees?")  # fmt: skip


def _extra_groups(frame: pd.DataFrame, path: Path) -> list[tuple[float, float, float]]:
    """The drive's 2nd, 3rd, ... obstacles (constant columns, all three cells empty where absent)."""
    import re

    ks = sorted({int(m.group(1)) for c in frame.columns if (m := re.match(r"^obstacle(\d+)_(x|y|r)$", c))} - {0, 1})
    out = []
    for k in ks:
        cols = [f"obstacle{k}_{a}" for a in ("x", "y", "r")]
        for c in cols:
            if c not in frame.columns:
                raise DriveFileError(f"{path}: missing column {c!r}: obstacle {k} needs {', '.join(cols)}")
        raw = [frame[c] for c in cols]
        empty = [r.isna() | (r.astype(str).str.strip() == "") for r in raw]
        if all(bool(e.all()) for e in empty):
            continue
        vals = []
        for c, r, e in zip(cols, raw, empty, strict=True):
            num = pd.to_numeric(r, errors="coerce").to_numpy(dtype=np.float64)
            bad = np.flatnonzero(e.to_numpy() | ~np.isfinite(num))
            if bad.size:
                row = int(bad[0])
                raise DriveFileError(
                    f"{_where(path, row, c)}: expected a finite number (obstacle {k} is incomplete or not a number), "
                    f"got {r.iloc[row]!r}"
                )
            changed = np.flatnonzero(num != num[0])
            if changed.size:
                row = int(changed[0])
                raise DriveFileError(f"{_where(path, row, c)}: {c} must be constant within a drive")
            if abs(num[0]) > MAGNITUDE_LIMIT:
                raise DriveFileError(
                    f"{_where(path, 0, c)}: {plain(num[0])} is beyond any workspace (|{c}| <= {MAGNITUDE_TEXT} "
                    f"expected)"
                )
            vals.append(float(num[0]))
        if vals[2] <= 0:
            raise DriveFileError(f"{_where(path, 0, cols[2])}: the radius must be positive, got {plain(vals[2])}")
        out.append((vals[0], vals[1], vals[2]))
    return out


def _is_nan_text(text: object) -> bool:
    return isinstance(text, str) and text.strip().lower() in {"nan", "-nan", "+nan"}


def read_drive(path: str | os.PathLike) -> Drive:
    """Read and validate one drive file. Raises :class:`DriveFileError` naming the file, row and column."""
    path = Path(path)
    if (why := not_a_regular_file(path)) is not None:  # stat before open: a FIFO would block the reader forever
        raise DriveFileError(f"{path}: {why}")
    try:
        frame = pd.read_csv(path, dtype=str, keep_default_na=False, na_values=[""])
    except pd.errors.EmptyDataError:
        raise DriveFileError(f"{path}: the file is empty (no header, no rows)") from None
    except (OSError, pd.errors.ParserError, UnicodeDecodeError) as error:
        raise DriveFileError(f"{path}: cannot be read as CSV: {error}") from error
    frame.columns = [str(c).strip() for c in frame.columns]
    values = _validate(frame, path)
    per_step = {c: torch.from_numpy(values[c]) for c in ("t", "x", "y", "theta", "phi", "v")}
    scene = {c: float(values[c][0]) for c in CONSTANT_COLUMNS}
    intent = torch.from_numpy(values[INTENT_COLUMN]) if INTENT_COLUMN in values else None
    return Drive(path=path, **per_step, **scene, theta_des=intent, extra_obstacles=tuple(values["_groups"]))


def drive_paths(path: str | os.PathLike) -> list[Path]:
    """The drive files at ``path``: the file itself, or the ``*.csv`` files of a folder in name order.

    Every ``*.csv`` entry of a folder must be a regular file: a FIFO, socket or sub-folder so named is refused
    (checked with ``os.stat``, before anything is opened), never waited on or skipped silently.
    """
    path = Path(path)
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix.lower() == ".csv" and not p.name.startswith("."))
        if not files:
            raise DriveFileError(f"{path}: the folder holds no drive files (*.csv)")
        for file in files:
            if (why := not_a_regular_file(file)) is not None:
                raise DriveFileError(f"{file}: {why} (every *.csv of a data folder must be a drive file)")
        return files
    if not path.exists():
        raise DriveFileError(f"{path}: no such drive file or folder")
    return [path]


def read_drives(path: str | os.PathLike) -> list[Drive]:
    """Read every drive at ``path`` (a file or a folder); the first bad one raises :class:`DriveFileError`."""
    return [read_drive(p) for p in drive_paths(path)]


def write_drive(
    path: str | os.PathLike,
    *,
    t: object,
    x: object,
    y: object,
    theta: object,
    phi: object,
    v: object,
    goal_x: float,
    goal_y: float,
    obstacle_x: float,
    obstacle_y: float,
    obstacle_r: float,
    theta_des: object | None = None,
    extra: Mapping[str, object] | None = None,
    decimals: int | Mapping[str, int] | None = None,
    extra_obstacles: Sequence[tuple[float, float, float]] = (),
) -> Path:
    """Write one drive file atomically (temporary name, then rename) and return its path.

    Per-step arguments are ``(T,)`` tensors, arrays or sequences (scalars broadcast); ``extra`` adds columns.
    ``extra_obstacles`` are the 2nd, 3rd, ... obstacles ``(x, y, r)`` (columns ``obstacle<k>_x`` etc.).
    ``decimals`` rounds every value, or the named columns of a ``{column: decimals}`` mapping (``None`` writes
    full float64 precision, which reads back bit for bit).
    The drive is validated first, so a bad drive raises :class:`DriveFileError` and nothing is written.
    """
    path = Path(path)
    columns: dict[str, object] = dict(
        t=t,
        x=x,
        y=y,
        theta=theta,
        phi=phi,
        v=v,
        goal_x=goal_x,
        goal_y=goal_y,
        obstacle_x=obstacle_x,
        obstacle_y=obstacle_y,
        obstacle_r=obstacle_r,
    )
    for k, (ox, oy, orad) in enumerate(extra_obstacles, start=2):
        columns.update({f"obstacle{k}_x": ox, f"obstacle{k}_y": oy, f"obstacle{k}_r": orad})
    if theta_des is not None:
        columns[INTENT_COLUMN] = theta_des
    columns.update(extra or {})
    arrays = {name: _as_array(value) for name, value in columns.items()}
    n_rows = max((a.shape[0] for a in arrays.values() if a.ndim == 1), default=1)
    frame = pd.DataFrame({name: np.broadcast_to(a, (n_rows,)) for name, a in arrays.items()})
    if decimals is not None:
        frame = frame.round(dict(decimals) if isinstance(decimals, Mapping) else decimals)
    _validate(frame, path)
    with atomic_path(path) as tmp:
        frame.to_csv(tmp, index=False)
    return path


def _as_array(value: object) -> np.ndarray:
    if isinstance(value, torch.Tensor):
        value = value.detach().cpu().to(torch.float64).numpy()
    array = np.asarray(value, dtype=np.float64)
    if array.ndim > 1:
        raise ValueError(f"drive columns are (T,) or scalars, got shape {array.shape}")
    return array


# --- labels ----------------------------------------------------------------------------------------------


class DriveLabels(NamedTuple):
    """What the loader derives from one drive, each ``(T,)``."""

    theta_obs: torch.Tensor  # deg, fuzzy convention (negative = obstacle on the left)
    d_obs: torch.Tensor  # units to the obstacle surface
    seen: torch.Tensor  # bool
    theta_rep: torch.Tensor  # deg; NaN where no target is known (saturated without intent)
    saturated: torch.Tensor  # bool


def label_drive(
    drive: Drive, config: RobotConfig = DEFAULT_CONFIG, saturated: SaturatedPolicy = "intent"
) -> DriveLabels:
    """Inputs and target ``theta_rep`` (deg) for every row of ``drive`` (see the module docstring)."""
    if saturated not in ("intent", "drop"):
        raise ValueError(f"saturated must be 'intent' or 'drop', got {saturated!r}")
    p = perceive_scene(drive.scene_at(), config)
    theta_att = attraction_angle(drive.x, drive.y, drive.scene("goal_x"), drive.scene("goal_y"))
    inverse = invert_steering(drive.phi, drive.theta, theta_att, config, atol=SATURATION_ATOL)
    theta_rep = inverse.theta_rep.clone()
    if drive.theta_des is not None:
        # The intent must reproduce the commanded phi wherever phi is not saturated.
        phi_from_intent = steer(drive.theta_des, drive.theta, config)
        off = ((phi_from_intent - drive.phi).abs() > INTENT_TOLERANCE).nonzero()
        if off.numel():
            row = int(off[0])
            raise DriveFileError(
                f"{_where(drive.path, row, INTENT_COLUMN)}: theta_des={float(drive.theta_des[row])!r} rad "
                f"commands phi={float(phi_from_intent[row]):.6f} through the steering law, but the drive "
                f"commanded phi={float(drive.phi[row]):.6f} "
                f"(k_phi={config.k_phi}, phi_max={config.phi_max_deg} deg)"
            )
    if saturated == "intent" and drive.theta_des is not None:
        from_intent = theta_rep_for_heading(theta_att, drive.theta_des)
        theta_rep = torch.where(inverse.saturated, from_intent, theta_rep)
    else:
        theta_rep = torch.where(inverse.saturated, torch.full_like(theta_rep, math.nan), theta_rep)
    return DriveLabels(p.theta_obs, p.d_obs, p.seen, theta_rep, inverse.saturated)


# --- the data set ----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LoadSummary:
    """What the loader kept and what it left out, counted over the drives of a data set."""

    drives: int
    rows: int
    seen: int  # rows where the obstacle is seen
    unseen: int  # left out: no target for the repulsive controller
    saturated: int  # seen rows where |phi| is at the steering limit
    saturated_labelled: int  # ... of which labelled by the expert's intent (theta_des)
    saturated_dropped: int  # ... of which left out (no intent column, or saturated="drop")
    samples: int  # rows in the data set = seen - saturated_dropped

    def __str__(self) -> str:
        return (
            f"{self.drives} drives, {self.rows} rows: {self.samples} samples; left out "
            f"{self.unseen} unseen rows and {self.saturated_dropped} saturated rows without a known target "
            f"({self.saturated} seen rows saturated, {self.saturated_labelled} labelled by the expert's "
            f"intent)"
        )


_COUNT_NAMES = ("rows", "seen", "unseen", "saturated", "saturated_labelled", "saturated_dropped", "samples")


@dataclass(frozen=True, eq=False)
class DemonstrationSet(Dataset):
    """Samples from drive files as a torch Dataset: item ``i`` is ``(inputs[i] (2,), targets[i] (1,))``.

    Attributes:
        inputs: ``(S, 2)`` ``[theta_obs (deg), d_obs (units)]``, the layer's input order.
        targets: ``(S, 1)`` desired ``theta_rep`` (deg).
        drive_index: ``(S,)`` int64, which drive each sample comes from (index into ``paths``).
        row_index: ``(S,)`` int64, the sample's data row in its drive file (from 0).
        saturated: ``(S,)`` bool, samples labelled by the expert's intent at a saturated step.
        paths: ``(D,)`` the drive files.
        starts: ``(D, 3)`` first pose of each drive ``[x, y, theta]``; goals ``(D, 2)``; obstacles ``(D, 3)``
            ``[x, y, r]`` (float64, CPU): the drives' scenarios.
        counts: per-drive ``(D,)`` int64 tensors of the :class:`LoadSummary` fields.
    """

    inputs: torch.Tensor
    targets: torch.Tensor
    drive_index: torch.Tensor
    row_index: torch.Tensor
    saturated: torch.Tensor
    paths: tuple[str, ...]
    starts: torch.Tensor
    goals: torch.Tensor
    obstacles: torch.Tensor
    counts: dict[str, torch.Tensor] = field(repr=False)
    extra_obstacles: torch.Tensor | None = None  # (D, K-1, 3), NaN rows where a drive has fewer

    def __len__(self) -> int:
        return self.inputs.shape[0]

    def __getitem__(self, i: int) -> tuple[torch.Tensor, torch.Tensor]:
        return self.inputs[i], self.targets[i]

    @property
    def n_drives(self) -> int:
        return len(self.paths)

    @property
    def summary(self) -> LoadSummary:
        totals = {name: int(self.counts[name].sum()) for name in _COUNT_NAMES}
        return LoadSummary(drives=self.n_drives, **totals)

    def to(self, dtype: torch.dtype | None = None, device: torch.device | str | None = None) -> DemonstrationSet:
        """The same samples with ``inputs`` and ``targets`` in ``dtype`` on ``device`` (indices follow)."""
        return DemonstrationSet(
            inputs=self.inputs.to(dtype=dtype, device=device),
            targets=self.targets.to(dtype=dtype, device=device),
            drive_index=self.drive_index.to(device=device),
            row_index=self.row_index.to(device=device),
            saturated=self.saturated.to(device=device),
            paths=self.paths,
            starts=self.starts,
            goals=self.goals,
            obstacles=self.obstacles,
            counts=self.counts,
            extra_obstacles=self.extra_obstacles,
        )

    def subset(self, drives: Sequence[int]) -> DemonstrationSet:
        """The samples of the given drives (indices into ``paths``), renumbered in the order given."""
        drives = [int(d) for d in drives]
        if len(set(drives)) != len(drives) or any(not 0 <= d < self.n_drives for d in drives):
            raise ValueError(f"drive indices must be distinct and in [0, {self.n_drives}), got {drives}")
        order = torch.tensor(drives, dtype=torch.int64)
        new_index = torch.full((self.n_drives,), -1, dtype=torch.int64)
        new_index[order] = torch.arange(len(drives))
        mapped = new_index.to(self.drive_index.device)[self.drive_index]  # (S,) -1 where not kept
        keep = mapped >= 0
        # Keep drive order, rows in file order: sort the kept samples by (new drive, row).
        key = mapped[keep] * (int(self.row_index.max()) + 1 if len(self) else 1) + self.row_index[keep]
        perm = torch.argsort(key, stable=True)
        return DemonstrationSet(
            inputs=self.inputs[keep][perm],
            targets=self.targets[keep][perm],
            drive_index=mapped[keep][perm],
            row_index=self.row_index[keep][perm],
            saturated=self.saturated[keep][perm],
            paths=tuple(self.paths[d] for d in drives),
            starts=self.starts[order],
            goals=self.goals[order],
            obstacles=self.obstacles[order],
            counts={name: c[order] for name, c in self.counts.items()},
            extra_obstacles=None if self.extra_obstacles is None else self.extra_obstacles[order],
        )

    def scenarios(self):  # -> neurofuzzy.world.scenarios.Scenarios
        """The drives' scenarios (first pose, goal, obstacle) as a :class:`neurofuzzy.world.scenarios.Scenarios`."""
        from neurofuzzy.world.scenarios import Scenarios, _trim

        return Scenarios(
            start_x=self.starts[:, 0].clone(),
            start_y=self.starts[:, 1].clone(),
            start_theta=self.starts[:, 2].clone(),
            goal_x=self.goals[:, 0].clone(),
            goal_y=self.goals[:, 1].clone(),
            obstacle_x=self.obstacles[:, 0].clone(),
            obstacle_y=self.obstacles[:, 1].clone(),
            obstacle_r=self.obstacles[:, 2].clone(),
            ids=[Path(p).stem for p in self.paths],
            extra_obstacles=None if self.extra_obstacles is None else _trim(self.extra_obstacles.clone()),
        )


def build_demonstrations(
    drives: Sequence[Drive],
    config: RobotConfig = DEFAULT_CONFIG,
    *,
    saturated: SaturatedPolicy = "intent",
    dtype: torch.dtype = torch.float64,
    device: torch.device | str | None = None,
) -> DemonstrationSet:
    """A :class:`DemonstrationSet` from drives already read (see :func:`load_demonstrations`)."""
    if not drives:
        raise DriveFileError("no drives to build a data set from")
    inputs, targets, drive_index, row_index, sat = [], [], [], [], []
    counts: dict[str, list[int]] = {name: [] for name in _COUNT_NAMES}
    for d, drive in enumerate(drives):
        lab = label_drive(drive, config, saturated)
        known = torch.isfinite(lab.theta_rep)
        keep = lab.seen & known
        rows = keep.nonzero().reshape(-1)
        inputs.append(torch.stack([lab.theta_obs[rows], lab.d_obs[rows]], dim=-1))  # (S_d, 2)
        targets.append(lab.theta_rep[rows].unsqueeze(-1))  # (S_d, 1)
        drive_index.append(torch.full((rows.numel(),), d, dtype=torch.int64))
        row_index.append(rows)
        sat.append(lab.saturated[rows])
        seen_sat = lab.seen & lab.saturated
        for name, value in (
            ("rows", len(drive)),
            ("seen", int(lab.seen.sum())),
            ("unseen", int((~lab.seen).sum())),
            ("saturated", int(seen_sat.sum())),
            ("saturated_labelled", int((seen_sat & known).sum())),
            ("saturated_dropped", int((seen_sat & ~known).sum())),
            ("samples", rows.numel()),
        ):
            counts[name].append(value)
    first = [(dr.x[0], dr.y[0], dr.theta[0]) for dr in drives]
    return DemonstrationSet(
        inputs=torch.cat(inputs).to(dtype=dtype, device=device),
        targets=torch.cat(targets).to(dtype=dtype, device=device),
        drive_index=torch.cat(drive_index).to(device=device),
        row_index=torch.cat(row_index).to(device=device),
        saturated=torch.cat(sat).to(device=device),
        paths=tuple(str(dr.path) for dr in drives),
        starts=torch.tensor([[float(v) for v in f] for f in first], dtype=torch.float64),
        goals=torch.tensor([[dr.goal_x, dr.goal_y] for dr in drives], dtype=torch.float64),
        obstacles=torch.tensor([[dr.obstacle_x, dr.obstacle_y, dr.obstacle_r] for dr in drives], dtype=torch.float64),
        counts={name: torch.tensor(v, dtype=torch.int64) for name, v in counts.items()},
        extra_obstacles=_extra_table(drives),
    )


def _extra_table(drives: Sequence[Drive]) -> torch.Tensor | None:
    """``(D, K-1, 3)`` the drives' 2nd, 3rd, ... obstacles, NaN rows where a drive has fewer; None if none has."""
    k = max(len(d.extra_obstacles) for d in drives)
    if k == 0:
        return None
    table = torch.full((len(drives), k, 3), math.nan, dtype=torch.float64)
    for i, d in enumerate(drives):
        if d.extra_obstacles:
            table[i, : len(d.extra_obstacles)] = torch.tensor(d.extra_obstacles, dtype=torch.float64)
    return table


def load_demonstrations(
    path: str | os.PathLike,
    config: RobotConfig = DEFAULT_CONFIG,
    *,
    saturated: SaturatedPolicy = "intent",
    dtype: torch.dtype = torch.float64,
    device: torch.device | str | None = None,
) -> DemonstrationSet:
    """Read a drive file or a folder of them and derive the training samples.

    Args:
        path: one drive file, or a folder of ``*.csv`` drive files.
        config: the robot and navigation law the drives were made with (steering gain and limit, sensor).
        saturated: ``"intent"`` labels saturated steps from ``theta_des`` where the drive has it and leaves
            the others out; ``"drop"`` leaves every saturated step out.
        dtype, device: of ``inputs`` and ``targets`` (float64 on CPU by default).

    Raises:
        DriveFileError: naming the file, row and column of the first problem found.
    """
    return build_demonstrations(read_drives(path), config, saturated=saturated, dtype=dtype, device=device)


class Split(NamedTuple):
    train: DemonstrationSet
    validation: DemonstrationSet


def split_by_drive(
    data: DemonstrationSet | str | os.PathLike,
    validation_fraction: float = 0.2,
    seed: int = 0,
    config: RobotConfig = DEFAULT_CONFIG,
    *,
    allow_no_validation: bool = False,
) -> Split:
    """Split into training and validation by whole drives, seeded; no drive is in both.

    ``round(validation_fraction * D)`` drives (at least one when ``0 < fraction`` and ``D >= 2``, and never
    all of them) go to validation, chosen by a ``torch.Generator`` seeded with ``seed``.

    Raises:
        ValueError: no drive goes to validation (``fraction`` 0, or a single drive), unless
            ``allow_no_validation``; then every drive is for training.
    """
    if not 0.0 <= validation_fraction < 1.0:
        raise ValueError(f"validation_fraction must be in [0, 1), got {validation_fraction:g}")
    if not isinstance(data, DemonstrationSet):
        data = load_demonstrations(data, config)
    n = data.n_drives
    n_val = round(validation_fraction * n)
    n_val = min(max(n_val, 1), n - 1) if validation_fraction > 0 and n >= 2 else 0
    if n_val == 0 and not allow_no_validation:
        why = f"only {n} drive" if n < 2 else f"validation fraction {validation_fraction:g}"
        raise ValueError(f"no drive is left for validation ({why}); record more drives, or pass "
                         "--allow-no-validation to train on all of them")  # fmt: skip
    perm = torch.randperm(n, generator=torch.Generator().manual_seed(seed)).tolist()
    validation, train = sorted(perm[:n_val]), sorted(perm[n_val:])
    return Split(data.subset(train), data.subset(validation))


# --- command line: derive the samples of a data set and write them to one CSV ----------------------------


def write_samples(data: DemonstrationSet, path: str | os.PathLike) -> Path:
    """Write the samples (drive file, row, theta_obs, d_obs, theta_rep, saturated) to one CSV, atomically."""
    path = Path(path)
    frame = pd.DataFrame(
        {
            "drive": [Path(data.paths[i]).name for i in data.drive_index.tolist()],
            "row": data.row_index.cpu().numpy(),
            "theta_obs": data.inputs[:, 0].cpu().double().numpy(),
            "d_obs": data.inputs[:, 1].cpu().double().numpy(),
            "theta_rep": data.targets[:, 0].cpu().double().numpy(),
            "saturated": data.saturated.cpu().numpy(),
        }
    )
    with atomic_path(path) as tmp:
        frame.to_csv(tmp, index=False)
    return path


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m neurofuzzy.world.drives DATA [--samples OUT.csv]``: check drives, print what the loader keeps."""
    import argparse

    parser = argparse.ArgumentParser(prog="python -m neurofuzzy.world.drives", description=main.__doc__)
    parser.add_argument("data", help="a drive file or a folder of drive files")
    parser.add_argument("--samples", help="write the derived samples to this CSV")
    parser.add_argument("--saturated", choices=("intent", "drop"), default="intent")
    args = parser.parse_args(argv)
    try:
        data = load_demonstrations(args.data, saturated=args.saturated)
    except DriveFileError as error:
        parser.exit(2, f"error: {error}\n")
    print(data.summary)
    if args.samples:
        if any(same_file(args.samples, path) for path in drive_paths(args.data)):
            parser.exit(2, f"error: --samples {args.samples} is a drive file it reads; it would be overwritten\n")
        try:
            print(f"wrote {write_samples(data, args.samples)}")
        except OSError as error:  # the output policy of neurofuzzy.atomic: one line naming --samples
            parser.exit(2, f"error: --samples {error}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
