"""A car's body: a rectangle around the reference point, against obstacles of any shape, batched and exact.

The reference point of the law (eq. 1: it moves along theta, theta' = v tan(phi) / l) is the **rear axle's
centre** of a bicycle model. The body (``RobotConfig.length``, ``width``, ``rear_overhang``, units) reaches
``rear_overhang`` behind it and ``length - rear_overhang`` ahead, ``width / 2`` to each side:

    x_body in [-rear_overhang, length - rear_overhang],  y_body in [-width / 2, width / 2]

(body frame: x along the heading, y to the left). ``robot_radius`` > 0 rounds it (every distance below is then
reduced by it). Poses are ``(R,)`` tensors (units, rad); device and dtype follow them.

**Swept collision.** Between two poses the body moves ``v dt`` (0.1 units by default) and turns by at most
``v dt tan(phi_max) / l`` (0.029 rad). The step is checked as the body at the new pose against every obstacle
swept back along the step's displacement (in the new pose's frame): a disc's centre sweeps a segment, a segment
sweeps a parallelogram, each tested against the rectangle by separating axes. The turn within the step is left
out (it moves the front corners by at most reach x 0.029 / 2 ~ 0.04 units sideways from the swept path).
"""

from __future__ import annotations

from typing import NamedTuple

import torch

from neurofuzzy.world.navigation import RobotConfig
from neurofuzzy.world.obstacles import Obstacles, inside_polygon, segment_closest


def _box(config: RobotConfig) -> tuple[float, float, float]:
    """``(centre ahead of the reference point, half length, half width)``."""
    return config.length / 2 - config.rear_overhang, config.length / 2, config.width / 2


class BodyBox(NamedTuple):
    """The body as a rounded box in the reference point's frame (units): centre ``(cx, cy)``, half sizes
    ``hx, hy`` (0, 0 for a point or a disc) and rounding ``radius`` (``robot_radius``)."""

    cx: float
    cy: float
    hx: float
    hy: float
    radius: float


def body_box(config: RobotConfig) -> BodyBox:
    """The body of ``config``: the rectangle (rounded by ``robot_radius``), else the disc of ``robot_radius``
    (a point when 0) round the reference point."""
    if not config.has_body:
        return BodyBox(0.0, 0.0, 0.0, 0.0, config.robot_radius)
    cx, hx, hy = _box(config)
    return BodyBox(cx, 0.0, hx, hy, config.robot_radius)


def body_distance(px: torch.Tensor, py: torch.Tensor, box: BodyBox) -> torch.Tensor:
    """Signed distance (units, negative inside) from the body ``box`` to points ``(...)`` given in the reference
    point's frame (x ahead, y left). A point body gives ``hypot(px, py)``."""
    return box_signed_distance(px - box.cx, py - box.cy, box.hx, box.hy) - box.radius


def to_box_frame(px: torch.Tensor, py: torch.Tensor, x: torch.Tensor, y: torch.Tensor, theta: torch.Tensor,
                 cx: float) -> tuple[torch.Tensor, torch.Tensor]:  # fmt: skip
    """World points ``(R, K)`` in the frame of poses ``(R,)`` (x ahead, y left) moved ``cx`` ahead: the
    box-centred body frame (``cx = 0``: the reference point's frame)."""
    c, s = torch.cos(theta).unsqueeze(-1), torch.sin(theta).unsqueeze(-1)
    dx, dy = px - x.unsqueeze(-1), py - y.unsqueeze(-1)
    return c * dx + s * dy - cx, -s * dx + c * dy


def box_signed_distance(px: torch.Tensor, py: torch.Tensor, hx: float, hy: float) -> torch.Tensor:
    """Signed distance of box-frame points to the box ``|x| <= hx, |y| <= hy`` (negative inside)."""
    qx, qy = px.abs() - hx, py.abs() - hy
    outside = torch.hypot(qx.clamp_min(0.0), qy.clamp_min(0.0))
    return outside + torch.maximum(qx, qy).clamp_max(0.0)


def _corners(hx: float, hy: float, like: torch.Tensor) -> torch.Tensor:
    """``(4, 4)`` the box's edges ``[x0, y0, x1, y1]`` (box frame)."""
    c = [(hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)]
    return like.new_tensor([[*c[i], *c[(i + 1) % 4]] for i in range(4)])


def _sat_overlap(px: list[torch.Tensor], py: list[torch.Tensor], hx: float, hy: float,
                 axes: list[tuple[torch.Tensor, torch.Tensor]]) -> tuple[torch.Tensor, torch.Tensor]:  # fmt: skip
    """Separating axes between the box and the convex hull of the points ``px, py`` (lists of ``(R, K)``):
    ``(overlap on every axis (bool), penetration depth = the least overlap)``, each ``(R, K)``."""
    depth = None
    for ax, ay in axes:
        proj = torch.stack([ax * u + ay * v for u, v in zip(px, py, strict=True)])  # (n, R, K)
        lo, hi = proj.min(0).values, proj.max(0).values
        rad = hx * ax.abs() + hy * ay.abs()
        d = torch.minimum(hi + rad, rad - lo)  # how far the hull must move along the axis to separate
        depth = d if depth is None else torch.minimum(depth, d)
    return depth >= 0, depth


def _unit_normal(ex: torch.Tensor, ey: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    n = torch.hypot(ex, ey)
    safe = torch.where(n > 0, n, torch.ones_like(n))
    return -ey / safe, ex / safe  # zero vector for a degenerate edge: never separates


def _segment_box_candidates(ax, ay, bx, by, hx: float, hy: float):  # noqa: ANN001, ANN202 - (R, K) each
    """Box-frame segments against the box: ``(meet, depth, gaps, qxs, qys)`` — whether they overlap and by how
    much (:func:`_sat_overlap`), and the six candidates of the gap with the segment's point of each (lists of
    ``(R, K)``): its two ends against the box, then each box corner against the segment."""
    one, zero = torch.ones_like(ax), torch.zeros_like(ax)
    meet, depth = _sat_overlap([ax, bx], [ay, by], hx, hy, [(one, zero), (zero, one), _unit_normal(bx - ax, by - ay)])
    gaps, qxs, qys = [box_signed_distance(ax, ay, hx, hy), box_signed_distance(bx, by, hx, hy)], [ax, bx], [ay, by]
    seg = torch.stack([ax, ay, bx, by], dim=-1).unsqueeze(-2)  # (R, K, 1, 4)
    for corner in _corners(hx, hy, ax)[:, :2]:
        d, qx, qy = segment_closest(seg, corner[0].expand_as(ax), corner[1].expand_as(ax))
        gaps.append(d.squeeze(-1))
        qxs.append(qx.squeeze(-1))
        qys.append(qy.squeeze(-1))
    return meet, depth, gaps, qxs, qys


def _segment_box_distance(ax, ay, bx, by, hx: float, hy: float) -> torch.Tensor:  # noqa: ANN001 - (R, K) each
    """Signed distance between box-frame segments and the box: the gap, or minus the penetration depth."""
    meet, depth, gaps, _, _ = _segment_box_candidates(ax, ay, bx, by, hx, hy)
    gap = gaps[0]
    for g in gaps[1:]:
        gap = torch.minimum(gap, g)
    return torch.where(meet, -depth, gap)


def segment_box_nearest(ax, ay, bx, by, hx: float, hy: float):  # noqa: ANN001, ANN201 - (R, K) each
    """:func:`_segment_box_distance` and the segment's point where it is reached, ``(dist, qx, qy)`` each
    ``(R, K)`` (box frame): an end of the segment, or a box corner's nearest point on it (where the segment meets
    the box, the candidate of least gap: any point of contact serves)."""
    meet, depth, gaps, qxs, qys = _segment_box_candidates(ax, ay, bx, by, hx, hy)
    gap, k = torch.stack(gaps).min(0, keepdim=True)
    qx, qy = torch.stack(qxs).gather(0, k)[0], torch.stack(qys).gather(0, k)[0]
    # Meeting the box: the middle of the segment's piece inside it (Liang-Barsky clipping), a point in contact.
    t0, t1 = torch.zeros_like(ax), torch.ones_like(ax)
    for p, q, h in ((ax, bx - ax, hx), (ay, by - ay, hy)):
        safe = torch.where(q != 0, q, torch.ones_like(q))
        lo, hi = torch.minimum((-h - p) / safe, (h - p) / safe), torch.maximum((-h - p) / safe, (h - p) / safe)
        t0 = torch.where(q != 0, torch.maximum(t0, lo), t0)
        t1 = torch.where(q != 0, torch.minimum(t1, hi), t1)
    t = (t0 + t1) / 2
    clipped = meet & (t0 <= t1)
    qx, qy = torch.where(clipped, ax + t * (bx - ax), qx), torch.where(clipped, ay + t * (by - ay), qy)
    return torch.where(meet, -depth, gap[0]), qx, qy


def body_clearance(world: Obstacles, x: torch.Tensor, y: torch.Tensor, theta: torch.Tensor,
                   config: RobotConfig) -> torch.Tensor:  # fmt: skip
    """``(R,)`` signed distance from the rectangular body at poses ``(R,)`` to the nearest obstacle, units
    (negative: overlapping, by the penetration depth; the reference point inside a polygon counts as inside)."""
    cx, hx, hy = _box(config)
    best = torch.full_like(x, torch.inf)
    if world.discs.shape[-2]:
        d = world.discs
        px, py = to_box_frame(d[..., 0], d[..., 1], x, y, theta, cx)
        dist = torch.where(world.disc_mask, box_signed_distance(px, py, hx, hy) - d[..., 2], torch.inf)
        best = torch.minimum(best, dist.min(-1).values)
    if world.has_segments:
        s = world.segments
        ax, ay = to_box_frame(s[..., 0], s[..., 1], x, y, theta, cx)
        bx, by = to_box_frame(s[..., 2], s[..., 3], x, y, theta, cx)
        dist = torch.where(world.segment_mask, _segment_box_distance(ax, ay, bx, by, hx, hy), torch.inf)
        seg = dist.min(-1).values
        seg = torch.where(inside_polygon(world, x, y), -seg.abs(), seg)
        best = torch.minimum(best, seg)
    return best


def swept_body_hits(world: Obstacles, before: tuple[torch.Tensor, torch.Tensor], x: torch.Tensor,
                    y: torch.Tensor, theta: torch.Tensor, config: RobotConfig) -> torch.Tensor:  # fmt: skip
    """``(R,)`` bool: the body touched an obstacle on its way from ``before`` (the previous position) to the
    pose ``(x, y, theta)`` (see the module text); ``robot_radius`` widens the box (square corners)."""
    cx, hx, hy = _box(config)
    hx, hy = hx + config.robot_radius, hy + config.robot_radius
    c, s = torch.cos(theta), torch.sin(theta)
    mx, my = x - before[0], y - before[1]
    # The world relative to the body moved by minus the step: an obstacle at p now was at p + d before.
    dx, dy = (c * mx + s * my).unsqueeze(-1), (-s * mx + c * my).unsqueeze(-1)
    hit = torch.zeros(x.shape, dtype=torch.bool, device=x.device)
    if world.discs.shape[-2]:
        d = world.discs
        px, py = to_box_frame(d[..., 0], d[..., 1], x, y, theta, cx)
        dist = _segment_box_distance(px + dx, py + dy, px, py, hx, hy)
        hit |= (world.disc_mask & (dist < d[..., 2])).any(-1)
    if world.has_segments:
        g = world.segments
        ax, ay = to_box_frame(g[..., 0], g[..., 1], x, y, theta, cx)
        bx, by = to_box_frame(g[..., 2], g[..., 3], x, y, theta, cx)
        one, zero = torch.ones_like(ax), torch.zeros_like(ax)
        axes = [
            (one, zero),
            (zero, one),
            _unit_normal(bx - ax, by - ay),
            _unit_normal(dx.expand_as(ax), dy.expand_as(ax)),
        ]
        meet, _ = _sat_overlap([ax, bx, ax + dx, bx + dx], [ay, by, ay + dy, by + dy], hx, hy, axes)
        hit |= (world.segment_mask & meet).any(-1)
    return hit
