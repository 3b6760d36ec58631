"""An IR-SIM run as our drive file, so that a user can train on IR-SIM demonstrations.

Row t is the state before step t (docs/formats.md): the pose of the law's point ``x, y, theta``, and as ``phi``
the steering angle that **actually moved the car** in that step — with IR-SIM's native lag the previous step's
command, not this one's (the command is kept as ``phi_command``, an extra column the loader ignores). The
perception the controller had is written as the sensor's view, ``theta_obs`` (deg, the paper's sign) and
``d_obs`` (units), both empty where nothing was in view, so the loader's inputs are what the car saw (the LiDAR's
nearest return, or exact geometry with ``--sensing exact``); ``phi_max`` records the steering limit. A world of
static circles also gets the obstacle columns (they then only name the drive's scenario).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from neurofuzzy.irsim.bridge import IrsimRun
from neurofuzzy.world.drives import write_drive
from neurofuzzy.world.navigation import DEFAULT_CONFIG, RobotConfig


def drive_columns(run: IrsimRun, config: RobotConfig = DEFAULT_CONFIG) -> dict[str, np.ndarray]:
    """The per-step columns ``(T,)`` of a recorded run (T = steps): t, x, y, theta, phi, v, theta_obs, d_obs
    (NaN where unseen), phi_command."""
    if run.record is None:
        raise ValueError(f"{run.world}: the run was not recorded (drive it with record=True)")
    n = run.steps
    rec = {k: np.asarray(v[:n], dtype=float) for k, v in run.record.items() if k not in ("moving", "body")}
    seen = rec["seen"].astype(bool)
    return {
        "t": np.arange(n) * config.dt,
        "x": rec["x"],
        "y": rec["y"],
        "theta": rec["theta"],
        "phi": rec["phi"],
        "v": np.full(n, float(config.speed)),
        "theta_obs": np.where(seen, rec["theta_obs"], np.nan),
        "d_obs": np.where(seen, rec["d_obs"], np.nan),
        "phi_command": rec["phi_command"],
    }


def write_run_drive(run: IrsimRun, path: str | os.PathLike, config: RobotConfig = DEFAULT_CONFIG) -> Path:
    """Write a recorded run as a drive file (atomically); see the module docstring for the columns."""
    cols = drive_columns(run, config)
    if run.steps == 0:
        raise ValueError(f"{run.world}: the run took no step (nothing to write)")
    obstacles: dict = {}
    if run.discs is not None:
        d = run.discs.tolist()
        obstacles = dict(obstacle_x=d[0][0], obstacle_y=d[0][1], obstacle_r=d[0][2],
                         extra_obstacles=[tuple(o) for o in d[1:]])  # fmt: skip
    return write_drive(path, **{k: cols[k] for k in ("t", "x", "y", "theta", "phi", "v", "theta_obs", "d_obs")},
                       goal_x=run.goal[0], goal_y=run.goal[1], phi_max=config.phi_max,
                       extra={"phi_command": cols["phi_command"]}, **obstacles)  # fmt: skip


def lag_share(run: IrsimRun) -> float:
    """The share of steps whose applied angle differs from the command (> 1e-9 rad): the lag's footprint."""
    cols = run.record
    if cols is None or run.steps == 0:
        return math.nan
    a, c = np.asarray(cols["phi"][: run.steps]), np.asarray(cols["phi_command"][: run.steps])
    return float(np.mean(np.abs(a - c) > 1e-9))
