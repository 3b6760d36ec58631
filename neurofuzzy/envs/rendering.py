"""A numpy rasteriser for the environment's ``render_mode="rgb_array"`` (no matplotlib): obstacles as grey
discs, walls and polygon edges as dark grey lines, the path so far in blue, the target as a red square and the
robot as a black dot with a heading tick."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

SIZE = 400  # pixels, square
MARGIN = 10.0  # units around the scene


def rasterise(
    obstacles: Sequence[tuple[float, float, float]],
    pose: tuple[float, float, float],
    goal: tuple[float, float],
    path: Sequence[tuple[float, float]] = (),
    size: int = SIZE,
    segments: Sequence[tuple[float, float, float, float]] = (),
) -> np.ndarray:
    """An ``(size, size, 3)`` uint8 RGB image of the scene, x to the right, y up, equal scales."""
    xs = [pose[0], goal[0], *(p[0] for p in path)] + [o[0] + s * o[2] for o in obstacles for s in (-1, 1)]
    ys = [pose[1], goal[1], *(p[1] for p in path)] + [o[1] + s * o[2] for o in obstacles for s in (-1, 1)]
    xs += [e for g in segments for e in (g[0], g[2])]
    ys += [e for g in segments for e in (g[1], g[3])]
    x0, y0 = min(xs) - MARGIN, min(ys) - MARGIN
    span = max(max(xs) - x0, max(ys) - y0) + MARGIN
    scale = (size - 1) / span  # pixels per unit
    img = np.full((size, size, 3), 255, dtype=np.uint8)
    col = (np.arange(size) + 0.5) / scale + x0  # (W,) world x of each pixel column
    row = (size - 1 - np.arange(size) + 0.5) / scale + y0  # (H,) world y of each pixel row (y up)
    gx, gy = np.meshgrid(col, row)  # (H, W)
    for ox, oy, r in obstacles:
        img[(gx - ox) ** 2 + (gy - oy) ** 2 <= r * r] = (170, 170, 170)

    def pixel(x: float, y: float) -> tuple[int, int]:
        return int(round(size - 1 - (y - y0) * scale)), int(round((x - x0) * scale))

    def dot(x: float, y: float, radius: int, colour: tuple[int, int, int]) -> None:
        i, j = pixel(x, y)
        img[max(i - radius, 0) : i + radius + 1, max(j - radius, 0) : j + radius + 1] = colour

    for x0, y0, x1, y1 in segments:  # a dot every half pixel along each segment
        n = int(math.hypot(x1 - x0, y1 - y0) * scale * 2) + 2
        for t in np.linspace(0.0, 1.0, n):
            dot(x0 + t * (x1 - x0), y0 + t * (y1 - y0), 0, (90, 90, 90))
    for x, y in path:
        dot(x, y, 0, (31, 119, 180))
    dot(goal[0], goal[1], 4, (214, 39, 40))
    x, y, th = pose
    for k in range(12):
        dot(x + k / scale * math.cos(th), y + k / scale * math.sin(th), 1, (0, 0, 0))
    dot(x, y, 3, (0, 0, 0))
    return img
