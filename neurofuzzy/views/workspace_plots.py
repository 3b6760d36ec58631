"""The workspace figure (paper Figs. 7–9): every obstacle to scale, start, target and robot trajectories.

Built without pyplot, so nothing is shown and no global figure list grows; :func:`save_figure` writes a PNG
atomically.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping

import numpy as np
import torch
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from neurofuzzy.atomic import atomic_path
from neurofuzzy.world.scenarios import Scenarios
from neurofuzzy.world.simulator import Trajectory

#: A path to draw: a recorded :class:`Trajectory` (column ``index`` of it, up to the robot's final pose), an
#: ``(T, 2)`` array of x, y, or a pair ``(x, y)`` of ``(T,)`` arrays.
PathLike = Trajectory | np.ndarray | torch.Tensor | tuple


def _xy(path: PathLike, index: int) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(path, Trajectory):
        x = path.x[:, index].detach().cpu().double().numpy()
        y = path.y[:, index].detach().cpu().double().numpy()
        active = path.active[:, index].detach().cpu().numpy()
        last = int(active.sum())  # rows 0..last-1 active, row `last` is the final pose
        return x[: last + 1], y[: last + 1]
    if isinstance(path, tuple):
        return np.asarray(path[0], dtype=float), np.asarray(path[1], dtype=float)
    arr = path.detach().cpu().numpy() if isinstance(path, torch.Tensor) else np.asarray(path)
    return arr[:, 0].astype(float), arr[:, 1].astype(float)


def scenario_obstacles(scenarios: Scenarios, index: int = 0) -> list[tuple[float, float, float]]:
    """Every obstacle ``(x, y, r)`` of scenario ``index`` (the first, then the others of a cluttered file)."""
    world = scenarios.select(index).obstacles()
    obs, mask = world.discs, world.disc_mask
    return [tuple(float(v) for v in o) for o, m in zip(obs[0], mask[0], strict=True) if m]


def add_obstacles(ax, obstacles: list[tuple[float, float, float]]) -> tuple[list[float], list[float]]:  # noqa: ANN001
    """Draw the obstacles as grey discs on ``ax`` (one legend entry); return their x and y extents."""
    xs: list[float] = []
    ys: list[float] = []
    for k, (ox, oy, r) in enumerate(obstacles):
        ax.add_patch(Circle((ox, oy), r, fc="0.75", ec="0.2", label="obstacle" if k == 0 else None))
        xs += [ox - r, ox + r]
        ys += [oy - r, oy + r]
    return xs, ys


def plot_workspace(
    scenarios: Scenarios,
    trajectories: Mapping[str, PathLike] | None = None,
    index: int = 0,
    title: str | None = None,
    unit: str = "units",
) -> Figure:
    """Draw scenario ``index`` of ``scenarios`` (every obstacle to scale, start pose, target) and each labelled path.

    Args:
        scenarios: a suite; only scenario ``index`` is drawn (a one-scenario suite needs no index).
        trajectories: label -> path (see :data:`PathLike`); a :class:`Trajectory` is read at column ``index``.
        title: the axes title (default: the scenario id).
        unit: the length unit for the axis labels.
    """
    s = scenarios.select(index)
    v = {k: float(t[0]) for k, t in s.tensors().items()}
    obstacles = scenario_obstacles(s)
    xs = [v["start_x"], v["goal_x"]] + [o[0] + e * o[2] for o in obstacles for e in (-1, 1)]
    ys = [v["start_y"], v["goal_y"]] + [o[1] + e * o[2] for o in obstacles for e in (-1, 1)]
    paths = {label: _xy(path, index) for label, path in (trajectories or {}).items()}
    for px, py in paths.values():
        xs += [float(np.min(px)), float(np.max(px))]
        ys += [float(np.min(py)), float(np.max(py))]
    aspect = (max(ys) - min(ys) + 1.0) / (max(xs) - min(xs) + 1.0)
    fig = Figure(figsize=(7.0, min(max(7.0 * aspect + 1.2, 3.2), 9.0)), layout="constrained")
    ax = fig.add_subplot()
    add_obstacles(ax, obstacles)
    for i, (label, (px, py)) in enumerate(paths.items()):
        ax.plot(px, py, color=f"C{i}", lw=1.6, label=label)
    span = max(max(xs) - min(xs), max(ys) - min(ys), 1.0)
    arrow = 0.06 * span
    th = v["start_theta"]
    ax.annotate(
        "",
        xy=(v["start_x"] + arrow * math.cos(th), v["start_y"] + arrow * math.sin(th)),
        xytext=(v["start_x"], v["start_y"]),
        arrowprops={"arrowstyle": "->", "color": "k"},
    )
    ax.plot(v["start_x"], v["start_y"], "ko", ms=6, label="start (source)")
    ax.plot(v["goal_x"], v["goal_y"], "r*", ms=13, label="target")
    pad = 0.08 * span
    ax.set_xlim(min(xs) - pad, max(xs) + pad)
    ax.set_ylim(min(ys) - pad, max(ys) + pad)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel(f"x ({unit})")
    ax.set_ylabel(f"y ({unit})")
    ax.set_title(title if title is not None else s.ids[0])
    ax.grid(True, lw=0.4, alpha=0.5)
    ax.legend(loc="best", fontsize="small")
    return fig


def save_figure(fig: Figure, path: str | os.PathLike, dpi: int = 120) -> None:
    """Write ``fig`` to ``path`` (format from the suffix, e.g. PNG) atomically."""
    suffix = os.path.splitext(str(path))[1].lstrip(".") or "png"
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format=suffix)
