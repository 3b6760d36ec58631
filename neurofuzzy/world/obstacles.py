"""Obstacles of any shape, batched over R robots (each its own world): discs and segments, with masks.

One representation everywhere (perception, collision, clearance, the simulated range sensor):

==================  ============  ===================================================================
field               shape         meaning (units, world frame REP 103)
==================  ============  ===================================================================
``discs``           ``(R,Kd,3)``  ``[x, y, r]`` of every disc; padding rows are ``[0, 0, 0]``
``disc_mask``       ``(R,Kd)``    bool, True where ``discs`` holds a real disc
``segments``        ``(R,Ks,4)``  ``[x0, y0, x1, y1]``: walls, open polylines and polygon edges; padding 0
``segment_mask``    ``(R,Ks)``    bool, True where ``segments`` holds a real segment
``polygon``         ``(R,Ks)``    int64: which polygon of its row a segment bounds (0, 1, ...), -1 for a wall
                                  or an open polyline; a polygon with holes has all its rings' edges under
                                  one id, so the even-odd rule of :func:`inside_polygon` sees the holes
==================  ============  ===================================================================

Every function is exact and analytical (no sampling); device and dtype follow the tensors. A polygon's surface
is its edges: outside it, the distance to the polygon is the distance to its nearest edge; inside it, the
clearance is that distance negated.

This is the only obstacle type the scene (:class:`~neurofuzzy.world.scene.Scene`), perception, the law, the
expert, collision, clearance and the simulator pass around. File readers convert their columns to it once
(:meth:`Obstacles.from_columns`: a scenario's or a drive's ``obstacle_x/_y/_r`` and ``obstacle<k>_*`` groups,
NaN where absent). The one-disc fast paths are chosen from the shape alone (:attr:`Obstacles.single`: one disc
slot, no segments).
"""

from __future__ import annotations

from typing import NamedTuple

import torch


class Obstacles(NamedTuple):
    """The obstacles of R worlds (see the module table)."""

    discs: torch.Tensor
    disc_mask: torch.Tensor
    segments: torch.Tensor
    segment_mask: torch.Tensor
    polygon: torch.Tensor

    @classmethod
    def from_discs(cls, discs: torch.Tensor, mask: torch.Tensor | None = None) -> Obstacles:
        """Discs ``(R, Kd, 3)`` (mask ``(R, Kd)``, default all present) and no segments. One slot with some
        disc absent gets a second, empty slot: :attr:`single` promises every world its one disc."""
        if mask is None:
            mask = torch.ones(discs.shape[:-1], dtype=torch.bool, device=discs.device)
        elif discs.shape[-2] == 1 and not bool(mask.all()):
            discs, mask = torch.cat([discs, torch.zeros_like(discs)], dim=-2), torch.cat([mask, mask & False], -1)
        r = discs.shape[0]
        return cls(discs, mask, discs.new_zeros((r, 0, 4)), mask.new_zeros((r, 0)),
                   torch.zeros((r, 0), dtype=torch.long, device=discs.device))  # fmt: skip

    @classmethod
    def from_columns(cls, first: torch.Tensor, extra: torch.Tensor | None = None) -> Obstacles:
        """The discs of the file layout: the first obstacle ``(R, 3)`` ``[x, y, r]`` and the others ``(R, K-1, 3)``
        (None: none), NaN rows where a world has fewer (padding becomes ``[0, 0, 0]``, masked)."""
        return cls.from_discs(*pad_discs(first, extra))

    @classmethod
    def disc(cls, x: torch.Tensor, y: torch.Tensor, r: torch.Tensor) -> Obstacles:
        """One disc per world from its ``(R,)`` centre and radius (units; all broadcast), stored column by
        column (:meth:`columnar`)."""
        x, y, r = torch.broadcast_tensors(x, y, r)
        return cls.from_discs(torch.stack([x, y, r]).unsqueeze(-1).permute(1, 2, 0))

    def with_segments(self, segments: torch.Tensor, mask: torch.Tensor, polygon: torch.Tensor) -> Obstacles:
        """These discs and the given segments ``(R, Ks, 4)``, mask and polygon ids ``(R, Ks)``."""
        return self._replace(segments=segments, segment_mask=mask, polygon=polygon)

    @property
    def has_segments(self) -> bool:
        return self.segments.shape[-2] > 0

    @property
    def single(self) -> bool:
        """True for one disc per world (every one present, :meth:`from_discs`) and no segments: the one-obstacle
        code of the paper runs."""
        return self.discs.shape[-2] == 1 and not self.has_segments

    def first_disc(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``(x, y, r)`` of every world's first disc slot, each ``(R,)`` (views; contiguous when stored
        :meth:`columnar`; padding: 0, 0, 0)."""
        x, y, r = self.discs[:, 0].unbind(-1)
        return x, y, r

    def columnar(self) -> Obstacles:
        """The same obstacles with the discs stored as ``(3, R, Kd)`` and viewed as ``(R, Kd, 3)``: each of
        ``x, y, r`` is a contiguous ``(R, Kd)`` tensor, which the per-step arithmetic reads fastest."""
        discs = self.discs.permute(2, 0, 1).contiguous().permute(1, 2, 0)
        return self._replace(discs=discs)

    def select(self, rows: torch.Tensor) -> Obstacles:
        """The worlds of ``rows`` ``(S,)`` (int64), e.g. one per visited pose."""
        return Obstacles(*(t[rows] for t in self))

    def to(self, device: torch.device | str | None = None, dtype: torch.dtype | None = None) -> Obstacles:
        """A copy on ``device``; the floating tensors in ``dtype`` (None keeps it)."""
        d, dm, s, sm, p = self
        return Obstacles(d.to(device=device, dtype=dtype), dm.to(device), s.to(device=device, dtype=dtype),
                         sm.to(device), p.to(device))  # fmt: skip


def pad_discs(first: torch.Tensor, extra: torch.Tensor | None) -> tuple[torch.Tensor, torch.Tensor]:
    """Padded discs ``(R, K, 3)`` and mask ``(R, K)`` from the first obstacle ``(R, 3)`` and the others
    ``(R, K-1, 3)`` with NaN rows where a world has fewer (the file layout); padding becomes ``[0, 0, 0]``."""
    first = first.unsqueeze(-2)  # (R, 1, 3)
    first_present = ~torch.isnan(first).any(dim=-1)  # (R, 1): a world of shapes may have no first disc
    if not bool(first_present.all()):
        first = torch.where(first_present.unsqueeze(-1), first, torch.zeros_like(first))
    if extra is None or extra.shape[-2] == 0:
        return first, first_present
    present = ~torch.isnan(extra).any(dim=-1)  # (R, K-1)
    extra = torch.where(present.unsqueeze(-1), extra, torch.zeros_like(extra))
    return torch.cat([first, extra], dim=-2), torch.cat([first_present, present], dim=-1)


def segments_from_padded(
    segments: torch.Tensor, polygon: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """``(segments, mask, polygon)`` from the file layout: ``(R, Ks, 4)`` with NaN rows for padding."""
    mask = ~torch.isnan(segments).any(dim=-1)
    segments = torch.where(mask.unsqueeze(-1), segments, torch.zeros_like(segments))
    return segments, mask, torch.where(mask, polygon, torch.full_like(polygon, -1))


# --- nearest surface points --------------------------------------------------------------------------------


def disc_distances(obstacles: Obstacles, px: torch.Tensor, py: torch.Tensor) -> torch.Tensor:
    """``(R, Kd)`` signed distance from the points ``(R,)`` to every disc surface (negative inside; inf on
    padding)."""
    d, m = obstacles.discs, obstacles.disc_mask
    dist = torch.hypot(d[..., 0] - px.unsqueeze(-1), d[..., 1] - py.unsqueeze(-1)) - d[..., 2]
    return torch.where(m, dist, torch.inf)


def segment_closest(
    segments: torch.Tensor, px: torch.Tensor, py: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The point of every segment ``(..., Ks, 4)`` nearest to ``(px, py)`` ``(...,)``: ``(distance, qx, qy)``,
    each ``(..., Ks)`` (padding is not masked here)."""
    x0, y0, x1, y1 = segments.unbind(-1)
    ex, ey = x1 - x0, y1 - y0
    wx, wy = px.unsqueeze(-1) - x0, py.unsqueeze(-1) - y0
    e2 = ex * ex + ey * ey
    t = torch.where(e2 > 0, (wx * ex + wy * ey) / e2.clamp_min(torch.finfo(e2.dtype).tiny), 0.0).clamp(0.0, 1.0)
    qx, qy = x0 + t * ex, y0 + t * ey
    return torch.hypot(px.unsqueeze(-1) - qx, py.unsqueeze(-1) - qy), qx, qy


def segment_distances(obstacles: Obstacles, px: torch.Tensor, py: torch.Tensor) -> torch.Tensor:
    """``(R, Ks)`` distance from the points ``(R,)`` to every segment (inf on padding)."""
    dist = segment_closest(obstacles.segments, px, py)[0]
    return torch.where(obstacles.segment_mask, dist, torch.inf)


def inside_polygon(obstacles: Obstacles, px: torch.Tensor, py: torch.Tensor) -> torch.Tensor:
    """``(R,)`` bool: the point lies inside a polygon of its world (even-odd rule per polygon id)."""
    seg, m, pid = obstacles.segments, obstacles.segment_mask, obstacles.polygon
    if seg.shape[-2] == 0:
        return torch.zeros(px.shape, dtype=torch.bool, device=px.device)
    x0, y0, x1, y1 = seg.unbind(-1)
    qx, qy = px.unsqueeze(-1), py.unsqueeze(-1)
    straddles = (y0 > qy) != (y1 > qy)  # (R, Ks): the edge crosses the horizontal line through the point
    dy = torch.where(straddles, y1 - y0, torch.ones_like(y1))
    x_cross = x0 + (qy - y0) * (x1 - x0) / dy
    crossing = straddles & (qx < x_cross) & m & (pid >= 0)
    n_poly = int(pid.max()) + 2 if pid.numel() else 1
    counts = torch.zeros((*px.shape, n_poly), dtype=torch.long, device=px.device)
    counts.scatter_add_(-1, (pid + 1).clamp_min(0), crossing.long())
    return (counts[..., 1:] % 2 == 1).any(dim=-1)


def clearance(obstacles: Obstacles, px: torch.Tensor, py: torch.Tensor) -> torch.Tensor:
    """``(R,)`` signed distance from the points to the nearest obstacle surface, units: negative inside a disc
    or a polygon (inf in a world without obstacles)."""
    if obstacles.single:  # one disc each: no (R, 1) detour (the per-step check of one-obstacle suites)
        ox, oy, r = obstacles.first_disc()
        return torch.hypot(ox - px, oy - py) - r
    d = disc_distances(obstacles, px, py).min(dim=-1).values if obstacles.discs.shape[-2] else None
    if not obstacles.has_segments:
        return d if d is not None else torch.full_like(px, torch.inf)
    s = segment_distances(obstacles, px, py).min(dim=-1).values
    s = torch.where(inside_polygon(obstacles, px, py), -s, s)
    return s if d is None else torch.minimum(d, s)


# --- swept collision: the step's chord ------------------------------------------------------------------


def _cross(ax: torch.Tensor, ay: torch.Tensor, bx: torch.Tensor, by: torch.Tensor) -> torch.Tensor:
    return ax * by - ay * bx


def segments_intersect(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """``(...)`` bool: the closed segments ``a`` and ``b`` ``(..., 4)`` share a point (touching counts)."""
    ax0, ay0, ax1, ay1 = a.unbind(-1)
    bx0, by0, bx1, by1 = b.unbind(-1)
    d1 = _cross(ax1 - ax0, ay1 - ay0, bx0 - ax0, by0 - ay0)
    d2 = _cross(ax1 - ax0, ay1 - ay0, bx1 - ax0, by1 - ay0)
    d3 = _cross(bx1 - bx0, by1 - by0, ax0 - bx0, ay0 - by0)
    d4 = _cross(bx1 - bx0, by1 - by0, ax1 - bx0, ay1 - by0)
    proper = (d1 * d2 <= 0) & (d3 * d4 <= 0)
    # Collinear pieces pass the test above with all four zero: they meet only where their extents overlap.
    collinear = (d1 == 0) & (d2 == 0)
    overlap_x = torch.maximum(torch.minimum(ax0, ax1), torch.minimum(bx0, bx1)) <= torch.minimum(
        torch.maximum(ax0, ax1), torch.maximum(bx0, bx1))  # fmt: skip
    overlap_y = torch.maximum(torch.minimum(ay0, ay1), torch.minimum(by0, by1)) <= torch.minimum(
        torch.maximum(ay0, ay1), torch.maximum(by0, by1))  # fmt: skip
    return torch.where(collinear, overlap_x & overlap_y, proper)


def segment_segment_distance(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """``(...)`` distance between the closed segments ``a`` and ``b`` ``(..., 4)`` (0 where they meet)."""
    ends = [
        segment_closest(b.unsqueeze(-2), a[..., 0], a[..., 1])[0].squeeze(-1),
        segment_closest(b.unsqueeze(-2), a[..., 2], a[..., 3])[0].squeeze(-1),
        segment_closest(a.unsqueeze(-2), b[..., 0], b[..., 1])[0].squeeze(-1),
        segment_closest(a.unsqueeze(-2), b[..., 2], b[..., 3])[0].squeeze(-1),
    ]
    d = torch.stack(ends, dim=-1).min(dim=-1).values
    return torch.where(segments_intersect(a, b), torch.zeros_like(d), d)


def chord_hits(
    obstacles: Obstacles,
    x0: torch.Tensor,
    y0: torch.Tensor,
    x1: torch.Tensor,
    y1: torch.Tensor,
    radius: float = 0.0,
) -> torch.Tensor:
    """``(R,)`` bool: a disc of ``radius`` (0: the point) moved along the chord ``(x0, y0) -> (x1, y1)``
    (each ``(R,)``) touches a segment closer than ``radius`` (0: crosses or touches it), or passes a disc
    closer than ``radius`` to its surface, on the way — what a check at the two ends alone misses."""
    chord = torch.stack([x0, y0, x1, y1], dim=-1)  # (R, 4)
    hit = torch.zeros(x0.shape, dtype=torch.bool, device=x0.device)
    if obstacles.discs.shape[-2]:
        d = obstacles.discs
        per_disc = chord[:, None, None, :].expand(-1, d.shape[-2], 1, 4)  # (R, Kd, 1, 4)
        dist = segment_closest(per_disc, d[..., 0], d[..., 1])[0].squeeze(-1)  # (R, Kd): chord to each centre
        hit = hit | (obstacles.disc_mask & (dist < d[..., 2] + radius)).any(dim=-1)
    if obstacles.has_segments:
        c = chord.unsqueeze(-2).expand_as(obstacles.segments)
        if radius > 0:
            touch = segment_segment_distance(c, obstacles.segments) < radius
        else:
            touch = segments_intersect(c, obstacles.segments)
        hit = hit | (obstacles.segment_mask & touch).any(dim=-1)
    return hit
