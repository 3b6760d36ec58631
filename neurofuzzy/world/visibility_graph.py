"""Shortest paths among obstacles of any shape inflated by a clearance: the visibility graph with arcs.

Inflating an obstacle by delta (the Minkowski sum with a disc of radius delta: the robot's body radius and the
expert's margin) turns a polygon's or a wall's boundary into its edges shifted out by delta, joined by arcs of
radius delta around its vertices, and a disc of radius r into one of radius r + delta. Every straight piece of
such a boundary is a common tangent of the circles at its ends, so a shortest path among the inflated obstacles
is made of tangent segments between **circles** — radius delta around every vertex of a polygon or a wall,
r + delta around every disc — and arcs along them: the tangent graph of :mod:`neurofuzzy.world.tangent_graph`
(whose segment formula this module reuses), with a circle at every corner (Liu and Arimoto 1992; LaValle,
*Planning Algorithms* §6.2.4, for delta = 0).

A tangent segment is usable when it keeps at least delta from every wall, edge and disc (:data:`TOL` of
touching allowed) and does not run inside a polygon; an arc when its points do. Each circle's blocked arcs
(where another obstacle's inflation covers it) are found on :data:`ARC_SAMPLES` points round it and their ends
refined by bisection to 3e-7 rad; each end becomes a node, so that between two neighbouring nodes a circle is
wholly free or wholly blocked. Graph nodes are the tangent points (a circle, a lane — counter-clockwise or
clockwise round it — and an angle); edges are the usable segments and the free arcs from each node to the next
one in its lane. networkx's Dijkstra gives every node's distance to the goal. A query from any point in free
space then tries the straight line to the goal and the 2C tangents to the circles, each followed round its
circle to the next node: all tensors, batched over query points and worlds (device and dtype follow the
inputs; the graph is built once per world on the CPU).

Exact up to those tolerances: a blocked sliver narrower than a sample spacing (2 pi / 360 rad) is missed, so the
path may cut into an inflated obstacle by at most ``rho (1 - cos(pi / 360))`` < 4e-5 rho. Checked against
:class:`~neurofuzzy.world.tangent_graph.TangentGraph` on discs and against a visibility graph on shapely's
densely sampled inflated boundaries on polygon worlds (tests/test_visibility_graph.py).

The inflation of each world is capped just below the goal's clearance (as the disc expert caps every radius at
the goal), and never below :data:`MIN_INFLATION`, so that delta = 0 (the point robot's ``L_opt``) needs no second
code path: corners become circles of radius 1e-4, lengthening a path by at most ``pi * 1e-4`` per corner.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import networkx as nx
import numpy as np
import torch

from neurofuzzy.world.shape_geometry import (
    ShapeWorld,
    inside_polygons,
    nearest_surface,
    point_clearance,
    segment_clearance,
)
from neurofuzzy.world.tangent_graph import tangent_segment

#: Units: a segment or arc this much closer than delta to an obstacle still counts as touching it.
TOL = 1e-6
#: Units: the smallest inflation (corners of the point robot's world become circles of this radius).
MIN_INFLATION = 1e-4
#: Points per circle for finding its blocked arcs.
ARC_SAMPLES = 360
#: Rad: a node this little behind an arrival still counts as ahead of it.
EPS_ANGLE = 1e-9
#: Largest number of (query, circle, lane, obstacle) elements evaluated at once.
CHUNK = 1 << 21
TWO_PI = 2 * math.pi


class ShapePlan(NamedTuple):
    """The best first leg from S query points, each ``(S,)``.

    ==============  =====  ===========================================================================
    field           unit   meaning
    ==============  =====  ===========================================================================
    ``length``      units  length of the shortest path to the goal (+inf when there is none)
    ``direction``   rad    direction of its first segment (world frame); towards the goal when direct
    ``direct``      --     bool: the straight segment to the goal keeps the clearance
    ==============  =====  ===========================================================================
    """

    length: torch.Tensor
    direction: torch.Tensor
    direct: torch.Tensor


def _circles(world: ShapeWorld, delta: float) -> torch.Tensor:
    """``(C, 3)`` ``[x, y, radius]`` of one world (``world`` with R = 1): its discs, then its distinct vertices."""
    d = world.discs[0][world.disc_mask[0]]
    discs = torch.cat([d[:, :2], d[:, 2:] + delta], dim=-1)
    seg = world.segments[0][world.segment_mask[0]]
    ends = seg.reshape(-1, 2)
    if ends.shape[0]:
        ends = torch.unique(torch.round(ends * 1e9) / 1e9, dim=0)
    verts = torch.cat([ends, torch.full_like(ends[:, :1], delta)], dim=-1)
    return torch.cat([discs, verts], dim=0)


def _free(a: torch.Tensor, b: torch.Tensor, world: ShapeWorld, delta: float) -> torch.Tensor:
    """Segments ``a-b`` ``(1, N, 2)`` of a one-world ``world`` keep ``delta`` and stay out of its polygons."""
    out = []
    per = max(1, CHUNK // max(1, world.segments.shape[1] + world.discs.shape[1]))
    for i in range(0, a.shape[1], per):
        aa = a[:, i : i + per]
        bb = aa if a is b else b[:, i : i + per]
        near = point_clearance(aa, world) if aa is bb else segment_clearance(aa, bb, world)
        ok = near >= delta - TOL
        out.append(ok & ~inside_polygons((aa + bb) / 2, world))
    return torch.cat(out, dim=1) if out else torch.zeros(a.shape[:2], dtype=torch.bool, device=a.device)


def _on_circle(circles: torch.Tensor, idx: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    c = circles[idx]
    return c[:, :2] + c[:, 2:] * torch.stack([torch.cos(angle), torch.sin(angle)], dim=-1)


def _blocked_ends(circles: torch.Tensor, world: ShapeWorld, delta: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Where each circle's free part begins or ends: ``(circle (T,), angle (T,))``."""
    C = circles.shape[0]
    step = TWO_PI / ARC_SAMPLES
    ang = torch.arange(ARC_SAMPLES, dtype=circles.dtype, device=circles.device) * step
    idx = torch.arange(C, device=circles.device).repeat_interleave(ARC_SAMPLES)
    a_all = ang.repeat(C)
    p = _on_circle(circles, idx, a_all)[None]
    free = _free(p, p, world, delta)[0].reshape(C, ARC_SAMPLES)
    change = free != free.roll(-1, dims=1)  # between sample m and m + 1
    ci, mi = change.nonzero(as_tuple=True)
    lo, hi = mi.to(circles.dtype) * step, (mi + 1).to(circles.dtype) * step
    lo_free = free[ci, mi]
    for _ in range(16):  # bisection: lo keeps the state of sample m
        mid = (lo + hi) / 2
        q = _on_circle(circles, ci, mid)[None]
        same = _free(q, q, world, delta)[0] == lo_free
        lo, hi = torch.where(same, mid, lo), torch.where(same, hi, mid)
    # The node sits on the free side of the boundary.
    return ci, torch.remainder(torch.where(lo_free, lo, hi), TWO_PI)


class _Nodes(NamedTuple):
    """One world's graph nodes as the path tracer reads them (numpy, float64): node n lies on circle
    ``circle[n]`` (lane ``lane[n]``: 0 counter-clockwise, 1 clockwise) at ``angle[n]`` rad; ``successor[n]`` is
    the next node of its shortest path (the goal node's index, N, for the last leg; -1: no path); ``slot``
    ``(C, 2, P)`` the node of each table slot (-1: padding)."""

    circle: np.ndarray
    lane: np.ndarray
    angle: np.ndarray
    successor: np.ndarray
    slot: np.ndarray
    circles: np.ndarray
    goal: np.ndarray


def _build_one(goal: torch.Tensor, world: ShapeWorld, delta: float) -> tuple:
    """The graph of one world (R = 1, float64 CPU): ``circles (C, 3)`` and per circle and lane the nodes'
    ``angle, value, free_into`` ``(C, 2, P)`` with ``valid (C, 2, P)``, and the :class:`_Nodes` the path
    tracer follows."""
    circles = _circles(world, delta)
    C = circles.shape[0]
    dt, dev = circles.dtype, circles.device
    lanes = torch.tensor([1.0, -1.0], dtype=dt, device=dev)
    cen, rad = circles[:, :2], circles[:, 2]
    # Ordered pairs (i, li) -> (j, lj): (C, 2, C, 2); then every (i, li) -> the goal.
    start, end, length, _, exists = tangent_segment(
        cen[:, None, None, None], rad[:, None, None, None], lanes[None, :, None, None],
        cen[None, None, :, None], rad[None, None, :, None], lanes[None, None, None, :],
    )  # fmt: skip
    not_self = ~torch.eye(C, dtype=torch.bool, device=dev)[:, None, :, None]
    ok_pair = exists & not_self
    g = goal.reshape(1, 1, 2)
    z = torch.zeros((), dtype=dt, device=dev)
    g_start, g_end, g_len, _, g_exists = tangent_segment(cen[:, None], rad[:, None], lanes[None, :], g, z, z)
    a = torch.cat([start.reshape(-1, 2), g_start.reshape(-1, 2)])[None]
    b = torch.cat([end.reshape(-1, 2), g_end.reshape(-1, 2)])[None]
    ok = torch.cat([ok_pair.reshape(-1), g_exists.reshape(-1)])
    ok[ok.clone()] = _free(a[:, ok], b[:, ok], world, delta)[0]
    lens = torch.cat([length.reshape(-1), g_len.reshape(-1)])
    n_pair = 4 * C * C
    k = ok.nonzero().flatten()
    pair = k[k < n_pair]
    to_goal = k[k >= n_pair] - n_pair
    i, li = pair // (2 * C * 2), (pair // (C * 2)) % 2
    j, lj = (pair // 2) % C, pair % 2
    gi, gli = to_goal // 2, to_goal % 2

    def angle_at(points: torch.Tensor, circle: torch.Tensor) -> torch.Tensor:
        rel = points - cen[circle]
        return torch.remainder(torch.atan2(rel[:, 1], rel[:, 0]), TWO_PI)

    t_c, t_a = _blocked_ends(circles, world, delta)
    # Nodes: departures of pair segments, arrivals, departures to the goal, boundary ends (both lanes), goal.
    nc = torch.cat([i, j, gi, t_c, t_c])
    nl = torch.cat([li, lj, gli, torch.zeros_like(t_c), torch.ones_like(t_c)])
    na = torch.cat([angle_at(a[0, pair], i), angle_at(b[0, pair], j), angle_at(a[0, n_pair + to_goal], gi), t_a, t_a])
    n_p = len(pair)
    goal_node = len(nc)
    edges: list[tuple[int, int, float]] = []
    pl, gl = lens[pair].tolist(), lens[n_pair + to_goal].tolist()
    edges += [(n_p + e, e, w) for e, w in enumerate(pl)]  # reversed: arrival -> departure
    edges += [(goal_node, 2 * n_p + e, w) for e, w in enumerate(gl)]
    # Arcs: within each (circle, lane), sorted by angle; ccw goes to the next, cw to the previous.
    group = (nc * 2 + nl).cpu().numpy()
    order = np.lexsort((na.cpu().numpy(), group))
    grp = group[order]
    first = np.r_[True, grp[1:] != grp[:-1]]
    starts = np.maximum.accumulate(np.where(first, np.arange(len(grp)), 0))
    last = np.r_[grp[1:] != grp[:-1], True]
    ends = np.minimum.accumulate(np.where(last, np.arange(len(grp)), len(grp))[::-1])[::-1]
    pos = np.arange(len(grp))
    nxt = np.where(pos == ends, starts, pos + 1)
    prv = np.where(pos == starts, ends, pos - 1)
    ccw = nl.cpu().numpy()[order] == 0
    succ = order[np.where(ccw, nxt, prv)]  # node -> the next node in its lane
    src = torch.as_tensor(order, device=dev)
    dst = torch.as_tensor(succ, device=dev)
    s = torch.where(nl[src] == 0, 1.0, -1.0).to(dt)
    delta_ang = torch.remainder(s * (na[dst] - na[src]), TWO_PI)
    delta_ang = torch.where(src == dst, torch.full_like(delta_ang, TWO_PI), delta_ang)
    mid = _on_circle(circles, nc[src], na[src] + s * delta_ang / 2)[None]
    arc_free = _free(mid, mid, world, delta)[0]
    w_arc = (rad[nc[src]] * delta_ang).tolist()
    for u, v, w, f in zip(src.tolist(), dst.tolist(), w_arc, arc_free.tolist(), strict=True):
        if f and u != v:
            edges.append((v, u, w))
    graph = nx.DiGraph()
    graph.add_nodes_from(range(goal_node + 1))
    graph.add_weighted_edges_from(edges)
    # The same Dijkstra as single_source_dijkstra_path_length (the same sums), keeping each node's successor.
    nearer, dist = nx.dijkstra_predecessor_and_distance(graph, goal_node)
    value = torch.tensor([dist.get(n, math.inf) for n in range(goal_node)], dtype=dt, device=dev)
    # free_into[v]: the arc from v's predecessor to v is free (the arc an arrival before v runs along).
    free_into = torch.zeros(goal_node, dtype=torch.bool, device=dev)
    free_into[dst] = arc_free
    # Tables (C, 2, P).
    counts = torch.bincount(nc * 2 + nl, minlength=2 * C) if goal_node else torch.zeros(2 * C, dtype=torch.long)
    P = max(1, int(counts.max())) if goal_node else 1
    slot = torch.as_tensor(pos - starts, device=dev)
    srt = torch.as_tensor(order, device=dev)
    angle_t = torch.zeros(2 * C, P, dtype=dt, device=dev)
    value_t = torch.full((2 * C, P), math.inf, dtype=dt, device=dev)
    free_t = torch.zeros(2 * C, P, dtype=torch.bool, device=dev)
    valid_t = torch.zeros(2 * C, P, dtype=torch.bool, device=dev)
    gidx = torch.as_tensor(grp, device=dev)
    angle_t[gidx, slot] = na[srt]
    value_t[gidx, slot] = value[srt]
    free_t[gidx, slot] = free_into[srt]
    valid_t[gidx, slot] = True
    node_t = torch.full((2 * C, P), -1, dtype=torch.long, device=dev)
    node_t[gidx, slot] = srt
    shape = (C, 2, P)
    nodes = _Nodes(nc.cpu().numpy(), nl.cpu().numpy(), na.cpu().numpy(),
                   np.array([nearer[n][0] if nearer.get(n) else -1 for n in range(goal_node)], dtype=np.int64),
                   node_t.reshape(shape).cpu().numpy(), circles.cpu().numpy(), goal.cpu().numpy())  # fmt: skip
    return (circles, angle_t.reshape(shape), value_t.reshape(shape), free_t.reshape(shape), valid_t.reshape(shape),
            nodes)  # fmt: skip


def _pad(tensors: list[torch.Tensor], dims: tuple[int, ...], fill: float | bool) -> torch.Tensor:
    size = [max(t.shape[d] for t in tensors) for d in range(tensors[0].dim())]
    out = torch.full((len(tensors), *size), fill, dtype=tensors[0].dtype)
    for r, t in enumerate(tensors):
        out[(r, *(slice(0, n) for n in t.shape))] = t
    return out


class VisibilityGraph:
    """Shortest paths to one goal per world among its inflated obstacles, for R worlds.

    Args:
        goal: ``(R, 2)`` the targets (units).
        world: the R worlds' obstacles.
        inflation: delta (units), one for all or ``(R,)``: the clearance kept from every surface (body
            radius, plus the expert's margin); capped per world just below the goal's clearance and raised
            to :data:`MIN_INFLATION`. The capped value is :attr:`delta` ``(R,)``.
    """

    def __init__(self, goal: torch.Tensor, world: ShapeWorld, inflation: float | torch.Tensor) -> None:
        R = goal.shape[0]
        dev, dt = goal.device, goal.dtype
        infl = torch.as_tensor(inflation, dtype=torch.float64).expand(R)
        cpu = ShapeWorld(*(t.detach().to("cpu", torch.float64) if t.is_floating_point() else t.cpu() for t in world))
        goal64 = goal.detach().to("cpu", torch.float64)
        g_clear = nearest_surface(goal64, cpu).clearance
        delta = torch.clamp(torch.minimum(infl, g_clear * (1 - 1e-6)), min=MIN_INFLATION)
        parts = [_build_one(goal64[r], cpu.select(torch.tensor([r])), float(delta[r])) for r in range(R)]
        circles, angle, value, free, valid, self.nodes = (list(p) for p in zip(*parts, strict=True))
        self.circle_mask = _pad([torch.ones(c.shape[0], dtype=torch.bool) for c in circles], (0,), False).to(dev)
        self.circles = _pad(circles, (0,), 0.0).to(dev, dt)  # (R, C, 3)
        self.angle = _pad(angle, (0, 2), 0.0).to(dev, dt)  # (R, C, 2, P)
        self.value = _pad(value, (0, 2), math.inf).to(dev, dt)
        self.free_into = _pad(free, (0, 2), False).to(dev)
        self.valid = _pad(valid, (0, 2), False).to(dev)
        self.goal = goal
        self.world = ShapeWorld(*(t.to(dev, dt) if t.is_floating_point() else t.to(dev) for t in world))
        self.delta = delta.to(dev, dt)

    def plan(self, point: torch.Tensor, rows: torch.Tensor | None = None) -> ShapePlan:
        """The shortest path from each of S points ``(S, 2)`` (in free space: at least ``delta`` from every
        surface) to its goal; ``rows`` ``(S,)`` int64 says which world each point is in (default: point r
        is in world r)."""
        rows_ = torch.arange(point.shape[0], device=point.device) if rows is None else rows
        C = self.circles.shape[1]
        k = self.world.segments.shape[1] + self.world.discs.shape[1]
        per = max(1, CHUNK // (2 * C * k + 1))
        parts = [self._plan(point[i : i + per], rows_[i : i + per]) for i in range(0, point.shape[0], per)]
        return ShapePlan(*(torch.cat(f) for f in zip(*parts, strict=True)))

    def paths(self, point: torch.Tensor, rows: torch.Tensor | None = None, spacing: float = 0.25) -> list:
        """The shortest path itself from each of S points ``(S, 2)`` (in free space) to its goal, as ``(M, 2)``
        float64 numpy points no more than ``spacing`` units apart along it (the point first, the goal last;
        arcs round the inflated corners sampled too), or None where there is no path. ``rows`` as in
        :meth:`plan`. The legs are :meth:`plan`'s; after the first the path follows each node's successor of
        the Dijkstra tree."""
        rows_ = torch.arange(point.shape[0], device=point.device) if rows is None else rows
        out: list = []
        C = self.circles.shape[1]
        k = self.world.segments.shape[1] + self.world.discs.shape[1]
        per = max(1, CHUNK // (2 * C * k + 1))
        for i in range(0, point.shape[0], per):
            p, r = point[i : i + per], rows_[i : i + per]
            plan, best, nxt, end = self._plan(p, r, detail=True)
            cols = (plan.length, plan.direct, best, nxt, end)
            host = [t.detach().to("cpu", torch.float64 if t.is_floating_point() else t.dtype).numpy() for t in cols]
            pts = p.detach().to("cpu", torch.float64).numpy()
            for j, (length, direct, b, nx_, e) in enumerate(zip(*host, strict=True)):
                nodes = self.nodes[int(r[j])]
                if not np.isfinite(length):
                    out.append(None)
                elif direct:
                    out.append(_sampled([("line", pts[j], nodes.goal)], spacing))
                else:
                    out.append(_trace(nodes, pts[j], int(b), int(nx_), e, spacing))
        return out

    def _plan(self, p: torch.Tensor, rows: torch.Tensor, detail: bool = False) -> ShapePlan | tuple:
        world = self.world.select(rows)
        circ, cmask, delta, goal = self.circles[rows], self.circle_mask[rows], self.delta[rows], self.goal[rows]
        lanes = torch.tensor([1.0, -1.0], dtype=p.dtype, device=p.device)
        zero = torch.zeros_like(p[:, 0])
        start, end, length, direction, exists = tangent_segment(
            p[:, None, None], zero[:, None, None], zero[:, None, None], circ[:, :, None, :2], circ[:, :, None, 2],
            lanes,
        )  # fmt: skip
        S, C = p.shape[0], circ.shape[1]
        clear = segment_clearance(start.reshape(S, -1, 2), end.reshape(S, -1, 2), world).reshape(S, C, 2)
        ok = exists & cmask[:, :, None] & (clear >= delta[:, None, None] - TOL)
        rel = end - circ[:, :, None, :2]
        phi = torch.atan2(rel[..., 1], rel[..., 0])  # (S, C, 2)
        ang, val = self.angle[rows], self.value[rows]  # (S, C, 2, P)
        s = lanes[None, None, :, None]
        ahead = torch.remainder(s * (ang - phi.unsqueeze(-1)) + EPS_ANGLE, TWO_PI) - EPS_ANGLE
        ahead = torch.where(self.valid[rows], ahead.clamp_min(0.0), torch.full_like(ahead, torch.inf))
        gap, nxt = ahead.min(-1)  # (S, C, 2)
        on = circ[:, :, None, 2] * gap + val.gather(-1, nxt.unsqueeze(-1)).squeeze(-1)
        on = torch.where(self.free_into[rows].gather(-1, nxt.unsqueeze(-1)).squeeze(-1), on, torch.inf)
        total = torch.where(ok, length + on, torch.full_like(length, torch.inf)).reshape(S, 2 * C)
        best, idx = total.min(-1) if C else (torch.full_like(p[:, 0], torch.inf), torch.zeros_like(rows))
        direct = segment_clearance(p[:, None], goal[:, None], world)[:, 0] >= delta - TOL
        to_goal = goal - p
        straight = torch.linalg.vector_norm(to_goal, dim=-1)
        first = direction.reshape(S, 2 * C).gather(1, idx[:, None]).squeeze(1) if C else zero
        plan = ShapePlan(
            length=torch.where(direct, straight, best),
            direction=torch.where(direct, torch.atan2(to_goal[:, 1], to_goal[:, 0]), first),
            direct=direct,
        )
        if not detail:
            return plan
        # The best leg's circle and lane (idx = 2 circle + lane), the table slot it reaches, its tangent point.
        slot = nxt.reshape(S, 2 * C).gather(1, idx[:, None]).squeeze(1) if C else torch.zeros_like(rows)
        point = end.reshape(S, 2 * C, 2)[torch.arange(S, device=p.device), idx] if C else p
        return plan, idx, slot, point


def shortest_path_lengths(
    start: torch.Tensor, goal: torch.Tensor, world: ShapeWorld, inflation: float | torch.Tensor = 0.0
) -> torch.Tensor:
    """L_opt ``(R,)``, units: the shortest path from ``start`` to ``goal`` ``(R, 2)`` keeping ``inflation``
    (the body radius; capped per world just below the start's and the goal's clearance) from every obstacle.
    Raises :class:`ValueError` when a start or a goal lies inside an obstacle; +inf where none exists."""
    for name, q in (("start", start), ("goal", goal)):
        near = nearest_surface(q, world)
        if bool((near.clearance < 0).any()):
            idx = torch.nonzero(near.clearance < 0).flatten().tolist()[:5]
            raise ValueError(f"{name} inside an obstacle for world(s) {idx} (first five shown)")
    s_clear = nearest_surface(start, world).clearance
    infl = torch.minimum(torch.as_tensor(inflation, dtype=start.dtype, device=start.device).expand_as(s_clear),
                         s_clear * (1 - 1e-6))  # fmt: skip
    return VisibilityGraph(goal, world, infl).plan(start).length


def _sampled(pieces: list, spacing: float) -> np.ndarray:
    """Points along ``pieces`` — ``("line", a, b)`` or ``("arc", centre, radius, angle0, sweep)`` (rad, signed)
    — at most ``spacing`` apart, each piece's start included and the last piece's end appended: ``(M, 2)``."""
    out = []
    for piece in pieces:
        if piece[0] == "line":
            a, b = piece[1], piece[2]
            n = max(1, math.ceil(float(np.linalg.norm(b - a)) / spacing))
            t = np.arange(n)[:, None] / n
            out.append(a + t * (b - a))
            last = b
        else:
            c, rad, a0, sweep = piece[1:]
            n = max(1, math.ceil(abs(sweep) * rad / spacing))
            ang = a0 + sweep * np.arange(n + 1) / n
            pts = c + rad * np.stack([np.cos(ang), np.sin(ang)], axis=-1)
            out.append(pts[:-1])
            last = pts[-1]
    out.append(np.asarray(last)[None])
    return np.concatenate(out)


def _trace(nodes: _Nodes, p: np.ndarray, best: int, slot: int, tangent: np.ndarray, spacing: float) -> np.ndarray:
    """The path from ``p``: its first leg to ``tangent`` on circle ``best // 2`` (lane ``best % 2``), the arc
    to the node at table ``slot``, then each node's successor to the goal (:func:`_sampled`)."""
    goal_node = len(nodes.circle)
    circle, lane = best // 2, best % 2

    def point(n: int) -> np.ndarray:
        c = nodes.circles[nodes.circle[n]]
        return c[:2] + c[2] * np.array([math.cos(nodes.angle[n]), math.sin(nodes.angle[n])])

    def arc(circle: int, lane: int, a0: float, a1: float) -> tuple:
        s = 1.0 if lane == 0 else -1.0
        c = nodes.circles[circle]
        ahead = max(0.0, (s * (a1 - a0) + EPS_ANGLE) % TWO_PI - EPS_ANGLE)  # as the query measures it
        return ("arc", c[:2], float(c[2]), a0, s * ahead)

    c = nodes.circles[circle]
    phi = math.atan2(tangent[1] - c[1], tangent[0] - c[0])
    node = int(nodes.slot[circle, lane, slot])
    pieces: list = [("line", p, tangent), arc(circle, lane, phi, float(nodes.angle[node]))]
    for _ in range(goal_node + 1):  # a successor chain visits every node at most once
        nxt = int(nodes.successor[node])
        if nxt == goal_node:
            pieces.append(("line", point(node), nodes.goal))
            break
        if nxt < 0:  # no longer on a path (cannot happen below a finite value; kept for safety)
            break
        if nodes.circle[nxt] == nodes.circle[node] and nodes.lane[nxt] == nodes.lane[node]:
            pieces.append(arc(int(nodes.circle[node]), int(nodes.lane[node]), float(nodes.angle[node]),
                              float(nodes.angle[nxt])))  # fmt: skip
        else:
            pieces.append(("line", point(node), point(nxt)))
        node = nxt
    return _sampled(pieces, spacing)
