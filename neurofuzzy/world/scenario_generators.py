"""Random scenario suites (docs/design.md §5): one obstacle (:func:`generate_scenarios`) or several discs
(:func:`generate_cluttered`), and the command line that writes the shipped suites (see
:mod:`neurofuzzy.world.scenarios` for the file format; ``python -m neurofuzzy.world.scenarios`` runs :func:`main`).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import torch

from neurofuzzy.world.navigation import wrap_angle
from neurofuzzy.world.scenarios import Scenarios, canonical_scenario, save_scenarios


@dataclass(frozen=True)
class GeneratorParams:
    """The distribution of :func:`generate_scenarios` (lengths in units, angles in degrees).

    ==========================  =====================================================================
    parameter                   meaning
    ==========================  =====================================================================
    ``distance``                start -> goal distance, uniform in this range
    ``radius``                  obstacle radius, uniform
    ``along``                   obstacle centre's position along start -> goal, fraction, uniform
    ``on_line_fraction``        share of obstacles centred exactly on the straight line
    ``max_offset``              otherwise the centre is off the line by uniform +-(r + max_offset)
    ``heading_offset_deg``      start heading = direction to the goal +- uniform in this range
    ``min_surface_distance``    start and goal are at least this far from the obstacle surface
    ==========================  =====================================================================
    """

    distance: tuple[float, float] = (60.0, 120.0)
    radius: tuple[float, float] = (3.0, 15.0)
    along: tuple[float, float] = (0.35, 0.65)
    on_line_fraction: float = 0.3
    max_offset: float = 5.0
    heading_offset_deg: tuple[float, float] = (20.0, 60.0)
    min_surface_distance: float = 15.0


def generate_scenarios(n: int, seed: int, params: GeneratorParams | None = None, prefix: str = "s") -> Scenarios:
    """``n`` random scenarios from ``params``, reproducible from ``seed`` (float64, CPU).

    The start is at a random position in [-50, 50]^2 with the goal in a random direction; the start heading
    never faces the target (offset of ``heading_offset_deg`` to a random side). Draws that put the start or
    the goal closer than ``min_surface_distance`` to the obstacle surface are redrawn.
    """
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    g = torch.Generator().manual_seed(seed)
    p = params if params is not None else GeneratorParams()
    out: list[Scenarios] = []
    have = 0
    while have < n:
        m = 2 * (n - have) + 8

        def u(lo: float, hi: float, m: int = m) -> torch.Tensor:
            return lo + (hi - lo) * torch.rand(m, generator=g, dtype=torch.float64)

        sx, sy = u(-50.0, 50.0), u(-50.0, 50.0)
        direction = u(-math.pi, math.pi)
        dist = u(*p.distance)
        gx, gy = sx + dist * torch.cos(direction), sy + dist * torch.sin(direction)
        r = u(*p.radius)
        along = u(*p.along)
        on_line = torch.rand(m, generator=g, dtype=torch.float64) < p.on_line_fraction
        offset = torch.where(on_line, 0.0, u(-1.0, 1.0) * (r + p.max_offset))
        ox = sx + along * (gx - sx) - offset * torch.sin(direction)
        oy = sy + along * (gy - sy) + offset * torch.cos(direction)
        side = torch.where(torch.rand(m, generator=g) < 0.5, -1.0, 1.0).to(torch.float64)
        heading = direction + side * torch.deg2rad(u(*p.heading_offset_deg))
        heading = wrap_angle(heading)
        ok = (torch.hypot(sx - ox, sy - oy) - r >= p.min_surface_distance) & (
            torch.hypot(gx - ox, gy - oy) - r >= p.min_surface_distance
        )
        keep = torch.nonzero(ok).flatten()[: n - have]
        vals = [sx, sy, heading, gx, gy, ox, oy, r]
        out.append(Scenarios(*[v[keep] for v in vals], ids=[""] * len(keep)))
        have += len(keep)
    s = Scenarios.concat(out)
    s.ids = [f"{prefix}{i:04d}" for i in range(n)]
    return s


@dataclass(frozen=True)
class ClutterParams:
    """The distribution of :func:`generate_cluttered` (lengths in units, angles in degrees).

    ==========================  =====================================================================
    parameter                   meaning
    ==========================  =====================================================================
    ``distance``                start -> goal distance, uniform in this range
    ``count``                   number of discs, uniform integer in this range (inclusive)
    ``radius``                  disc radius, uniform
    ``along``                   disc centre's position along start -> goal, fraction, uniform
    ``max_offset``              centre off the line by uniform +-max_offset (the first disc: +-0.8 r,
                                so the straight start-goal segment cuts at least one disc)
    ``min_gap``                 surfaces of two discs are at least this far apart
    ``heading_offset_deg``      start heading = direction to the goal +- uniform in this range
    ``min_surface_distance``    start and goal are at least this far from every disc surface
    ==========================  =====================================================================
    """

    distance: tuple[float, float] = (60.0, 120.0)
    count: tuple[int, int] = (2, 6)
    radius: tuple[float, float] = (3.0, 10.0)
    along: tuple[float, float] = (0.15, 0.85)
    max_offset: float = 25.0
    min_gap: float = 20.0
    heading_offset_deg: tuple[float, float] = (20.0, 60.0)
    min_surface_distance: float = 15.0


def generate_cluttered(n: int, seed: int, params: ClutterParams | None = None, prefix: str = "c") -> Scenarios:
    """``n`` random scenarios with several discs each (float64, CPU), reproducible from ``seed``.

    Start, goal and start heading are drawn as in :func:`generate_scenarios`; then the discs one at a time,
    each redrawn (up to 100 times) until it keeps ``min_gap`` to the discs before it and
    ``min_surface_distance`` to the start and the goal; a disc that cannot be placed is left out (the count
    is then smaller, never below 2: the whole scenario is redrawn).
    """
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    g = torch.Generator().manual_seed(seed)
    p = params if params is not None else ClutterParams()

    def u(lo: float, hi: float) -> float:
        return lo + (hi - lo) * float(torch.rand((), generator=g, dtype=torch.float64))

    rows: list[tuple[list[float], list[list[float]]]] = []
    while len(rows) < n:
        sx, sy, direction, dist = u(-50.0, 50.0), u(-50.0, 50.0), u(-math.pi, math.pi), u(*p.distance)
        gx, gy = sx + dist * math.cos(direction), sy + dist * math.sin(direction)
        count = int(torch.randint(p.count[0], p.count[1] + 1, (), generator=g))
        discs: list[list[float]] = []
        for k in range(count):
            for _ in range(100):
                r = u(*p.radius)
                along = u(*p.along)
                offset = u(-0.8, 0.8) * r if k == 0 else u(-p.max_offset, p.max_offset)
                ox = sx + along * (gx - sx) - offset * math.sin(direction)
                oy = sy + along * (gy - sy) + offset * math.cos(direction)
                far = min(math.hypot(sx - ox, sy - oy), math.hypot(gx - ox, gy - oy)) - r >= p.min_surface_distance
                apart = all(math.hypot(ox - a, oy - b) - r - c >= p.min_gap for a, b, c in discs)
                if far and apart:
                    discs.append([ox, oy, r])
                    break
            if k == 0 and not discs:
                break
        if len(discs) < max(2, p.count[0]):
            continue
        side = 1.0 if float(torch.rand((), generator=g)) < 0.5 else -1.0
        heading = direction + side * math.radians(u(*p.heading_offset_deg))
        heading = (heading + math.pi) % (2 * math.pi) - math.pi
        rows.append(([sx, sy, heading, gx, gy], discs))
    k_max = max(len(d) for _, d in rows)
    base = torch.tensor([r[0] + r[1][0] for r in rows], dtype=torch.float64)  # (R, 8)
    extra = torch.full((n, k_max - 1, 3), math.nan, dtype=torch.float64)
    for i, (_, discs) in enumerate(rows):
        if len(discs) > 1:
            extra[i, : len(discs) - 1] = torch.tensor(discs[1:], dtype=torch.float64)
    columns = (c.clone() for c in base.T.contiguous())
    return Scenarios(*columns, ids=[f"{prefix}{i:04d}" for i in range(n)], extra_obstacles=extra)


def main(argv: Sequence[str] | None = None) -> None:
    """Command line: write a generated suite or the canonical scenario to a CSV."""
    ap = argparse.ArgumentParser(prog="python -m neurofuzzy.world.scenarios", description="Write a scenario suite.")
    ap.add_argument("--out", required=True, help="CSV to write (atomically)")
    ap.add_argument("--n", type=int, default=300, help="number of scenarios (default 300)")
    ap.add_argument("--seed", type=int, default=0, help="random seed")
    ap.add_argument("--prefix", default=None, help="id prefix (default: the output file's stem + '-')")
    ap.add_argument("--canonical", action="store_true", help="write the canonical scenario instead")
    ap.add_argument("--cluttered", action="store_true", help="several discs per scenario (ClutterParams)")
    a = ap.parse_args(argv)
    prefix = a.prefix if a.prefix is not None else Path(a.out).stem + "-"
    if a.canonical:
        s = canonical_scenario()
    elif a.cluttered:
        s = generate_cluttered(a.n, a.seed, prefix=prefix)
    else:
        s = generate_scenarios(a.n, a.seed, prefix=a.prefix if a.prefix is not None else Path(a.out).stem + "-")
    try:
        save_scenarios(s, a.out)
    except OSError as e:  # the output policy of neurofuzzy.atomic: a folder, FIFO or full disk is one line
        ap.exit(2, f"{ap.prog}: error: --out {e}\n")
    print(f"wrote {len(s)} scenario(s) to {a.out}")
