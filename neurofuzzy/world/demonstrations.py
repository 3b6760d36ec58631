"""The demonstration data set the trainer learns from: labels of every drive row, the set, the split by drive.

From each row the loader derives the inputs ``theta_obs`` (deg) and ``d_obs`` (units) — perceived from the
drive's obstacle geometry (:func:`neurofuzzy.world.navigation.perceive_scene`), taken from its logged sensor
columns, or perceived from its scan side file (:func:`neurofuzzy.world.laser_scan.perceive_scan`), each with the
run's field of view and sensor range — and the target ``theta_rep`` (deg): the repulsive angle that, through the
composition and steering law, reproduces the commanded ``phi`` (:func:`neurofuzzy.world.navigation.invert_steering`).
What it leaves out is counted, never dropped silently (:class:`LoadSummary`):

- rows where the obstacle is **unseen** carry no target for the repulsive controller;
- at a **saturated** step (``|phi|`` at the steering limit: the drive's ``phi_max`` where it records one, else the
  run's) ``phi`` only bounds ``theta_rep``. If the drive has a ``theta_des`` column (the scripted expert writes
  one) the target there is the expert's intent, ``theta_rep = degrees(wrap(theta_att - theta_des))``; otherwise
  the row is left out. A drive where many rows command more than the limit is named in a warning.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, NamedTuple

import pandas as pd
import torch
from torch.utils.data import Dataset

from neurofuzzy.atomic import atomic_path
from neurofuzzy.world.body import body_box
from neurofuzzy.world.drive_files import (
    INTENT_COLUMN,
    INTENT_TOLERANCE,
    SATURATION_ATOL,
    Drive,
    DriveFileError,
    _where,
    read_drives,
)
from neurofuzzy.world.laser_scan import perceive_scan
from neurofuzzy.world.navigation import (
    DEFAULT_CONFIG,
    Perception,
    RobotConfig,
    attraction_angle,
    invert_steering,
    perceive_scene,
    steer,
    theta_rep_for_heading,
)

SaturatedPolicy = Literal["intent", "drop"]
#: A drive is named in the steering-limit warning when more than this share of its rows command beyond it.
BEYOND_LIMIT_WARN_SHARE = 0.05
#: Scans are perceived this many rows at a time (a long bag holds 10^5 scans of 10^3 beams).
SCAN_CHUNK = 4096


# --- labels ----------------------------------------------------------------------------------------------


class DriveLabels(NamedTuple):
    """What the loader derives from one drive, each ``(T,)``."""

    theta_obs: torch.Tensor  # deg, fuzzy convention (negative = obstacle on the left)
    d_obs: torch.Tensor  # units to the obstacle surface
    seen: torch.Tensor  # bool
    theta_rep: torch.Tensor  # deg; NaN where no target is known (saturated without intent)
    saturated: torch.Tensor  # bool


def drive_config(drive: Drive, config: RobotConfig = DEFAULT_CONFIG) -> RobotConfig:
    """``config`` with the drive's recorded steering limit (its ``phi_max`` column), if it has one."""
    if drive.phi_max is None:
        return config
    return dataclasses.replace(config, phi_max_deg=math.degrees(drive.phi_max))


def perceive_drive(drive: Drive, config: RobotConfig = DEFAULT_CONFIG) -> Perception:
    """What the robot perceived at every row, ``(T,)`` each: from the scan side file, the sensor columns or the
    obstacle geometry (:attr:`Drive.view`), with ``config``'s field of view and sensor range."""
    fov, reach = config.field_of_view_deg, config.sensor_range
    if drive.view == "scan":
        scan, parts = drive.scan, []
        body = body_box(config) if config.d_obs_from == "body" else None
        for rows in torch.arange(len(drive)).split(SCAN_CHUNK):  # (chunk, B) temporaries, not (T, B)
            chunk = dataclasses.replace(scan, ranges=scan.ranges[rows])
            parts.append(perceive_scan(chunk, fov, reach, *drive.scan_mount, body))
        theta_obs, d_obs, seen = (torch.cat(p) for p in zip(*parts, strict=True))
        return Perception(theta_obs.to(drive.t.dtype), d_obs.to(drive.t.dtype), seen)
    if drive.view == "columns":
        theta_obs, d_obs = drive.theta_obs, drive.d_obs
        logged = ~torch.isnan(d_obs)  # the file checks that both cells are empty or both numbers
        seen = logged & (d_obs <= reach) & (theta_obs.abs() <= fov)
        return Perception(torch.where(logged, theta_obs, 0.0), torch.where(logged, d_obs, torch.inf), seen)
    return perceive_scene(drive.scene_at(), config)


def label_drive(
    drive: Drive, config: RobotConfig = DEFAULT_CONFIG, saturated: SaturatedPolicy = "intent"
) -> DriveLabels:
    """Inputs and target ``theta_rep`` (deg) for every row of ``drive`` (see the module docstring)."""
    if saturated not in ("intent", "drop"):
        raise ValueError(f"saturated must be 'intent' or 'drop', got {saturated!r}")
    p = perceive_drive(drive, config)
    config = drive_config(drive, config)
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
    beyond_limit: int = 0  # rows commanding |phi| beyond the steering limit (counted as saturated)
    without_geometry: int = 0  # drives with no obstacle geometry (sensor drives): no scenario of their own
    beyond_limit_drives: tuple[str, ...] = ()  # "name (n of N rows beyond L deg, whose limit)" per drive named

    def notes(self) -> list[tuple[int, str]]:
        """``(logging level, line)`` of what a run should say beside the summary: drives that steer beyond the
        limit in many rows (a warning), drives without geometry (the closed-loop phases drive the suites alone)."""
        out = []
        if self.beyond_limit_drives:
            out.append(
                (
                    logging.WARNING,
                    f"{len(self.beyond_limit_drives)} drive(s) command |phi| beyond the steering "
                    f"limit in more than {100 * BEYOND_LIMIT_WARN_SHARE:g} % of their rows: "
                    f"{'; '.join(self.beyond_limit_drives)}; those rows count as saturated (labelled by theta_des, "
                    "else left out): give the robot's limit (--robot-phi-max-deg, or a phi_max column in rad)",
                )
            )
        if self.without_geometry:
            out.append(
                (
                    logging.INFO,
                    f"{self.without_geometry} of the {self.drives} drives hold no obstacle geometry "
                    "(sensor drives): they have no scenario of their own, so the closed-loop phases drive only "
                    "the scenario suites",
                )
            )
        return out  # fmt: skip

    def __str__(self) -> str:
        beyond = f"; {self.beyond_limit} rows beyond the steering limit" if self.beyond_limit else ""
        return (
            f"{self.drives} drives, {self.rows} rows: {self.samples} samples; left out "
            f"{self.unseen} unseen rows and {self.saturated_dropped} saturated rows without a known target "
            f"({self.saturated} seen rows saturated, {self.saturated_labelled} labelled by the expert's "
            f"intent){beyond}"
        )


_COUNT_NAMES = ("rows", "seen", "unseen", "saturated", "saturated_labelled", "saturated_dropped", "samples",
                "beyond_limit")  # fmt: skip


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
            ``[x, y, r]`` (float64, CPU): the drives' scenarios (obstacles NaN for a drive without geometry).
        counts: per-drive ``(D,)`` int64 tensors of the :class:`LoadSummary` fields.
        has_geometry: ``(D,)`` bool, drives that hold obstacle geometry (None: all of them).
        limits: ``(D,)`` each drive's steering limit as text, e.g. ``"30 deg, --robot-phi-max-deg"``.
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
    has_geometry: torch.Tensor | None = None
    limits: tuple[str, ...] = ()

    def __len__(self) -> int:
        return self.inputs.shape[0]

    def __getitem__(self, i: int) -> tuple[torch.Tensor, torch.Tensor]:
        return self.inputs[i], self.targets[i]

    @property
    def n_drives(self) -> int:
        return len(self.paths)

    @property
    def summary(self) -> LoadSummary:
        totals = {name: int(self.counts[name].sum()) if name in self.counts else 0 for name in _COUNT_NAMES}
        named = ()
        if "beyond_limit" in self.counts:
            over = self.counts["beyond_limit"] > BEYOND_LIMIT_WARN_SHARE * self.counts["rows"]
            beyond, rows = self.counts["beyond_limit"].tolist(), self.counts["rows"].tolist()
            named = tuple(f"{Path(self.paths[d]).name} ({beyond[d]} of {rows[d]} rows beyond {self.limits[d]})"
                          for d in over.nonzero().reshape(-1).tolist())  # fmt: skip
        without = 0 if self.has_geometry is None else int((~self.has_geometry).sum())
        return LoadSummary(drives=self.n_drives, **totals, without_geometry=without, beyond_limit_drives=named)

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
            has_geometry=self.has_geometry,
            limits=self.limits,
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
            has_geometry=None if self.has_geometry is None else self.has_geometry[order],
            limits=tuple(self.limits[d] for d in drives) if self.limits else (),
        )

    def scenarios(self):  # -> neurofuzzy.world.scenarios.Scenarios
        """The drives' scenarios (first pose, goal, obstacle) as a :class:`neurofuzzy.world.scenarios.Scenarios`.

        A drive without obstacle geometry (a sensor drive) has no scenario of its own: it is left out (the
        closed-loop phases then drive the suites alone; :meth:`LoadSummary.notes` says so)."""
        from neurofuzzy.world.scenarios import Scenarios, _trim

        everything = Scenarios(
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
        if self.has_geometry is None or bool(self.has_geometry.all()):
            return everything
        return everything.select(self.has_geometry.nonzero().reshape(-1))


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
    limits: list[str] = []
    for d, drive in enumerate(drives):
        lab = label_drive(drive, config, saturated)
        limit = drive_config(drive, config).phi_max
        over = int((drive.phi.abs() > limit + SATURATION_ATOL).sum())
        limits.append(
            f"{math.degrees(limit):g} deg, {'its phi_max' if drive.phi_max is not None else '--robot-phi-max-deg'}"
        )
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
            ("beyond_limit", over),
        ):
            counts[name].append(value)
    first = [(dr.x[0], dr.y[0], dr.theta[0]) for dr in drives]
    nan = math.nan
    return DemonstrationSet(
        inputs=torch.cat(inputs).to(dtype=dtype, device=device),
        targets=torch.cat(targets).to(dtype=dtype, device=device),
        drive_index=torch.cat(drive_index).to(device=device),
        row_index=torch.cat(row_index).to(device=device),
        saturated=torch.cat(sat).to(device=device),
        paths=tuple(str(dr.path) for dr in drives),
        starts=torch.tensor([[float(v) for v in f] for f in first], dtype=torch.float64),
        goals=torch.tensor([[dr.goal_x, dr.goal_y] for dr in drives], dtype=torch.float64),
        obstacles=torch.tensor([[dr.obstacle_x, dr.obstacle_y, dr.obstacle_r] if dr.has_geometry else [nan] * 3
                                for dr in drives], dtype=torch.float64),  # fmt: skip
        counts={name: torch.tensor(v, dtype=torch.int64) for name, v in counts.items()},
        extra_obstacles=_extra_table(drives),
        has_geometry=None if all(dr.has_geometry for dr in drives) else
        torch.tensor([dr.has_geometry for dr in drives], dtype=torch.bool),
        limits=tuple(limits),
    )  # fmt: skip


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
