"""A world of any shapes drawn to scale: walls, polygons (holes included), discs, start, goal, paths, a scan.

Built without pyplot (nothing is shown, no global figure list grows); save with
:func:`neurofuzzy.views.workspace_plots.save_figure`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import torch
from matplotlib.figure import Figure
from matplotlib.patches import Circle, PathPatch
from matplotlib.path import Path as MplPath


def _ring_path(poly) -> MplPath:  # noqa: ANN001 - a shapely Polygon
    verts, codes = [], []
    for ring in [poly.exterior, *poly.interiors]:
        xy = np.asarray(ring.coords)[:, :2]
        verts += [*xy, xy[0]]
        codes += [MplPath.MOVETO, *[MplPath.LINETO] * (len(xy) - 1), MplPath.CLOSEPOLY]
    return MplPath(np.asarray(verts), codes)


def _parts(geoms: Sequence) -> list:
    out = []
    for g in geoms:
        out += _parts(g.geoms) if hasattr(g, "geoms") else [g]
    return out


def plot_shapes(*args, **kwargs) -> Figure:  # noqa: ANN002, ANN003 - those of draw_shapes
    """A new figure with :func:`draw_shapes` (same arguments, without ``ax``)."""
    fig = Figure(figsize=(7, 5))
    draw_shapes(fig.add_subplot(1, 1, 1), *args, **kwargs)
    return fig


def draw_shapes(
    ax,  # noqa: ANN001 - a matplotlib Axes
    shapes: Sequence,
    discs: Sequence[Sequence[float]] = (),
    start: Sequence[float] | None = None,
    goal: Sequence[float] | None = None,
    paths: Mapping[str, np.ndarray | torch.Tensor] | None = None,
    scan: tuple | None = None,
    title: str | None = None,
) -> None:
    """Draw the world to scale on ``ax``.

    Args:
        shapes: shapely polygons, multipolygons and lines (walls), any collection of them.
        discs: ``[x, y, r]`` each.
        start: ``(x, y)`` or ``(x, y, theta)`` (rad; drawn as an arrow); goal: ``(x, y)``.
        paths: name -> ``(T, 2+)`` array of x, y (a trajectory).
        scan: ``(x, y, angles (B,), ranges (B,))`` — the sensor's position (units), the beams' world angles
            (rad) and ranges (units, ``inf`` for no return): returns as rays to their hit points, misses omitted.
        title: the axes' title.
    """
    first_poly = first_wall = True
    for g in _parts(shapes):
        if g.geom_type == "Polygon":
            ax.add_patch(PathPatch(_ring_path(g), fc="0.75", ec="0.2", label="polygon" if first_poly else None))
            first_poly = False
        else:
            xy = np.asarray(g.coords)
            ax.plot(xy[:, 0], xy[:, 1], color="0.1", lw=2.5, solid_capstyle="round",
                    label="wall" if first_wall else None)  # fmt: skip
            first_wall = False
    for k, (x, y, r) in enumerate(discs):
        ax.add_patch(Circle((x, y), r, fc="0.6", ec="0.2", label="disc" if k == 0 else None))
    if scan is not None:
        sx, sy, ang, rng = scan
        ang = np.asarray(torch.as_tensor(ang).detach().cpu(), dtype=float)
        rng = np.asarray(torch.as_tensor(rng).detach().cpu(), dtype=float)
        hit = np.isfinite(rng)
        ex, ey = sx + rng[hit] * np.cos(ang[hit]), sy + rng[hit] * np.sin(ang[hit])
        segs = np.stack([np.full_like(ex, sx), ex, np.full(ex.shape, np.nan)], 1).ravel()
        segy = np.stack([np.full_like(ey, sy), ey, np.full(ey.shape, np.nan)], 1).ravel()
        ax.plot(segs, segy, color="tab:orange", lw=0.4, alpha=0.6, label="scan")
        ax.plot(ex, ey, ".", color="tab:red", ms=2)
    for name, p in (paths or {}).items():
        arr = p.detach().cpu().numpy() if isinstance(p, torch.Tensor) else np.asarray(p)
        ax.plot(arr[:, 0], arr[:, 1], lw=1.2, label=name)
    if start is not None:
        ax.plot(start[0], start[1], "o", color="tab:green", label="start")
        if len(start) > 2:
            ax.arrow(start[0], start[1], 4 * np.cos(start[2]), 4 * np.sin(start[2]), width=0.4, color="tab:green")
    if goal is not None:
        ax.plot(goal[0], goal[1], "*", color="tab:red", ms=12, label="goal")
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("x (units)")
    ax.set_ylabel("y (units)")
    if title:
        ax.set_title(title)
    ax.legend(loc="upper right", fontsize=7, framealpha=0.8)


def main(argv: Sequence[str] | None = None) -> None:
    """Command line: draw worlds of a rooms file side by side with the scripted expert's drives."""
    import argparse

    from neurofuzzy.views.workspace_plots import save_figure
    from neurofuzzy.world.rooms import load_rooms
    from neurofuzzy.world.shape_expert import ShapeExpert, drive

    ap = argparse.ArgumentParser(prog="python -m neurofuzzy.views.shape_plots", description=main.__doc__)
    ap.add_argument("--scenarios", required=True, help="a rooms CSV (neurofuzzy.world.rooms)")
    ap.add_argument("--rows", type=int, nargs="+", default=[0, 1], help="which worlds (0-based rows)")
    ap.add_argument("--out", required=True, help="PNG to write (atomically)")
    a = ap.parse_args(argv)
    rooms, world = load_rooms(a.scenarios)
    if not all(0 <= r < len(rooms) for r in a.rows):
        ap.exit(2, f"{ap.prog}: error: --rows: expected rows in 0..{len(rooms) - 1}, got {a.rows}\n")
    rows = torch.tensor(a.rows)
    picked = [rooms[r] for r in a.rows]
    goal = torch.tensor([r.goal for r in picked], dtype=torch.float64)
    start = torch.tensor([r.start for r in picked], dtype=torch.float64)
    out, poses = drive(ShapeExpert(), start, goal, world.select(rows), record=True)
    fig = Figure(figsize=(6 * len(picked), 4.5))
    for i, (r, room) in enumerate(zip(a.rows, picked, strict=True)):
        path = poses[: int(out.steps[i]) + 1, i].numpy()
        draw_shapes(fig.add_subplot(1, len(picked), i + 1), room.shapes, room.pillars, room.start, room.goal,
                    {"expert": path}, title=f"row {r}")  # fmt: skip
    fig.tight_layout()
    save_figure(fig, a.out)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
