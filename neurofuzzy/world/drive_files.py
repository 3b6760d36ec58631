"""Drive files (docs/design.md §4): the CSV format, its reader and its atomic writer.

A **drive file** is a CSV, one row per time step, angles in radians (REP 103) except the fuzzy inputs. Row ``i``
holds the pose *before* step ``i`` and the steering angle commanded at it:

==================================================  =======  ================================================
column                                              unit     meaning
==================================================  =======  ================================================
``t``                                               s        time, strictly increasing
``x``, ``y``                                        units    position of the reference point
``theta``                                           rad      heading, counter-clockwise positive
``phi``                                             rad      steering angle commanded at this step
``v``                                               units/s  forward speed
``goal_x``, ``goal_y``                              units    target (constant within a drive)
``obstacle_x``, ``obstacle_y``, ``obstacle_r``      units    obstacle circle (constant within a drive, r > 0)
``theta_des`` (optional)                            rad      the heading the expert meant to hold (its intent)
``phi_max`` (optional)                              rad      steering limit of the robot that drove (constant)
==================================================  =======  ================================================

Several obstacles: the k-th (k = 2, 3, ...) adds ``obstacle<k>_x, obstacle<k>_y, obstacle<k>_r``, constant within
the drive, its three cells empty in every row where a drive has fewer.

**The sensor's view instead of geometry** (a drive logged by a real robot): columns ``theta_obs`` (deg, the
paper's sign, negative = left) and ``d_obs`` (units), both empty where nothing is in view, or a whole scan per
row in the side file ``<stem>.scan.npz`` (:mod:`neurofuzzy.world.drive_scans`). The obstacle columns are then
optional; when present they only give the drive's scenario. Columns and a side file together are refused.

Other columns are allowed and ignored. A folder of drive files (``*.csv``, read in name order) is a data set.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import pandas as pd
import torch

from neurofuzzy.atomic import atomic_path
from neurofuzzy.world.drive_scans import read_scan_file, scan_path, write_scan_file
from neurofuzzy.world.heading_check import heading_mismatch
from neurofuzzy.world.laser_scan import LaserScan
from neurofuzzy.world.obstacles import Obstacles
from neurofuzzy.world.scene import Scene
from neurofuzzy.world.table_files import MAGNITUDE_LIMIT, MAGNITUDE_TEXT, delimiter_problem, not_a_regular_file, plain

#: The columns every drive file has, in the order they are written.
BASE_COLUMNS: tuple[str, ...] = ("t", "x", "y", "theta", "phi", "v", "goal_x", "goal_y")
#: The first obstacle's circle (a geometry drive).
OBSTACLE_COLUMNS: tuple[str, ...] = ("obstacle_x", "obstacle_y", "obstacle_r")
#: The columns of today's (geometry) drive file, in the order they are written.
DRIVE_COLUMNS: tuple[str, ...] = BASE_COLUMNS + OBSTACLE_COLUMNS
#: The sensor's view, logged: bearing (deg, the paper's sign) and distance (units) of the nearest return in view.
SENSOR_COLUMNS: tuple[str, ...] = ("theta_obs", "d_obs")
#: Columns that must not change within a drive.
CONSTANT_COLUMNS: tuple[str, ...] = ("goal_x", "goal_y", "obstacle_x", "obstacle_y", "obstacle_r")
#: Optional column: the heading (rad) the expert meant to hold; labels saturated steps.
INTENT_COLUMN = "theta_des"
#: Optional constant column: the steering limit (rad) of the robot that drove.
LIMIT_COLUMN = "phi_max"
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

View = Literal["geometry", "columns", "scan"]


class DriveFileError(ValueError):
    """A drive file (or folder of them) that cannot be read; the message names file, row and column."""


@dataclass(frozen=True)
class Drive:
    """One validated drive file. Per-step columns are ``(T,)`` float64 tensors; the scene is scalars.

    ``obstacle_x/_y/_r`` are None in a drive without geometry. ``theta_obs`` (deg) and ``d_obs`` (units) are the
    logged view, ``(T,)``, NaN where nothing is in view; ``scan`` the side file's ``(T, B)`` scan, mounted at
    ``scan_mount`` ``(x, y, yaw)`` (units, units, rad) in the reference point's frame. ``phi_max`` (rad) is the
    drive's recorded steering limit (None: the run's).
    """

    path: Path
    t: torch.Tensor
    x: torch.Tensor
    y: torch.Tensor
    theta: torch.Tensor
    phi: torch.Tensor
    v: torch.Tensor
    goal_x: float
    goal_y: float
    obstacle_x: float | None
    obstacle_y: float | None
    obstacle_r: float | None
    theta_des: torch.Tensor | None = None
    extra_obstacles: tuple[tuple[float, float, float], ...] = ()
    theta_obs: torch.Tensor | None = None
    d_obs: torch.Tensor | None = None
    scan: LaserScan | None = None
    scan_mount: tuple[float, float, float] = (0.0, 0.0, 0.0)
    phi_max: float | None = None

    def __len__(self) -> int:
        return self.t.shape[0]

    @property
    def has_geometry(self) -> bool:
        """True when the drive holds its obstacles' circles (and so a scenario of its own)."""
        return self.obstacle_r is not None

    @property
    def view(self) -> View:
        """Where the loader takes the perception from: the scan side file, the sensor columns, else geometry."""
        return "scan" if self.scan is not None else "columns" if self.theta_obs is not None else "geometry"

    def scene_at(self) -> Scene:
        """Every row's pose with the drive's target and obstacles, a :class:`~neurofuzzy.world.scene.Scene` of
        ``(T,)`` poses whose :class:`~neurofuzzy.world.obstacles.Obstacles` hold the drive's discs ``(T, K, 3)``
        (the file's obstacle columns, converted here once)."""
        if not self.has_geometry:
            raise DriveFileError(f"{self.path}: the drive holds no obstacle geometry (a sensor drive)")
        table = torch.tensor([[self.obstacle_x, self.obstacle_y, self.obstacle_r], *self.extra_obstacles],
                             dtype=self.t.dtype)  # (K, 3)  # fmt: skip
        world = Obstacles.from_discs(table.expand(len(self), -1, -1))
        return Scene(self.x, self.y, self.theta, self.scene("goal_x"), self.scene("goal_y"), world)

    def scene(self, name: str) -> torch.Tensor:
        """A constant column (e.g. ``"goal_x"``) broadcast to ``(T,)``."""
        return torch.full_like(self.t, getattr(self, name))


def _where(path: Path, row: int, column: str) -> str:
    """``file, row N (line L), column 'c'`` with N counting data rows from 1 and L the CSV line."""
    return f"{path}: row {row + 1} (line {row + 2}), column {column!r}"


def _numbers(frame: pd.DataFrame, column: str, path: Path, empty_ok: bool = False) -> np.ndarray:
    """A column as float64; every cell a finite number (or empty, NaN, where ``empty_ok``)."""
    raw = frame[column]
    numeric = pd.to_numeric(raw, errors="coerce").to_numpy(dtype=np.float64, copy=True)
    empty = raw.isna().to_numpy() | (raw.astype(str).str.strip() == "").to_numpy()
    bad = ~np.isfinite(numeric) & ~(empty & empty_ok)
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
        wanted = "a finite number, or an empty cell where nothing is in view" if empty_ok else "a finite number"
        raise DriveFileError(f"{_where(path, row, column)}: expected {wanted}, got {what}")
    numeric[empty] = math.nan
    return numeric


def _validate(frame: pd.DataFrame, path: Path, has_scan: bool = False) -> dict[str, np.ndarray]:
    """Check a drive's frame; return its numeric columns as float64 arrays. Raises :class:`DriveFileError`."""
    columns = set(frame.columns)
    geometry = any(c in columns for c in OBSTACLE_COLUMNS)
    sensor = any(c in columns for c in SENSOR_COLUMNS)
    needed = list(BASE_COLUMNS) + (list(OBSTACLE_COLUMNS) if geometry or not (sensor or has_scan) else [])
    needed += list(SENSOR_COLUMNS) if sensor else []
    missing = [c for c in needed if c not in columns]
    if missing and (problem := delimiter_problem(list(frame.columns))):
        raise DriveFileError(f"{path}: {problem}")
    if missing:
        raise DriveFileError(
            f"{path}: missing column(s) {', '.join(map(repr, missing))}; a drive file needs {', '.join(BASE_COLUMNS)} "
            f"and the obstacles ({', '.join(OBSTACLE_COLUMNS)}), the sensor's view ({', '.join(SENSOR_COLUMNS)}) "
            f"or a scan side file {scan_path(path).name}"
        )
    if sensor and has_scan:
        raise DriveFileError(f"{path}: has both sensor columns (theta_obs, d_obs) and a scan side file "
                             f"{scan_path(path).name}; keep one")  # fmt: skip
    if len(frame) == 0:
        raise DriveFileError(f"{path}: the file has no rows (a drive needs at least one time step)")
    optional = [c for c in (INTENT_COLUMN, LIMIT_COLUMN) if c in columns]
    numeric = [*BASE_COLUMNS, *(OBSTACLE_COLUMNS if geometry else ()), *optional]
    values = {c: _numbers(frame, c, path) for c in numeric}
    if sensor:
        values.update({c: _numbers(frame, c, path, empty_ok=True) for c in SENSOR_COLUMNS})
        _check_sensor(values, path)
    t = values["t"]
    steps = np.flatnonzero(np.diff(t) <= 0)
    if steps.size:
        row = int(steps[0]) + 1
        raise DriveFileError(
            f"{_where(path, row, 't')}: time must increase, got {plain(t[row])} after {plain(t[row - 1])}"
        )
    _check_plausible(values, path)
    for column in (*CONSTANT_COLUMNS, LIMIT_COLUMN):
        if column not in values:
            continue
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


def _check_sensor(values: Mapping[str, np.ndarray], path: Path) -> None:
    """Both sensor cells empty or both numbers; a bearing within +-180 deg; a distance >= 0 and plausible."""
    theta_obs, d_obs = values["theta_obs"], values["d_obs"]
    if (row := _first(np.isnan(theta_obs) != np.isnan(d_obs))) is not None:
        column = "theta_obs" if np.isnan(theta_obs[row]) else "d_obs"
        raise DriveFileError(f"{_where(path, row, column)}: theta_obs and d_obs must be both empty (nothing in "
                             "view) or both numbers, got one empty")  # fmt: skip
    if (row := _first(np.abs(theta_obs) > 180)) is not None:
        raise DriveFileError(f"{_where(path, row, 'theta_obs')}: {plain(theta_obs[row])} is not a bearing in "
                             "degrees (|theta_obs| <= 180 expected)")  # fmt: skip
    if (row := _first((d_obs < 0) | (d_obs > MAGNITUDE_LIMIT))) is not None:
        raise DriveFileError(f"{_where(path, row, 'd_obs')}: a distance in [0, {MAGNITUDE_TEXT}] units was "
                             f"expected, got {plain(d_obs[row])}")  # fmt: skip


def _first(bad: np.ndarray) -> int | None:
    rows = np.flatnonzero(bad)
    return int(rows[0]) if rows.size else None


def _check_plausible(values: Mapping[str, np.ndarray], path: Path) -> None:
    """Refuse values no drive can have: a radius or speed <= 0, magnitudes beyond :data:`MAGNITUDE_LIMIT`,
    and angles that cannot be radians (degrees written by mistake; see :data:`HEADING_LIMIT`)."""
    for column, what in (("obstacle_r", "the radius must be positive"), ("v", "the forward speed must be > 0")):
        if column in values and (row := _first(values[column] <= 0)) is not None:
            raise DriveFileError(f"{_where(path, row, column)}: {what}, got {plain(values[column][row])}")
    for column in MAGNITUDE_COLUMNS:
        if column in values and (row := _first(np.abs(values[column]) > MAGNITUDE_LIMIT)) is not None:
            raise DriveFileError(
                f"{_where(path, row, column)}: {plain(values[column][row])} is beyond any workspace "
                f"(|{column}| <= {MAGNITUDE_TEXT} expected)"
            )
    for column, limit, bound in (*ANGLE_LIMITS, (LIMIT_COLUMN, STEERING_LIMIT, "pi/2")):
        if column in values and (row := _first(np.abs(values[column]) > limit)) is not None:
            raise DriveFileError(
                f"{_where(path, row, column)}: {plain(values[column][row])} is not an angle in radians "
                f"(|{column}| <= {bound} expected); drive files hold radians (docs/design.md §4): was it written in "
                f"degrees?"
            )
    if LIMIT_COLUMN in values and (row := _first(values[LIMIT_COLUMN] <= 0)) is not None:
        raise DriveFileError(f"{_where(path, row, LIMIT_COLUMN)}: the steering limit must be > 0 rad, got "
                             f"{plain(values[LIMIT_COLUMN][row])}")  # fmt: skip
    if (mismatch := heading_mismatch(values["x"], values["y"], values["theta"])) is not None:  # small degrees
        raise DriveFileError(f"{_where(path, mismatch[0], 'theta')}: {mismatch[1]}; drive files hold radians "
                             "(docs/design.md §4): was it written in degrees?")  # fmt: skip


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
    if out and "obstacle_r" not in frame.columns:
        raise DriveFileError(f"{path}: obstacle{ks[0]}_* columns without the first obstacle's (obstacle_x, ...)")
    return out


def _is_nan_text(text: object) -> bool:
    return isinstance(text, str) and text.strip().lower() in {"nan", "-nan", "+nan"}


def read_drive(path: str | os.PathLike) -> Drive:
    """Read and validate one drive file (and its scan side file, if there is one). Raises
    :class:`DriveFileError` naming the file, row and column."""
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
    side = scan_path(path)
    has_scan = os.path.lexists(side)
    values = _validate(frame, path, has_scan)
    per_step = {c: torch.from_numpy(values[c]) for c in ("t", "x", "y", "theta", "phi", "v")}
    scene = {c: float(values[c][0]) if c in values else None for c in CONSTANT_COLUMNS}
    optional = {c: torch.from_numpy(values[c]) for c in (INTENT_COLUMN, *SENSOR_COLUMNS) if c in values}
    scan, mount = None, (0.0, 0.0, 0.0)
    if has_scan:
        try:
            scan, mount = read_scan_file(side, values["t"])
        except ValueError as error:
            raise DriveFileError(str(error)) from None
    limit = float(values[LIMIT_COLUMN][0]) if LIMIT_COLUMN in values else None
    return Drive(path=path, **per_step, **scene, extra_obstacles=tuple(values["_groups"]), scan=scan,
                 scan_mount=mount, phi_max=limit, **optional)  # fmt: skip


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
    obstacle_x: float | None = None,
    obstacle_y: float | None = None,
    obstacle_r: float | None = None,
    theta_des: object | None = None,
    extra: Mapping[str, object] | None = None,
    decimals: int | Mapping[str, int] | None = None,
    extra_obstacles: Sequence[tuple[float, float, float]] = (),
    theta_obs: object | None = None,
    d_obs: object | None = None,
    phi_max: float | None = None,
    scan: LaserScan | None = None,
    scan_mount: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> Path:
    """Write one drive file atomically (temporary name, then rename) and return its path.

    Per-step arguments are ``(T,)`` tensors, arrays or sequences (scalars broadcast); ``extra`` adds columns.
    ``extra_obstacles`` are the 2nd, 3rd, ... obstacles ``(x, y, r)`` (columns ``obstacle<k>_x`` etc.).
    A sensor drive gives ``theta_obs`` (deg) and ``d_obs`` (units), NaN in both where nothing is in view, or a
    ``scan`` ``(T, B)`` mounted at ``scan_mount``, written to ``<stem>.scan.npz`` first; the obstacles are then
    optional. ``phi_max`` (rad) records the robot's steering limit.
    ``decimals`` rounds every value, or the named columns of a ``{column: decimals}`` mapping (``None`` writes
    full float64 precision, which reads back bit for bit).
    The drive is validated first, so a bad drive raises :class:`DriveFileError` and nothing is written.
    """
    path = Path(path)
    columns: dict[str, object] = dict(t=t, x=x, y=y, theta=theta, phi=phi, v=v, goal_x=goal_x, goal_y=goal_y)
    if (obstacle_x, obstacle_y, obstacle_r) != (None, None, None):
        columns.update(obstacle_x=obstacle_x, obstacle_y=obstacle_y, obstacle_r=obstacle_r)
    for k, (ox, oy, orad) in enumerate(extra_obstacles, start=2):
        columns.update({f"obstacle{k}_x": ox, f"obstacle{k}_y": oy, f"obstacle{k}_r": orad})
    if theta_des is not None:
        columns[INTENT_COLUMN] = theta_des
    if theta_obs is not None or d_obs is not None:
        columns.update(theta_obs=theta_obs, d_obs=d_obs)
    if phi_max is not None:
        columns[LIMIT_COLUMN] = phi_max
    columns.update(extra or {})
    arrays = {name: _as_array(value) for name, value in columns.items()}
    n_rows = max((a.shape[0] for a in arrays.values() if a.ndim == 1), default=1)
    frame = pd.DataFrame({name: np.broadcast_to(a, (n_rows,)) for name, a in arrays.items()})
    if decimals is not None:
        frame = frame.round(dict(decimals) if isinstance(decimals, Mapping) else decimals)
    values = _validate(frame, path, has_scan=scan is not None)
    side = scan_path(path)
    if scan is not None:
        try:
            write_scan_file(side, scan, scan_mount, values["t"])
        except ValueError as error:
            raise DriveFileError(f"{path}: {error}") from None
    elif os.path.lexists(side):
        raise DriveFileError(f"{path}: {side.name} lies beside it and would be read as this drive's scan; remove "
                             "it or pass scan=")  # fmt: skip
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
