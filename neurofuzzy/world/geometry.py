"""Shortest collision-free paths around one circular obstacle, batched over R problems.

The shortest path in the plane from ``start`` to ``goal`` that does not enter the open disc of ``radius``
around ``centre`` is either the straight segment (when it does not enter the disc) or
*tangent–arc–tangent*: the tangent from the start to the circle, an arc along the circle, and the tangent
from the circle to the goal. All lengths are in the units of the inputs; every tensor is ``(R,)`` or
``(R, 2)``, and device and dtype follow the inputs.
"""

from __future__ import annotations

from typing import NamedTuple

import torch


class CirclePath(NamedTuple):
    """The shortest path around a disc, for R problems.

    =============== ========= =============================================================================
    field           shape     meaning
    =============== ========= =============================================================================
    ``length``      ``(R,)``  length of the shortest collision-free path, units
    ``blocked``     ``(R,)``  bool: the straight segment enters the open disc
    ``tangent_in``  ``(R,2)`` point where the path meets the circle (``start`` when not blocked)
    ``tangent_out`` ``(R,2)`` point where the path leaves the circle (``goal`` when not blocked)
    ``turn``        ``(R,)``  +1: the path goes counter-clockwise around the centre, -1: clockwise,
                              0: not blocked. When both ways are equally short (start, centre and goal
                              collinear, exact cross product 0) the path goes counter-clockwise (+1).
    =============== ========= =============================================================================
    """

    length: torch.Tensor
    blocked: torch.Tensor
    tangent_in: torch.Tensor
    tangent_out: torch.Tensor
    turn: torch.Tensor


def _cross(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _dot(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    return (a * b).sum(-1)


def segment_distance(start: torch.Tensor, goal: torch.Tensor, point: torch.Tensor) -> torch.Tensor:
    """Distance ``(R,)`` from ``point`` ``(R, 2)`` to the segment ``start``–``goal`` ``(R, 2)``."""
    seg = goal - start  # (R, 2)
    seg2 = _dot(seg, seg)
    t = torch.where(seg2 > 0, _dot(point - start, seg) / seg2.clamp_min(torch.finfo(seg.dtype).tiny), 0.0)
    closest = start + t.clamp(0.0, 1.0).unsqueeze(-1) * seg  # (R, 2)
    return torch.linalg.vector_norm(point - closest, dim=-1)


def tangent_arc_tangent(
    start: torch.Tensor, goal: torch.Tensor, centre: torch.Tensor, radius: torch.Tensor
) -> CirclePath:
    """Shortest path from ``start`` to ``goal`` ``(R, 2)`` avoiding the open disc (``centre`` ``(R, 2)``,
    ``radius`` ``(R,)``).

    A segment that only touches the circle is not blocked. Raises :class:`ValueError` when a start or a goal
    lies inside the open disc (no collision-free path starts or ends there); points on the circle are allowed.
    """
    radius = torch.as_tensor(radius, dtype=start.dtype, device=start.device).expand(start.shape[:-1])
    cs, cg = start - centre, goal - centre  # (R, 2) centre -> start, centre -> goal
    d_s = torch.linalg.vector_norm(cs, dim=-1)
    d_g = torch.linalg.vector_norm(cg, dim=-1)
    inside = (d_s < radius) | (d_g < radius)
    if bool(inside.any()):
        idx = torch.nonzero(inside).flatten().tolist()[:5]
        raise ValueError(f"start or goal inside the obstacle disc for problem(s) {idx} (first five shown)")

    straight = torch.linalg.vector_norm(goal - start, dim=-1)
    blocked = segment_distance(start, goal, centre) < radius

    # Tangent lengths and the angles (at the centre) between the centre->point ray and the tangent point.
    r = radius
    tan_s = (d_s.square() - r.square()).clamp_min(0.0).sqrt()
    tan_g = (d_g.square() - r.square()).clamp_min(0.0).sqrt()
    alpha_s = torch.acos((r / d_s.clamp_min(torch.finfo(d_s.dtype).tiny)).clamp(-1.0, 1.0))
    alpha_g = torch.acos((r / d_g.clamp_min(torch.finfo(d_g.dtype).tiny)).clamp(-1.0, 1.0))
    cross = _cross(cs, cg)
    gamma = torch.atan2(cross.abs(), _dot(cs, cg))  # unsigned angle start-centre-goal, [0, pi]
    arc = (gamma - alpha_s - alpha_g).clamp_min(0.0)
    around = tan_s + tan_g + r * arc

    turn_blocked = torch.where(cross >= 0, 1.0, -1.0).to(start.dtype)  # the shorter way; exact tie -> +1
    turn = torch.where(blocked, turn_blocked, torch.zeros_like(turn_blocked))
    a_s = torch.atan2(cs[..., 1], cs[..., 0]) + turn_blocked * alpha_s
    a_g = torch.atan2(cg[..., 1], cg[..., 0]) - turn_blocked * alpha_g
    t_in = centre + r.unsqueeze(-1) * torch.stack([torch.cos(a_s), torch.sin(a_s)], dim=-1)
    t_out = centre + r.unsqueeze(-1) * torch.stack([torch.cos(a_g), torch.sin(a_g)], dim=-1)

    b2 = blocked.unsqueeze(-1)
    return CirclePath(
        length=torch.where(blocked, around, straight),
        blocked=blocked,
        tangent_in=torch.where(b2, t_in, start),
        tangent_out=torch.where(b2, t_out, goal),
        turn=turn,
    )


def shortest_path_length(
    start: torch.Tensor, goal: torch.Tensor, centre: torch.Tensor, radius: torch.Tensor
) -> torch.Tensor:
    """L_opt ``(R,)``: length of :func:`tangent_arc_tangent`'s path (docs/design.md §5), units."""
    return tangent_arc_tangent(start, goal, centre, radius).length
