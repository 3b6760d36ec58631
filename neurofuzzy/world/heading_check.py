"""A drive's headings against its direction of travel: catches headings written in degrees that stay small.

The unit check of the drive reader (``|theta| <= 2 pi``) cannot tell a heading of 3 degrees written as ``3.0``
from 3 radians. The positions can: a car-like robot moves along its heading (eq. 1 integrated over a step moves
the reference point along ``theta + half the step's turn``), so between two rows the direction of travel
``atan2(dy, dx)`` lies within a few degrees of ``theta``. Headings in degrees are off by ``0.98 |theta|`` radians:
as soon as they exceed half a degree, most rows disagree by more than :data:`TOLERANCE`.

A file is refused only when its headings disagree read as radians and agree read as degrees, each judged by the
median over the rows that move, so that noisy positions (a logged drive) or a tight turn of a few rows never
refuse a file; the row named is the first that disagrees.
"""

from __future__ import annotations

import numpy as np

#: A row disagrees when its heading and its direction of travel differ by more than this (rad, about 29 deg):
#: far beyond half a step's turn (at most 0.015 rad with the default robot) and a centre-point slip angle.
TOLERANCE = 0.5
#: Steps shorter than this (units) have no reliable direction.
MIN_STEP = 1e-6


def _disagreement(direction: np.ndarray, theta: np.ndarray) -> np.ndarray:
    return np.abs((direction - theta + np.pi) % (2 * np.pi) - np.pi)


def heading_mismatch(x: np.ndarray, y: np.ndarray, theta: np.ndarray) -> tuple[int, str] | None:
    """``(row, why)`` when the headings (``(T,)``) disagree with the direction of travel between the rows'
    positions ``x``, ``y`` (units, ``(T,)``) as radians but agree as degrees: the median disagreement over the rows
    that move is above :data:`TOLERANCE` read as radians and within it read as degrees. ``row`` is the first
    disagreeing row (0-based). ``None`` otherwise (a file that fits neither reading is not judged here)."""
    dx, dy = np.diff(x), np.diff(y)
    moving = np.flatnonzero(np.hypot(dx, dy) > MIN_STEP)
    if moving.size == 0:
        return None
    direction = np.arctan2(dy[moving], dx[moving])
    off = _disagreement(direction, theta[moving])
    if np.median(off) <= TOLERANCE or np.median(_disagreement(direction, np.radians(theta[moving]))) > TOLERANCE:
        return None
    first = int(np.argmax(off > TOLERANCE))
    row = int(moving[first])
    return row, (
        f"the heading {float(theta[row]):.6g} disagrees with the direction of travel to the next row "
        f"({float(direction[first]):.3g} rad) by {float(off[first]):.2g} rad, as on {int((off > TOLERANCE).sum())} "
        f"of the {moving.size} rows that move, while read as degrees the headings agree with it"
    )
