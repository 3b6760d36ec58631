"""The scripted expert among obstacles of any shape: the desired heading in any state, and a closed-loop drive.

The expert of :mod:`neurofuzzy.world.expert`, with the tangent graph of discs replaced by the visibility graph
of every shape (:class:`~neurofuzzy.world.visibility_graph.VisibilityGraph`), all obstacles inflated by
``delta = body radius + margin``:

===================================  ===========================================================================
where the robot is                   theta_des (rad, world frame)
===================================  ===========================================================================
clearance >= delta, goal in sight    the direction of the goal, theta_att (so theta_rep = 0)
clearance >= delta, goal hidden      the direction of the first segment of the shortest path (theta_att where
                                     there is none)
clearance < delta (recovery)         from the nearest surface point q, the outward normal n turned towards the
                                     way round by ``min(pi/2 - beta, angle(n, u))``, beta =
                                     ``min(recovery_gain * (delta - clearance), pi/2)``
===================================  ===========================================================================

In recovery, u is the first leg planned from q + delta n (the robot lifted back onto the inflated boundary) and
the way round is the side of n that u lies on; where that point has no plan either, the side of n the robot's
heading lies on. At the boundary (depth 0) the recovery heading is u, so theta_des is continuous there; deep
inside it points straight out. This is the disc expert's recovery (the circle's tangent turned outwards by
beta), except that it never turns less outwards than the plan itself.

The plan is built once per world and goal (:meth:`ShapeExpert.plan`) and queried per robot with ``rows``, so
aggregation can label any visited state; :func:`expert_heading` is the same as one function of
``(x, y, theta, goal, world)`` with the plan cached. :func:`drive` runs the expert closed-loop (eq. 1, the
step's chord swept against every wall, edge and disc) for the suite generator's solvability check.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import torch

from neurofuzzy.world.expert import DEFAULT_MARGIN, DEFAULT_RECOVERY_GAIN
from neurofuzzy.world.navigation import (
    DEFAULT_CONFIG,
    RobotConfig,
    attraction_angle,
    steer,
    theta_rep_for_heading,
    wrap_angle,
)
from neurofuzzy.world.shape_geometry import ShapeWorld, inside_polygons, nearest_surface, segment_clearance
from neurofuzzy.world.simulator import integrate
from neurofuzzy.world.visibility_graph import VisibilityGraph


@dataclass(frozen=True)
class ShapeExpert:
    """The scripted expert among any shapes; every method is batched over ``(S,)`` tensors.

    Args:
        config: the robot (steering gain and limit; ``robot_radius`` is the body radius unless given).
        margin: clearance (units) kept from every surface on top of the body radius.
        recovery_gain: rad per unit of depth inside the inflated obstacles by which the heading turns outwards.
        body_radius: units, the radius of the disc that covers the body around the reference point (default
            ``config.robot_radius``; for a rectangle, e.g. the half diagonal when it is centred there).
    """

    config: RobotConfig = DEFAULT_CONFIG
    margin: float = DEFAULT_MARGIN
    recovery_gain: float = DEFAULT_RECOVERY_GAIN
    body_radius: float | None = None

    @property
    def inflation(self) -> float:
        """delta, units: the clearance the plan keeps from every surface."""
        body = self.config.robot_radius if self.body_radius is None else self.body_radius
        return body + self.margin

    def plan(self, goal: torch.Tensor, world: ShapeWorld) -> VisibilityGraph:
        """The plan of R worlds: goal ``(R, 2)``, their obstacles; query it with :meth:`heading`."""
        return VisibilityGraph(goal, world, self.inflation)

    def heading(
        self, x: torch.Tensor, y: torch.Tensor, theta: torch.Tensor, graph: VisibilityGraph,
        rows: torch.Tensor | None = None,
    ) -> torch.Tensor:  # fmt: skip
        """theta_des ``(S,)``, rad, at poses ``(x, y, theta)`` ``(S,)`` in the worlds ``rows`` ``(S,)`` of
        ``graph`` (default: pose r in world r). ``theta`` only picks the side where nothing else does."""
        rows_ = torch.arange(x.shape[0], device=x.device) if rows is None else rows
        p = torch.stack([x, y], dim=-1)
        goal, delta = graph.goal[rows_], graph.delta[rows_]
        near = nearest_surface(p, graph.world.select(rows_))
        band = near.clearance < delta
        theta_att = attraction_angle(x, y, goal[:, 0], goal[:, 1])
        ahead = theta_att.clone()
        free = (~band).nonzero().flatten()
        if free.numel():
            pl = graph.plan(p[free], rows_[free])
            ahead[free] = torch.where(pl.direct | torch.isinf(pl.length), theta_att[free], pl.direction)
        deep = band.nonzero().flatten()
        if not deep.numel():
            return wrap_angle(ahead)
        pd, qd, rd = p[deep], near.point[deep], rows_[deep]
        away = pd - qd
        dist = torch.linalg.vector_norm(away, dim=-1, keepdim=True)
        n = torch.where(near.inside[deep, None], -away, away) / dist.clamp_min(torch.finfo(p.dtype).tiny)
        lifted = qd + n * (delta[deep, None] * (1 + 1e-6) + 1e-6)
        out = graph.plan(lifted, rd)
        to_goal = goal[deep] - lifted
        u_ang = torch.where(out.direct, torch.atan2(to_goal[:, 1], to_goal[:, 0]), out.direction)
        u = torch.stack([torch.cos(u_ang), torch.sin(u_ang)], dim=-1)
        known = torch.isfinite(out.length)
        h = torch.stack([torch.cos(theta[deep]), torch.sin(theta[deep])], dim=-1)
        side = torch.where(known[:, None], u, h)
        cross = n[:, 0] * side[:, 1] - n[:, 1] * side[:, 0]
        turn = torch.where(cross >= 0, 1.0, -1.0).to(p.dtype)
        outward = torch.where(known, torch.acos((n * u).sum(-1).clamp(-1.0, 1.0)), torch.full_like(turn, math.pi / 2))
        depth = delta[deep] - near.clearance[deep]
        beta = (self.recovery_gain * depth).clamp(0.0, math.pi / 2)
        recovery = torch.atan2(n[:, 1], n[:, 0]) + turn * torch.minimum(math.pi / 2 - beta, outward)
        ahead[deep] = recovery
        return wrap_angle(ahead)

    def label(
        self, x: torch.Tensor, y: torch.Tensor, theta: torch.Tensor, graph: VisibilityGraph,
        rows: torch.Tensor | None = None,
    ) -> torch.Tensor:  # fmt: skip
        """The expert's theta_rep ``(S,)`` (deg, positive = clockwise): ``degrees(wrap(theta_att - theta_des))``."""
        rows_ = torch.arange(x.shape[0], device=x.device) if rows is None else rows
        goal = graph.goal[rows_]
        return theta_rep_for_heading(
            attraction_angle(x, y, goal[:, 0], goal[:, 1]), self.heading(x, y, theta, graph, rows_)
        )


#: The plan of the last world set :func:`expert_heading` was asked about (key, graph, tensors kept alive).
_PLANS: dict[str, tuple] = {}


def _fingerprint(t: torch.Tensor) -> tuple:
    flat = t.detach().reshape(-1).to(torch.float64)
    w = torch.arange(1, flat.numel() + 1, dtype=torch.float64, device=flat.device)
    return tuple(t.shape), float(flat.sum()), float((flat * w).sum())


def expert_heading(
    x: torch.Tensor, y: torch.Tensor, theta: torch.Tensor, goal: torch.Tensor, world: ShapeWorld,
    expert: ShapeExpert | None = None,
) -> torch.Tensor:  # fmt: skip
    """theta_des ``(R,)``, rad, of robot r at ``(x, y, theta)`` ``(R,)`` in world r (goal ``(R, 2)``), the plan
    built once for the same goals and world tensors and reused (what the batched expert calls every step)."""
    ex = expert if expert is not None else ShapeExpert()
    # Same shapes and contents (two weighted sums per tensor) -> same plan, even when the caller rebuilds the
    # world's tensors every step.
    key = (ex, *(_fingerprint(t) for t in (goal, world.segments, world.discs)))
    hit = _PLANS.get("last")
    if hit is None or hit[0] != key:
        hit = (key, ex.plan(goal, world), (goal, world))
        _PLANS["last"] = hit
    return ex.heading(x, y, theta, hit[1])


class Drive(NamedTuple):
    """The outcome of :func:`drive`, each ``(R,)``."""

    goal: torch.Tensor  # bool: reached the goal tolerance
    collision: torch.Tensor  # bool: the step's chord came closer than the body radius to a surface
    steps: torch.Tensor  # int64 steps taken
    path_length: torch.Tensor  # units driven
    min_clearance: torch.Tensor  # units: the smallest clearance of a chord minus the body radius


def drive(
    expert: ShapeExpert, start: torch.Tensor, goal: torch.Tensor, world: ShapeWorld,
    graph: VisibilityGraph | None = None, record: bool = False,
) -> tuple[Drive, torch.Tensor | None]:  # fmt: skip
    """Drive R robots from ``start`` ``(R, 3)`` ``[x, y, theta]`` to ``goal`` ``(R, 2)`` in world r with the
    expert steering (eq. 1 with ``expert.config``; each step's chord is swept against every surface, and a
    point inside a polygon collides). Returns the outcome and, with ``record``, the poses ``(T+1, R, 3)``."""
    cfg = expert.config
    body = cfg.robot_radius if expert.body_radius is None else expert.body_radius
    graph = graph if graph is not None else expert.plan(goal, world)
    x, y, th = start.unbind(-1)
    R = x.shape[0]
    running = torch.ones(R, dtype=torch.bool, device=x.device)
    reached = torch.linalg.vector_norm(start[:, :2] - goal, dim=-1) <= cfg.goal_tolerance
    running &= ~reached
    hit = torch.zeros_like(running)
    steps = torch.zeros(R, dtype=torch.int64, device=x.device)
    clear = torch.full_like(x, torch.inf)
    poses = [start.clone()] if record else None
    for _ in range(cfg.max_steps):
        idx = running.nonzero().flatten()
        if not idx.numel():
            break
        phi = steer(expert.heading(x[idx], y[idx], th[idx], graph, idx), th[idx], cfg)
        nx_, ny, nth = integrate(x[idx], y[idx], th[idx], phi, cfg)
        w = world.select(idx)
        a, b = torch.stack([x[idx], y[idx]], -1), torch.stack([nx_, ny], -1)
        c = segment_clearance(a[:, None], b[:, None], w)[:, 0] - body
        c = torch.where(inside_polygons(b, w), torch.full_like(c, -1.0), c)
        clear[idx] = torch.minimum(clear[idx], c)
        x, y, th = x.index_put((idx,), nx_), y.index_put((idx,), ny), th.index_put((idx,), nth)
        steps[idx] += 1
        crash = c < 0
        arrive = ~crash & (torch.linalg.vector_norm(b - goal[idx], dim=-1) <= cfg.goal_tolerance)
        hit[idx] |= crash
        reached[idx] |= arrive
        running[idx] = ~(crash | arrive)
        if record:
            poses.append(torch.stack([x, y, th], -1))
    length = steps.to(x.dtype) * cfg.speed * cfg.dt
    out = Drive(reached, hit, steps, length, clear)
    return out, (torch.stack(poses) if record else None)
