"""Obstacles of any shape as batched primitives, and the distances the planner and the expert need.

A :class:`ShapeWorld` holds R worlds, each its own obstacles, as padded tensors (the layout of issue 20's
obstacle interface, so an adapter from it is a renaming):

===================  ===============  ============================================================================
field                shape            meaning (units, world frame REP 103)
===================  ===============  ============================================================================
``discs``            ``(R, Kd, 3)``   ``[x, y, r]``, padding ``[0, 0, 0]``
``disc_mask``        ``(R, Kd)``      bool, True for a real disc
``segments``         ``(R, Ks, 4)``   ``[x0, y0, x1, y1]``: a wall piece or a polygon edge, padding zeros
``segment_mask``     ``(R, Ks)``      bool, True for a real segment
``polygon``          ``(R, Ks)``      int64: which polygon of its world the edge bounds (from 0; its rings
                                      together, holes included), -1 for a wall (no inside)
===================  ===============  ============================================================================

:func:`world_from_shapes` builds one from shapely geometries (``Point`` + radius for a disc, ``Polygon``,
``MultiPolygon``, ``LineString``, ``MultiLineString``, ``LinearRing``, collections of them). Everything here is
a tensor function (device and dtype follow the inputs); shapely only reads the shapes.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import NamedTuple

import torch


class ShapeWorld(NamedTuple):
    """R worlds of discs, walls and polygons (see the module table for shapes and units)."""

    discs: torch.Tensor
    disc_mask: torch.Tensor
    segments: torch.Tensor
    segment_mask: torch.Tensor
    polygon: torch.Tensor

    def select(self, rows: torch.Tensor) -> ShapeWorld:
        """The worlds ``rows`` ``(S,)`` int64, in that order (one per query point)."""
        return ShapeWorld(*(t[rows] for t in self))

    @property
    def n_polygons(self) -> int:
        """The largest number of polygons in any world (0 without polygons)."""
        return int(self.polygon.max().item()) + 1 if self.polygon.numel() else 0


def world_from_obstacles(obstacles) -> ShapeWorld:  # noqa: ANN001 - any type with the five fields
    """The adapter from issue 20's batched obstacle type (``discs, disc_mask, segments, segment_mask,
    polygon``, the same layout) to a :class:`ShapeWorld`, by field name."""
    return ShapeWorld(obstacles.discs, obstacles.disc_mask, obstacles.segments, obstacles.segment_mask,
                      obstacles.polygon)  # fmt: skip


def _flatten(geoms: Iterable) -> list:
    out = []
    for g in geoms:
        if g.is_empty:
            continue
        if hasattr(g, "geoms"):  # Multi* and GeometryCollection
            out += _flatten(g.geoms)
        else:
            out.append(g)
    return out


def world_from_shapes(
    shapes: Sequence[Sequence], discs: Sequence[Sequence[Sequence[float]]] | None = None,
    dtype: torch.dtype = torch.float64, device: torch.device | str | None = None,
) -> ShapeWorld:  # fmt: skip
    """R worlds from shapely geometries: ``shapes[r]`` the polygons and walls of world r, ``discs[r]`` its
    ``[x, y, r]`` discs (default none). Raises :class:`ValueError` naming the world for a geometry of another kind
    (points: give them as discs) or a degenerate one."""
    R = len(shapes)
    discs = discs if discs is not None else [[] for _ in range(R)]
    if len(discs) != R:
        raise ValueError(f"world_from_shapes: {R} worlds of shapes but {len(discs)} of discs")
    segs: list[list[list[float]]] = []
    polys: list[list[int]] = []
    for r, world in enumerate(shapes):
        s_r: list[list[float]] = []
        p_r: list[int] = []
        n_poly = 0
        for g in _flatten(world):
            kind = g.geom_type
            if kind == "Polygon":
                rings = [g.exterior, *g.interiors]
                pid, n_poly = n_poly, n_poly + 1
            elif kind in ("LineString", "LinearRing"):
                rings, pid = [g], -1
            else:
                raise ValueError(f"world {r}: a {kind} is not an obstacle shape (expected polygons and lines; "
                                 "discs go in the disc columns)")  # fmt: skip
            for ring in rings:
                xy = list(ring.coords)
                if len(xy) < 2:
                    raise ValueError(f"world {r}: a {kind} with fewer than two points")
                for (x0, y0, *_), (x1, y1, *_) in zip(xy[:-1], xy[1:], strict=True):
                    if (x0, y0) != (x1, y1):
                        s_r.append([x0, y0, x1, y1])
                        p_r.append(pid)
        segs.append(s_r)
        polys.append(p_r)
    ks = max([len(s) for s in segs] + [1])
    kd = max([len(d) for d in discs] + [1])
    seg_t = torch.zeros(R, ks, 4, dtype=dtype)
    seg_m = torch.zeros(R, ks, dtype=torch.bool)
    poly_t = torch.full((R, ks), -1, dtype=torch.int64)
    disc_t = torch.zeros(R, kd, 3, dtype=dtype)
    disc_m = torch.zeros(R, kd, dtype=torch.bool)
    for r in range(R):
        if segs[r]:
            seg_t[r, : len(segs[r])] = torch.tensor(segs[r], dtype=dtype)
            seg_m[r, : len(segs[r])] = True
            poly_t[r, : len(polys[r])] = torch.tensor(polys[r])
        for k, d in enumerate(discs[r]):
            if not float(d[2]) > 0:
                raise ValueError(f"world {r}: disc {k} has radius {d[2]}, expected > 0")
            disc_t[r, k] = torch.tensor([float(v) for v in d], dtype=dtype)
            disc_m[r, k] = True
    return ShapeWorld(*(t.to(device) for t in (disc_t, disc_m, seg_t, seg_m, poly_t)))


def _nearest(t: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``min`` over the last dimension, +inf (index 0) where it is empty (a world type without segments)."""
    if t.shape[-1]:
        return t.min(-1)
    return torch.full(t.shape[:-1], torch.inf, dtype=t.dtype, device=t.device), torch.zeros(
        t.shape[:-1], dtype=torch.long, device=t.device
    )


def _cross(u: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def point_segment_distance(p: torch.Tensor, a: torch.Tensor, b: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Distance ``(...)`` from points ``p`` to segments ``a-b`` (all ``(..., 2)``, broadcast) and the nearest
    point ``(..., 2)`` of the segment."""
    ab = b - a
    t = ((p - a) * ab).sum(-1) / (ab * ab).sum(-1).clamp_min(torch.finfo(ab.dtype).tiny)
    q = a + t.clamp(0.0, 1.0).unsqueeze(-1) * ab
    return torch.linalg.vector_norm(p - q, dim=-1), q


def segment_distance(p0: torch.Tensor, p1: torch.Tensor, q0: torch.Tensor, q1: torch.Tensor) -> torch.Tensor:
    """Distance ``(...)`` between segments ``p0-p1`` and ``q0-q1`` (``(..., 2)``, broadcast); 0 where they cross."""
    d = torch.minimum(
        torch.minimum(point_segment_distance(p0, q0, q1)[0], point_segment_distance(p1, q0, q1)[0]),
        torch.minimum(point_segment_distance(q0, p0, p1)[0], point_segment_distance(q1, p0, p1)[0]),
    )
    r, s = p1 - p0, q1 - q0
    crossing = (_cross(r, q0 - p0) * _cross(r, q1 - p0) < 0) & (_cross(s, p0 - q0) * _cross(s, p1 - q0) < 0)
    return torch.where(crossing, torch.zeros_like(d), d)


def inside_polygons(p: torch.Tensor, world: ShapeWorld) -> torch.Tensor:
    """Whether points ``p`` ``(S, ..., 2)`` lie inside a polygon of their world (``world`` has S worlds, one
    per point): ``(S, ...)`` bool, by the parity of a ray's crossings (a point on an edge may go either way)."""
    extra = p.dim() - 2
    seg = world.segments.reshape(world.segments.shape[0], *([1] * extra), *world.segments.shape[1:])
    px, py = p[..., 0:1], p[..., 1:2]  # (S, ..., 1)
    x0, y0, x1, y1 = seg.unbind(-1)  # (S, 1.., Ks)
    straddle = (y0 > py) != (y1 > py)
    x_at = x0 + (py - y0) * (x1 - x0) / torch.where(straddle, y1 - y0, torch.ones_like(y0))
    real = (world.polygon >= 0) & world.segment_mask  # (S, Ks)
    hit = straddle & (px < x_at) & real.reshape(real.shape[0], *([1] * extra), real.shape[1])
    n = world.n_polygons
    if n == 0:
        return torch.zeros(p.shape[:-1], dtype=torch.bool, device=p.device)
    ids = torch.arange(n, device=p.device)
    member = (world.polygon.unsqueeze(-1) == ids).reshape(real.shape[0], *([1] * extra), real.shape[1], n)
    counts = (hit.unsqueeze(-1) & member).sum(-2)  # (S, ..., n)
    return (counts % 2 == 1).any(-1)


def segment_clearance(a: torch.Tensor, b: torch.Tensor, world: ShapeWorld) -> torch.Tensor:
    """Distance ``(S, ...)`` from segments ``a-b`` ``(S, ..., 2)`` (one world per row S) to the nearest obstacle
    boundary: walls and edges, and disc surfaces (for a disc: distance to its centre minus its radius, negative
    when the segment enters it). A segment wholly inside a polygon is not noticed: test :func:`inside_polygons`
    on one of its points."""
    extra = a.dim() - 2
    S = a.shape[0]
    seg = world.segments.reshape(S, *([1] * extra), *world.segments.shape[1:])  # (S, 1.., Ks, 4)
    d_seg = segment_distance(a.unsqueeze(-2), b.unsqueeze(-2), seg[..., :2], seg[..., 2:])  # (S, ..., Ks)
    m = world.segment_mask.reshape(S, *([1] * extra), -1)
    inf = torch.full_like(d_seg, torch.inf)
    best = _nearest(torch.where(m, d_seg, inf))[0]
    disc = world.discs.reshape(S, *([1] * extra), *world.discs.shape[1:])  # (S, 1.., Kd, 3)
    d_c, _ = point_segment_distance(disc[..., :2], a.unsqueeze(-2), b.unsqueeze(-2))  # (S, ..., Kd)
    d_disc = torch.where(
        world.disc_mask.reshape(S, *([1] * extra), -1), d_c - disc[..., 2], torch.full_like(d_c, torch.inf)
    )
    return torch.minimum(best, _nearest(d_disc)[0])


def point_clearance(p: torch.Tensor, world: ShapeWorld) -> torch.Tensor:
    """:func:`segment_clearance` of points ``p`` ``(S, ..., 2)`` (segments of length 0), faster."""
    extra = p.dim() - 2
    S = p.shape[0]
    seg = world.segments.reshape(S, *([1] * extra), *world.segments.shape[1:])
    d_seg, _ = point_segment_distance(p.unsqueeze(-2), seg[..., :2], seg[..., 2:])
    d_seg = torch.where(world.segment_mask.reshape(S, *([1] * extra), -1), d_seg, torch.inf)
    disc = world.discs.reshape(S, *([1] * extra), *world.discs.shape[1:])
    d_c = torch.linalg.vector_norm(p.unsqueeze(-2) - disc[..., :2], dim=-1) - disc[..., 2]
    d_c = torch.where(world.disc_mask.reshape(S, *([1] * extra), -1), d_c, torch.inf)
    return torch.minimum(_nearest(d_seg)[0], _nearest(d_c)[0])


class Nearest(NamedTuple):
    """The nearest obstacle surface from S points, each ``(S,)`` or ``(S, 2)``."""

    clearance: torch.Tensor  # (S,) units to the nearest surface, negative inside an obstacle
    point: torch.Tensor  # (S, 2) the nearest surface point
    inside: torch.Tensor  # (S,) bool: inside a disc or a polygon


def nearest_surface(p: torch.Tensor, world: ShapeWorld) -> Nearest:
    """The nearest obstacle surface from points ``p`` ``(S, 2)``, one world per point (``world`` has S worlds)."""
    seg = world.segments
    d_s, q_s = point_segment_distance(p[:, None], seg[..., :2], seg[..., 2:])  # (S, Ks), (S, Ks, 2)
    d_s = torch.where(world.segment_mask, d_s, torch.full_like(d_s, torch.inf))
    c, rad = world.discs[..., :2], world.discs[..., 2]
    to_p = p[:, None] - c
    dist_c = torch.linalg.vector_norm(to_p, dim=-1)  # (S, Kd)
    unit = to_p / dist_c.clamp_min(torch.finfo(p.dtype).tiny).unsqueeze(-1)
    q_d = c + rad.unsqueeze(-1) * unit
    d_d = torch.where(world.disc_mask, dist_c - rad, torch.full_like(dist_c, torch.inf))
    in_poly = inside_polygons(p, world)
    s_best, s_i = _nearest(d_s)
    s_signed = torch.where(in_poly, -s_best, s_best)
    d_best, d_i = _nearest(d_d)
    use_disc = d_best < s_signed
    q_seg = q_s.gather(1, s_i[:, None, None].expand(-1, 1, 2)).squeeze(1) if q_s.shape[1] else p
    q_disc = q_d.gather(1, d_i[:, None, None].expand(-1, 1, 2)).squeeze(1) if q_d.shape[1] else p
    clearance = torch.minimum(d_best, s_signed)
    point = torch.where(use_disc[:, None], q_disc, q_seg)
    return Nearest(clearance, point, in_poly | (d_best < 0))
