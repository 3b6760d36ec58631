"""Obstacle shapes in world files: WKT text (shapely) <-> the segments of :mod:`neurofuzzy.world.obstacles`.

A scenario file's ``obstacles`` cell holds one WKT geometry (units, world frame): ``POLYGON`` (a solid
obstacle; its holes are free space), ``MULTIPOLYGON`` (several), ``LINESTRING`` / ``MULTILINESTRING`` (walls:
thin, open polylines), or a ``GEOMETRYCOLLECTION`` of these. Discs stay in the disc columns. Every polygon ring
and polyline becomes its straight segments; the edges of one polygon (all its rings) share a polygon id, walls
have id -1.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache

import torch

#: One segment: ``(x0, y0, x1, y1, polygon id)``.
Segment = tuple[float, float, float, float, int]

#: The geometry types an ``obstacles`` cell may hold.
SHAPE_TYPES = ("Polygon", "MultiPolygon", "LineString", "MultiLineString", "LinearRing", "GeometryCollection")


def _ring(coords: Sequence[Sequence[float]], pid: int) -> list[Segment]:
    pts = [(float(c[0]), float(c[1])) for c in coords]
    return [(a[0], a[1], b[0], b[1], pid) for a, b in zip(pts[:-1], pts[1:], strict=True) if a != b]


def _segments(geom, next_id: list[int]) -> list[Segment]:  # noqa: ANN001 - a shapely geometry
    kind = geom.geom_type
    if kind not in SHAPE_TYPES:
        raise ValueError(f"a {kind.upper()} is not an obstacle shape (expected one of POLYGON, MULTIPOLYGON, "
                         "LINESTRING, MULTILINESTRING; discs go in the disc columns)")  # fmt: skip
    if geom.is_empty:
        return []
    if kind == "Polygon":
        if not geom.is_valid:
            from shapely.validation import explain_validity

            raise ValueError(f"invalid polygon: {explain_validity(geom)}")
        pid = next_id[0]
        next_id[0] += 1
        out = _ring(geom.exterior.coords, pid)
        for hole in geom.interiors:
            out += _ring(hole.coords, pid)
        return out
    if kind in ("LineString", "LinearRing"):
        return _ring(geom.coords, -1)
    return [s for part in geom.geoms for s in _segments(part, next_id)]


@lru_cache(maxsize=1 << 17)
def parse_shapes(text: str) -> tuple[Segment, ...]:
    """The segments of one WKT cell (empty text: none). Raises :class:`ValueError` with a one-line reason."""
    text = text.strip()
    if not text:
        return ()
    import shapely

    try:
        geom = shapely.from_wkt(text)
    except shapely.errors.ShapelyError as e:
        raise ValueError(f"not WKT: {str(e).splitlines()[0]}") from None
    segs = _segments(geom, [0])
    for s in segs:
        if not all(math.isfinite(v) for v in s[:4]):
            raise ValueError("a coordinate is not finite")
    return tuple(segs)


def shapes_tensor(
    texts: Sequence[str], dtype: torch.dtype = torch.float64, device: torch.device | str | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """``(segments (R, Ks, 4), polygon (R, Ks))`` of R cells, NaN rows (polygon -1) where a row has fewer."""
    rows = [parse_shapes(t) for t in texts]
    ks = max((len(r) for r in rows), default=0)
    pad = (math.nan, math.nan, math.nan, math.nan, -1)
    flat = [v for r in rows for seg in (*r, *(pad,) * (ks - len(r))) for v in seg]
    table = torch.tensor(flat, dtype=torch.float64).view(len(rows), ks, 5)
    return table[..., :4].to(device=device, dtype=dtype), table[..., 4].long().to(device)


def to_wkt(geometry) -> str:  # noqa: ANN001 - a shapely geometry
    """A shapely geometry as the WKT of an ``obstacles`` cell (full precision)."""
    import shapely

    return shapely.to_wkt(geometry, rounding_precision=-1)
