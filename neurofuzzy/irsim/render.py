"""A picture of one recorded IR-SIM drive: a PNG of the whole path, or a small GIF (matplotlib Agg, Pillow).

Obstacles are drawn from IR-SIM's own shapely geometries (circles are its 64-gons), the car's footprint every
few steps, the path of the law's point, the goal and its tolerance. Nothing is shown on screen.
"""

from __future__ import annotations

import os
from pathlib import Path

from neurofuzzy.atomic import atomic_path
from neurofuzzy.irsim.bridge import IrsimRun
from neurofuzzy.world.navigation import DEFAULT_CONFIG, RobotConfig

#: At most this many GIF frames (a drive of 1000 steps keeps a frame every 17 steps), and its size.
MAX_FRAMES = 60
FIGSIZE = (4.0, 3.2)
DPI = 70


def _draw_geometry(ax, geom, **style) -> None:  # noqa: ANN001
    from matplotlib.patches import Polygon as Patch

    kind = geom.geom_type
    if kind in ("Polygon",):
        ax.add_patch(Patch(list(geom.exterior.coords), closed=True, **style))
    elif kind in ("LineString", "LinearRing"):
        xs, ys = geom.xy
        ax.plot(xs, ys, color=style.get("edgecolor", "k"), lw=2)
    elif hasattr(geom, "geoms"):
        for g in geom.geoms:
            _draw_geometry(ax, g, **style)


def _frame(ax, run: IrsimRun, upto: int, config: RobotConfig) -> None:  # noqa: ANN001
    from matplotlib.patches import Circle

    rec = run.record
    ax.clear()
    for g in run.static:
        _draw_geometry(ax, g, facecolor="0.75", edgecolor="0.3")
    for g in rec["moving"][upto]:
        _draw_geometry(ax, g, facecolor="tab:orange", edgecolor="tab:red")
    ax.plot(rec["x"][: upto + 1], rec["y"][: upto + 1], color="tab:blue", lw=1.2)
    stride = max(1, len(rec["x"]) // 12)
    for i in [*range(0, upto, stride), upto]:
        _draw_geometry(ax, rec["body"][i], facecolor="none", edgecolor="tab:green", lw=0.8)
    ax.add_patch(Circle(run.goal, config.goal_tolerance, fill=False, color="tab:purple"))
    ax.plot(*run.goal, marker="*", color="tab:purple")
    ax.set_aspect("equal")
    xs = [*rec["x"], run.goal[0]]
    ys = [*rec["y"], run.goal[1]]
    pad = 6.0
    ax.set_xlim(min(xs) - pad, max(xs) + pad)
    ax.set_ylim(min(ys) - pad, max(ys) + pad)
    ax.set_title(f"{run.world}: {run.outcome} after {run.steps} steps", fontsize=8)
    ax.tick_params(labelsize=6)


def render_run(run: IrsimRun, out: str | os.PathLike, config: RobotConfig = DEFAULT_CONFIG) -> Path:
    """Write ``out`` (``.png``: the whole drive; ``.gif``: an animation of at most :data:`MAX_FRAMES` frames),
    atomically. The run must have been driven with ``record=True``."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    if run.record is None:
        raise ValueError(f"{run.world}: the run was not recorded (drive it with record=True)")
    out = Path(out)
    suffix = out.suffix.lower()
    if suffix not in (".png", ".gif"):
        raise ValueError(f"--render: {out} must end in .png or .gif")
    fig, ax = plt.subplots(figsize=FIGSIZE, dpi=DPI)
    last = len(run.record["x"]) - 1
    try:
        with atomic_path(out) as tmp:
            if suffix == ".png":
                _frame(ax, run, last, config)
                fig.tight_layout()
                fig.savefig(tmp, format="png")
            else:
                every = max(1, -(-last // MAX_FRAMES))
                frames = [*range(0, last, every), last]
                anim = FuncAnimation(fig, lambda i: _frame(ax, run, i, config), frames=frames)
                anim.save(tmp, writer=PillowWriter(fps=10))  # the temporary name ends in .gif too
    finally:
        plt.close(fig)
    return out
