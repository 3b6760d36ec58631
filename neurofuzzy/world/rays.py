"""Rays against obstacles, and the nearest surface point in a view wedge, batched and exact.

Distances in units, angles in rad (world frame, counter-clockwise positive); device and dtype follow the
tensors. A ray that starts inside a disc returns 0 (the sensor is in the obstacle); a ray parallel to a segment
does not hit it (its ends are hit by the neighbouring rays); no hit is ``inf``, as in ROS ``LaserScan``.

**The view wedge** of a pose ``(x, y, theta)`` is every point within ``max_range`` whose bearing from the
heading is within ``+-half_fov``. The nearest surface point of a primitive *within* the wedge is found
analytically: the primitive's nearest point when it lies in the wedge; otherwise (the distance is convex and
the primitive convex, so the minimum over the part inside lies on the wedge's boundary) the first hit of one of
the wedge's two edge rays.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch

from neurofuzzy.world.obstacles import Obstacles, segment_closest


def disc_hits(discs: torch.Tensor, ox: torch.Tensor, oy: torch.Tensor, angles: torch.Tensor) -> torch.Tensor:
    """``(R, B, Kd)`` distance along each ray ``angles`` ``(R, B)`` from ``(ox, oy)`` ``(R,)`` to each disc
    ``(R, Kd, 3)`` (inf: missed; padding is not masked here)."""
    ux, uy = torch.cos(angles).unsqueeze(-1), torch.sin(angles).unsqueeze(-1)  # (R, B, 1)
    fx = (ox.unsqueeze(-1) - discs[..., 0]).unsqueeze(-2)  # (R, 1, Kd)
    fy = (oy.unsqueeze(-1) - discs[..., 1]).unsqueeze(-2)
    r = discs[..., 2].unsqueeze(-2)
    b = fx * ux + fy * uy  # (R, B, Kd)
    c = fx * fx + fy * fy - r * r  # (R, 1, Kd): < 0 inside
    disc = b * b - c
    t0 = -b - disc.clamp_min(0.0).sqrt()
    hit = torch.where((disc >= 0) & (t0 >= 0), t0, torch.inf)
    return torch.where(c < 0, torch.zeros_like(hit), hit)


def segment_hits(segments: torch.Tensor, ox: torch.Tensor, oy: torch.Tensor, angles: torch.Tensor) -> torch.Tensor:
    """``(R, B, Ks)`` distance along each ray ``angles`` ``(R, B)`` from ``(ox, oy)`` ``(R,)`` to each segment
    ``(R, Ks, 4)`` (inf: missed or parallel; padding is not masked here)."""
    ux, uy = torch.cos(angles).unsqueeze(-1), torch.sin(angles).unsqueeze(-1)  # (R, B, 1)
    x0, y0, x1, y1 = (v.unsqueeze(-2) for v in segments.unbind(-1))  # (R, 1, Ks)
    ex, ey = x1 - x0, y1 - y0
    ax, ay = x0 - ox[:, None, None], y0 - oy[:, None, None]  # origin -> segment start
    denom = ux * ey - uy * ex  # cross(u, e)
    safe = torch.where(denom == 0, torch.ones_like(denom), denom)
    t = (ax * ey - ay * ex) / safe  # along the ray
    s = (ax * uy - ay * ux) / safe  # along the segment
    ok = (denom != 0) & (t >= 0) & (s >= 0) & (s <= 1)
    return torch.where(ok, t, torch.inf)


def ray_distances(obstacles: Obstacles, ox: torch.Tensor, oy: torch.Tensor, angles: torch.Tensor) -> torch.Tensor:
    """``(R, B)`` first hit of each ray ``angles`` ``(R, B)`` (world, rad) from ``(ox, oy)`` ``(R,)`` among
    every obstacle of its world, units (inf: nothing hit)."""
    best = torch.full(angles.shape, torch.inf, dtype=angles.dtype, device=angles.device)
    if obstacles.discs.shape[-2]:
        d = disc_hits(obstacles.discs, ox, oy, angles)
        best = torch.where(obstacles.disc_mask.unsqueeze(-2), d, torch.inf).min(dim=-1).values
    if obstacles.has_segments:
        s = segment_hits(obstacles.segments, ox, oy, angles)
        best = torch.minimum(best, torch.where(obstacles.segment_mask.unsqueeze(-2), s, torch.inf).min(dim=-1).values)
    return best


class WedgeNearest(NamedTuple):
    """The nearest surface point of every primitive within a view wedge, each ``(R, Kd + Ks)`` (discs first)."""

    distance: torch.Tensor  # units from the apex; inf where the primitive has no point in the wedge or is padding
    bearing: torch.Tensor  # rad, relative to the heading, counter-clockwise positive, in [-half_fov, half_fov]


def _wrap(a: torch.Tensor) -> torch.Tensor:
    return torch.remainder(a + math.pi, 2 * math.pi) - math.pi


def nearest_in_wedge(
    obstacles: Obstacles,
    x: torch.Tensor,
    y: torch.Tensor,
    theta: torch.Tensor,
    half_fov: float,
    max_range: float = math.inf,
) -> WedgeNearest:
    """Per primitive, its nearest surface point within the wedge at ``(x, y)`` ``(R,)`` around ``theta``
    ``(R,)`` of half-angle ``half_fov`` (rad, up to pi) and radius ``max_range`` (see the module text).

    An apex inside a disc gives that disc at distance 0 in the direction of its centre."""
    d, sm = obstacles.discs, obstacles.segment_mask
    parts_d, parts_b = [], []
    if d.shape[-2]:
        dx, dy = d[..., 0] - x.unsqueeze(-1), d[..., 1] - y.unsqueeze(-1)
        parts_d.append((torch.hypot(dx, dy) - d[..., 2]).clamp_min(0.0))
        parts_b.append(_wrap(torch.atan2(dy, dx) - theta.unsqueeze(-1)))
    if obstacles.has_segments:
        dist, qx, qy = segment_closest(obstacles.segments, x, y)
        parts_d.append(dist)
        parts_b.append(_wrap(torch.atan2(qy - y.unsqueeze(-1), qx - x.unsqueeze(-1)) - theta.unsqueeze(-1)))
    mask = torch.cat([obstacles.disc_mask, sm], dim=-1)
    if not parts_d:
        empty = x.new_zeros((x.shape[0], 0))
        return WedgeNearest(empty, empty)
    dist, bearing = torch.cat(parts_d, dim=-1), torch.cat(parts_b, dim=-1)  # (R, K)
    if half_fov < math.pi:
        inside = bearing.abs() <= half_fov
        # Only primitives whose own nearest point is outside the wedge (and within range: the nearest point in
        # the wedge is no nearer) need the edge rays; they are gathered, usually a small share.
        rows, ks = torch.nonzero(~inside & mask & (dist <= max_range), as_tuple=True)
        edge_d = torch.full_like(dist, torch.inf)
        edge_b = torch.zeros_like(bearing)
        if rows.numel():
            edges = torch.stack([theta[rows] + half_fov, theta[rows] - half_fov], dim=-1)  # (M, 2): left, right
            h = torch.full_like(edges, torch.inf)
            kd = d.shape[-2]
            if kd:
                disc = d[rows, ks.clamp(max=kd - 1)].unsqueeze(-2)  # (M, 1, 3)
                h = torch.where((ks < kd).unsqueeze(-1), disc_hits(disc, x[rows], y[rows], edges).squeeze(-1), h)
            if obstacles.has_segments:
                seg = obstacles.segments[rows, (ks - kd).clamp_min(0)].unsqueeze(-2)  # (M, 1, 4)
                h = torch.where((ks >= kd).unsqueeze(-1), segment_hits(seg, x[rows], y[rows], edges).squeeze(-1), h)
            edge_d[rows, ks] = h.min(dim=-1).values
            edge_b[rows, ks] = torch.where(h[:, 0] <= h[:, 1], half_fov, -half_fov).to(dist.dtype)
        dist = torch.where(inside, dist, edge_d)
        bearing = torch.where(inside, bearing, edge_b)
    dist = torch.where(mask & (dist <= max_range), dist, torch.inf)
    return WedgeNearest(dist, bearing)
