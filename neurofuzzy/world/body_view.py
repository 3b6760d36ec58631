"""d_obs from the robot's body (``--d-obs-from body``), by exact geometry, batched over R robots.

With ``RobotConfig.d_obs_from = "body"`` the controller's ``d_obs`` is the distance from the robot's **body** (the
rectangle of ``--robot-length/-width/-rear-overhang``, rounded by ``--robot-radius``; else the disc of
``--robot-radius``; a point body is the reference point) to the nearest obstacle surface point **in view**,
clamped at 0: ``d_obs = 0`` means contact, in every direction. ``theta_obs`` is the bearing of that point **from
the reference point** (the paper's sign), and "in view" is today's: a surface point whose bearing from the
reference point is within ``field_of_view_deg`` of the heading and whose distance from it is at most
``sensor_range``. The same definition holds for the simulated scan (the nearest return to the body among the
returns in view; :mod:`neurofuzzy.world.range_sensor`) and for IR-SIM's LiDAR (:mod:`neurofuzzy.irsim.bridge`).

Per primitive (a disc, a segment), its surface point nearest to the body within the view wedge is found as
:func:`neurofuzzy.world.rays.nearest_in_wedge` finds the nearest to the reference point: the primitive's point
nearest to the body when its bearing is in view; otherwise the first hit of one of the wedge's two edge rays.
Why that is exact: the body distance is convex and the primitive convex, so where the unconstrained minimiser
lies outside the wedge the minimum over the part inside lies on the wedge's boundary; and along a ray from a point
inside the body (the reference point is) the body distance never decreases, so on an edge ray it is least at the
first hit. The same monotony means the nearest point is never occluded from the reference point, and a scan's
beams see it (to the beam spacing). One difference remains at the range's edge: a primitive whose point nearest
to the body lies beyond ``sensor_range`` is not in view here, while a scan may still return some of its nearer
points (more than ``sensor_range`` minus the body's reach away from the body).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch

from neurofuzzy.world.body import (
    BodyBox,
    body_box,
    body_distance,
    box_signed_distance,
    segment_box_nearest,
    to_box_frame,
)
from neurofuzzy.world.navigation import Perception, RobotConfig, theta_obs_from_bearing, wrap_angle
from neurofuzzy.world.obstacles import Obstacles
from neurofuzzy.world.rays import disc_hits, segment_hits


class BodyNearest(NamedTuple):
    """Per primitive (discs first), each ``(R, Kd + Ks)``: the signed body distance (units; inf for padding or
    nothing in view) and the bearing from the reference point relative to the heading (rad, ccw positive) of its
    surface point nearest to the body, within the view (``distance``, ``bearing``) and anywhere (``any_*``)."""

    distance: torch.Tensor
    bearing: torch.Tensor
    any_distance: torch.Tensor
    any_bearing: torch.Tensor


def _nearest_points(world: Obstacles, x: torch.Tensor, y: torch.Tensor, theta: torch.Tensor,
                    box: BodyBox) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:  # fmt: skip
    """Every primitive's point nearest to the body: ``(signed distance, qx, qy)`` each ``(R, K)``, the point in the
    reference point's frame (padding not masked)."""
    dist, qx, qy = [], [], []
    if world.discs.shape[-2]:
        d = world.discs
        u, v = to_box_frame(d[..., 0], d[..., 1], x, y, theta, box.cx)
        v = v - box.cy  # box frame
        gx, gy = u - u.clamp(-box.hx, box.hx), v - v.clamp(-box.hy, box.hy)  # box's nearest point -> centre
        n = torch.hypot(gx, gy)
        safe = torch.where(n > 0, n, torch.ones_like(n))
        r = d[..., 2]
        dist.append(box_signed_distance(u, v, box.hx, box.hy) - r - box.radius)
        qx.append(u - r * gx / safe + box.cx)  # a centre inside the box: the centre itself (in contact anyway)
        qy.append(v - r * gy / safe + box.cy)
    if world.has_segments:
        s = world.segments
        ax, ay = to_box_frame(s[..., 0], s[..., 1], x, y, theta, box.cx)
        bx, by = to_box_frame(s[..., 2], s[..., 3], x, y, theta, box.cx)
        g, px, py = segment_box_nearest(ax, ay - box.cy, bx, by - box.cy, box.hx, box.hy)
        dist.append(g - box.radius)
        qx.append(px + box.cx)
        qy.append(py + box.cy)
    return torch.cat(dist, -1), torch.cat(qx, -1), torch.cat(qy, -1)


def nearest_to_body(world: Obstacles, x: torch.Tensor, y: torch.Tensor, theta: torch.Tensor, half_fov: float,
                    max_range: float, box: BodyBox, centre: float = 0.0) -> BodyNearest:  # fmt: skip
    """Per primitive, its surface point nearest to the body ``box`` within the wedge at the reference point
    ``(x, y)`` ``(R,)`` of half-angle ``half_fov`` (rad, up to pi) and radius ``max_range`` around the direction
    ``centre`` (rad) left of the heading ``theta`` ``(R,)`` (see the module text). Bearings are relative to that
    direction."""
    mask = torch.cat([world.disc_mask, world.segment_mask], dim=-1)
    if mask.shape[-1] == 0:
        empty = x.new_zeros((x.shape[0], 0))
        return BodyNearest(empty, empty, empty, empty)
    dist, qx, qy = _nearest_points(world, x, y, theta, box)
    bearing = any_bearing = wrap_angle(torch.atan2(qy, qx) - centre)
    any_dist = torch.where(mask, dist, torch.inf)
    inside = (bearing.abs() <= half_fov) & (torch.hypot(qx, qy) <= max_range)
    if half_fov < math.pi:
        rows, ks = torch.nonzero(~inside & mask, as_tuple=True)  # only these need the edge rays
        edge_d = torch.full_like(dist, torch.inf)
        edge_b = torch.zeros_like(bearing)
        if rows.numel():
            offsets = torch.tensor([half_fov, -half_fov], dtype=x.dtype, device=x.device)  # left, right
            edges = theta[rows].unsqueeze(-1) + (centre + offsets)  # (M, 2)
            h = torch.full_like(edges, torch.inf)
            kd = world.discs.shape[-2]
            if kd:
                disc = world.discs[rows, ks.clamp(max=kd - 1)].unsqueeze(-2)  # (M, 1, 3)
                h = torch.where((ks < kd).unsqueeze(-1), disc_hits(disc, x[rows], y[rows], edges).squeeze(-1), h)
            if world.has_segments:
                seg = world.segments[rows, (ks - kd).clamp_min(0)].unsqueeze(-2)  # (M, 1, 4)
                h = torch.where((ks >= kd).unsqueeze(-1), segment_hits(seg, x[rows], y[rows], edges).squeeze(-1), h)
            h = torch.where(h <= max_range, h, torch.inf)
            hit = torch.isfinite(h)
            t = torch.where(hit, h, torch.zeros_like(h))
            a = centre + offsets
            f = torch.where(hit, body_distance(t * torch.cos(a), t * torch.sin(a), box), torch.inf)
            best, side = f.min(dim=-1)
            edge_d[rows, ks] = best
            edge_b[rows, ks] = offsets[side]
        dist = torch.where(inside, dist, edge_d)
        bearing = torch.where(inside, bearing, edge_b)
    else:
        dist = torch.where(inside, dist, torch.inf)
    return BodyNearest(torch.where(mask, dist, torch.inf), bearing, any_dist, any_bearing)


def perceive_from_body(x: torch.Tensor, y: torch.Tensor, theta: torch.Tensor, world: Obstacles, config: RobotConfig,
                       box: BodyBox | None = None) -> Perception:  # fmt: skip
    """Exact geometry perception with d_obs from the body (``box``, default :func:`body_box` of ``config``):
    the nearest surface point in view (``field_of_view_deg``, ``sensor_range`` from the reference point); none in
    view: the point nearest to the body anywhere, ``seen`` False (as :func:`~neurofuzzy.world.navigation.
    perceive_scene`). Pose ``(R,)``; outputs ``(R,)``: ``theta_obs`` deg, ``d_obs`` >= 0 units."""
    box = body_box(config) if box is None else box
    near = nearest_to_body(world, x, y, theta, math.radians(config.field_of_view_deg), config.sensor_range, box)
    if near.distance.shape[-1] == 0:
        inf = torch.full_like(x, torch.inf)
        return Perception(torch.zeros_like(x), inf, torch.zeros_like(x, dtype=torch.bool))
    d, k = near.distance.min(dim=-1, keepdim=True)
    seen = torch.isfinite(d).squeeze(-1)
    d_any, k_any = near.any_distance.min(dim=-1, keepdim=True)
    d_obs = torch.where(seen, d.squeeze(-1), d_any.squeeze(-1)).clamp_min(0.0)
    bearing = torch.where(seen, near.bearing.gather(-1, k).squeeze(-1), near.any_bearing.gather(-1, k_any).squeeze(-1))
    return Perception(theta_obs_from_bearing(wrap_angle(bearing)), d_obs, seen)
