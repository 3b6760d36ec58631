"""The simulated range sensor (``--perception scan``): a 2-D LiDAR in ROS ``sensor_msgs/LaserScan`` conventions,
batched over R robots, and the controller's inputs from it.

**The sensor** sits at ``(scan_mount_x, scan_mount_y)`` in the reference point's frame (x forward, y left; units)
looking ``scan_mount_yaw_deg`` to the left of the heading. Its ``scan_beams`` beams are evenly spaced
counter-clockwise over ``scan_fov_deg`` centred on its heading: ``angle_min = -fov/2``, ``angle_increment =
fov / (beams - 1)`` (both ends are beams: 181 beams over 180 deg are 1 deg apart); a full circle (360 deg) has
``angle_min = -pi``, ``angle_increment = 2 pi / beams``. A beam returns the distance to the first surface it
meets, ``inf`` when it meets none within ``scan_range`` (``range_max``; ``range_min`` is 0), plus Gaussian noise
of ``scan_noise_std``; a share ``scan_dropout`` of beams, drawn per beam and step, returns nothing (``inf``).
:func:`simulate_scan` gives this whole scan (every beam cast: for figures, logs and checks).

**Perception** is :func:`neurofuzzy.world.laser_scan.perceive_returns`: the nearest valid return in view, moved
into the reference point's frame. :func:`perceive_by_scan` gets it without casting every beam: each primitive's
nearest surface point within the sensor's wedge (cut to the field of view) is found analytically
(:func:`neurofuzzy.world.rays.nearest_in_wedge`), and only the 4 beams around it, for the :data:`CANDIDATES`
nearest primitives, are cast, each against its own primitive. Without noise and dropouts this is exact: a convex
primitive's range along the beams has one minimum, next to its nearest point, and where another primitive
occludes it that one's own nearest beam is nearer still; where a further primitive's nearest point is nearer than
the return found, every primitive's beams are cast. With noise or dropouts :data:`NOISY_WINDOW` more beams each
side of the **nearest** primitive's nearest point are cast, each with its own noise and dropout (a beam farther
off wins only if its noise exceeds its extra range: an approximation of the whole noisy scan); the second nearest
primitive is cast too only where its nearest point is within :data:`REDO_SIGMAS` noise sigmas of the answer (its
hits join the window's beams when its nearest point lies in the window, else both windows are merged into one
scan), and where nothing was found both windows are. Checked against the whole noisy scan
(tests/test_range_sensor.py: the same share seen, d_obs's bias and spread alike). A sensor mounted away from the
reference point casts every beam (exact, slower).

**d_obs from the body** (``d_obs_from = "body"``): the nearest points are each primitive's point nearest to the body
in the wedge (:func:`neurofuzzy.world.body_view.nearest_to_body`), and the return nearest to the body wins. The
same windows stay exact without noise: from a sensor inside the body, a convex primitive's body distance along
the beams has one minimum, and an occluding return is never farther from the body than what it hides.
"""

from __future__ import annotations

import math

import torch

from neurofuzzy.world.body import body_box, body_distance
from neurofuzzy.world.body_view import nearest_to_body
from neurofuzzy.world.laser_scan import LaserScan, perceive_returns, perceive_scan
from neurofuzzy.world.navigation import Perception, RobotConfig
from neurofuzzy.world.obstacles import Obstacles
from neurofuzzy.world.rays import WedgeNearest, disc_hits, nearest_in_wedge, ray_distances, segment_hits

#: Primitives (the nearest in the sensor's wedge) whose beams are cast; more only where it could matter.
CANDIDATES = 2
#: Beams cast on each side of the two next to a primitive's nearest point when the scan is noisy or drops beams.
NOISY_WINDOW = 8
#: Noisy scans: a second primitive is cast too where its nearest point is within this many noise sigmas.
REDO_SIGMAS = 6.0
#: Noisy scans: the fast path (the nearest primitive's window); False: the two nearest's windows as one scan.
FAST_NOISY = True


def scan_angles(config: RobotConfig) -> tuple[float, float]:
    """``(angle_min, angle_increment)`` of the scan, rad, sensor frame (see the module text)."""
    fov = math.radians(config.scan_fov_deg)
    if fov >= 2 * math.pi:
        return -math.pi, 2 * math.pi / config.scan_beams
    return -fov / 2, fov / (config.scan_beams - 1)


def sensor_pose(
    x: torch.Tensor, y: torch.Tensor, theta: torch.Tensor, config: RobotConfig
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The sensor's world pose ``(x, y, heading)``, each ``(R,)``, for the reference point's pose ``(R,)``."""
    c, s = torch.cos(theta), torch.sin(theta)
    mx, my = config.scan_mount_x, config.scan_mount_y
    return x + c * mx - s * my, y + s * mx + c * my, theta + math.radians(config.scan_mount_yaw_deg)


def _corrupt(ranges: torch.Tensor, config: RobotConfig, generator: torch.Generator | None) -> torch.Tensor:
    """Noise, dropouts and ``range_max`` applied to noiseless ranges ``(R, C)`` (``nan`` stays ``nan``)."""
    if config.scan_noise_std > 0:
        noise = torch.randn(ranges.shape, generator=generator, dtype=ranges.dtype, device=ranges.device)
        ranges = ranges + config.scan_noise_std * noise
    if config.scan_dropout > 0:
        drop = torch.rand(ranges.shape, generator=generator, dtype=ranges.dtype, device=ranges.device)
        ranges = torch.where(drop < config.scan_dropout, torch.inf, ranges)
    return torch.where(ranges > config.scan_range, torch.inf, ranges)


def simulate_scan(
    world: Obstacles,
    x: torch.Tensor,
    y: torch.Tensor,
    theta: torch.Tensor,
    config: RobotConfig,
    generator: torch.Generator | None = None,
) -> LaserScan:
    """The whole scan of R robots at poses ``(R,)``: every beam cast, ``ranges`` ``(R, scan_beams)``."""
    angle_min, inc = scan_angles(config)
    sx, sy, st = sensor_pose(x, y, theta, config)
    i = torch.arange(config.scan_beams, dtype=x.dtype, device=x.device)
    ranges = ray_distances(world, sx, sy, st.unsqueeze(-1) + (angle_min + i * inc))  # (R, B)
    return LaserScan(_corrupt(ranges, config, generator), angle_min, inc, 0.0, config.scan_range)


def _own_hits(world: Obstacles, k: torch.Tensor, sx: torch.Tensor, sy: torch.Tensor,
              angles: torch.Tensor) -> torch.Tensor:  # fmt: skip
    """``(R, J, W)`` range of the beams ``angles`` ``(R, J, W)`` (world, rad) from ``(sx, sy)`` ``(R,)`` to the
    primitive ``k`` ``(R, J)`` (an index into discs then segments) itself, alone: inf where it misses."""
    kd = world.discs.shape[-2]
    r, j, w = angles.shape
    ox, oy = sx.repeat_interleave(j), sy.repeat_interleave(j)
    flat, kf = angles.reshape(r * j, w), k.reshape(r * j)
    rows = torch.arange(r, device=k.device).repeat_interleave(j)
    if not world.has_segments or not kd:  # one kind of primitive: no split
        if kd:
            disc = world.discs[rows, kf.clamp(max=kd - 1)].unsqueeze(1)  # (r j, 1, 3)
            return disc_hits(disc, ox, oy, flat).squeeze(-1).view(r, j, w)
        seg = world.segments[rows, kf.clamp(0, world.segments.shape[-2] - 1)].unsqueeze(1)
        return segment_hits(seg, ox, oy, flat).squeeze(-1).view(r, j, w)
    out = torch.full_like(flat, torch.inf)
    # Each entry cast against its own kind only: the discs' rows, then the segments'.
    d = torch.nonzero(kf < kd).flatten()
    if d.numel():
        disc = world.discs[rows[d], kf[d]].unsqueeze(1)
        out[d] = disc_hits(disc, ox[d], oy[d], flat[d]).squeeze(-1)
    g = torch.nonzero(kf >= kd).flatten()
    if g.numel():
        seg = world.segments[rows[g], (kf[g] - kd).clamp(0, world.segments.shape[-2] - 1)].unsqueeze(1)
        out[g] = segment_hits(seg, ox[g], oy[g], flat[g]).squeeze(-1)
    return out.view(r, j, w)


def perceive_by_scan(
    world: Obstacles,
    x: torch.Tensor,
    y: torch.Tensor,
    theta: torch.Tensor,
    config: RobotConfig,
    generator: torch.Generator | None = None,
) -> Perception:
    """What the controller perceives through the simulated sensor at poses ``(R,)``: the nearest valid return
    in view (``field_of_view_deg``, ``sensor_range`` from the reference point). Only the beams next to the
    nearest points of the :data:`CANDIDATES` nearest primitives in the sensor's wedge are cast (see the module
    text). Outputs ``(R,)``; nothing in view: ``seen`` False, ``theta_obs`` 0, ``d_obs`` inf."""
    angle_min, inc = scan_angles(config)
    b = config.scan_beams
    fov = math.radians(config.scan_fov_deg)
    yaw = math.radians(config.scan_mount_yaw_deg)
    body = body_box(config) if config.d_obs_from == "body" else None
    mount = (config.scan_mount_x, config.scan_mount_y, yaw, body)
    nothing = Perception(torch.zeros_like(x), torch.full_like(x, torch.inf), torch.zeros_like(x, dtype=torch.bool))
    if config.scan_mount_x != 0 or config.scan_mount_y != 0:  # off the reference point: every beam is cast
        scan = simulate_scan(world, x, y, theta, config, generator)
        return perceive_scan(scan, config.field_of_view_deg, config.sensor_range, *mount)
    # The sensor at the reference point: its beams that count lie in both its wedge and the view.
    view = math.radians(config.field_of_view_deg)
    full = fov >= 2 * math.pi
    lo, hi = (-math.pi, math.pi) if full else (yaw - fov / 2, yaw + fov / 2)
    lo, hi = max(lo, -view), min(hi, view)
    n_prim = world.discs.shape[-2] + world.segments.shape[-2]
    if lo > hi or n_prim == 0:
        return nothing
    mid = (lo + hi) / 2
    st = theta + yaw
    reach = min(config.scan_range, config.sensor_range)
    if body is None:
        near = nearest_in_wedge(world, x, y, theta + mid, (hi - lo) / 2, reach)
    else:  # each primitive's point nearest to the body in the wedge; its bearing relative to the wedge's middle
        b_near = nearest_to_body(world, x, y, theta, (hi - lo) / 2, reach, body, centre=mid)
        near = WedgeNearest(b_near.distance, b_near.bearing)
    noisy = config.scan_noise_std > 0 or config.scan_dropout > 0
    # The two beams around the nearest point, and one more each side (a beam exactly on the view's edge may fall
    # out of it by rounding, leaving its inner neighbour the nearest); with noise, NOISY_WINDOW more.
    w = NOISY_WINDOW if noisy else 1
    offsets = torch.arange(-w, w + 2, device=x.device)  # floor - w .. floor + 1 + w

    def cast(j: int, rows: torch.Tensor | None = None) -> tuple[torch.Tensor, ...]:
        """Ranges, beam angles (sensor frame), validity and beam indices ``(R', j, W)`` of the j nearest
        primitives' beams, for every robot or for ``rows``."""
        nd, nb, wd = near.distance, near.bearing, world
        px, py, ph = x, y, st
        if rows is not None:
            nd, nb, wd, px, py, ph = nd[rows], nb[rows], world.select(rows), x[rows], y[rows], st[rows]
        dist, k = nd.topk(j, dim=-1, largest=False)  # (R', j)
        bearing = nb.gather(-1, k) + (mid - yaw)  # in the sensor's frame
        idx = torch.floor((bearing - angle_min) / inc).long().unsqueeze(-1) + offsets  # (R', j, W)
        ok = torch.isfinite(dist).unsqueeze(-1).expand_as(idx)
        idx = torch.remainder(idx, b) if full else idx
        ok = ok & (idx >= 0) & (idx < b)
        beam = angle_min + idx.to(x.dtype) * inc
        ranges = torch.where(ok, _own_hits(wd, k, px, py, ph[:, None, None] + beam), torch.inf)
        return ranges, beam, ok, idx

    j = min(CANDIDATES, n_prim)
    if not noisy:

        def perceive(ranges: torch.Tensor, beam: torch.Tensor) -> Perception:
            ranges = torch.where(ranges <= config.scan_range, ranges, torch.nan).flatten(1)
            return perceive_returns(ranges, beam.flatten(1), config.field_of_view_deg, config.sensor_range, *mount)

        p = perceive(*cast(j)[:2])
        if j < n_prim:
            # Exact: a primitive beyond the j nearest can only give a nearer return in view if its nearest point
            # is nearer than the one perceived; for those robots (few) every primitive's beams are cast.
            redo = torch.nonzero(near.distance.topk(j + 1, dim=-1, largest=False).values[:, j] < p.d_obs).flatten()
            if redo.numel():
                q = perceive(*cast(n_prim, redo)[:2])
                p = Perception(*(t.index_copy(0, redo, u) for t, u in zip(p, q, strict=True)))
        return p

    def windows(rows: torch.Tensor | None = None) -> Perception:
        """The j nearest primitives' windows as one scan: a beam cast for two primitives is one beam (the
        nearer hit), with one noise draw and dropout."""
        ranges, beam, ok, idx = cast(j, rows)
        flat_idx, flat_r = idx.flatten(1), torch.where(ok, ranges, torch.inf).flatten(1)  # (R, C)
        order = flat_idx.masked_fill(~ok.flatten(1), b).argsort(dim=-1)
        si, sr = flat_idx.gather(-1, order), flat_r.gather(-1, order)
        first = torch.ones_like(si, dtype=torch.bool)
        first[:, 1:] = si[:, 1:] != si[:, :-1]
        group = first.long().cumsum(-1) - 1  # the slot of each beam's first occurrence
        merged = torch.full_like(sr, torch.inf).scatter_reduce(-1, group, sr, reduce="amin")
        merged = torch.where(first, merged.gather(-1, group), torch.nan)  # duplicates dropped
        merged = _corrupt(merged, config, generator)
        valid = first & ok.flatten(1).gather(-1, order) & torch.isfinite(merged) & (merged >= 0)
        angles = angle_min + si.to(x.dtype) * inc
        return perceive_returns(torch.where(valid, merged, torch.nan), angles, config.field_of_view_deg,
                                config.sensor_range, *mount)  # fmt: skip

    if not FAST_NOISY:
        return windows()
    # The nearest primitive's window, one noise draw and dropout per beam; the second primitive only where it
    # can matter.
    first, k1 = near.distance.min(dim=-1, keepdim=True)  # (R, 1): topk is slower for the two nearest
    if j > 1:
        rest = near.distance.scatter(-1, k1, torch.inf).min(dim=-1, keepdim=True)
        dist, k = torch.cat([first, rest.values], dim=-1), torch.cat([k1, rest.indices], dim=-1)  # (R, 2)
    else:
        dist, k = first, k1
    centre = torch.floor((near.bearing.gather(-1, k) + (mid - yaw) - angle_min) / inc).long()  # (R, j)
    in_view = _beams_in_view(config, x)

    def window(rows: torch.Tensor | None, jj: int) -> Perception:
        """The nearest primitive's window of beams, each cast against the jj nearest primitives (the nearer
        hit), for every robot or for ``rows``."""
        kk, cc, dd, wd, px, py, ph = k[:, :jj], centre, dist, world, x, y, st
        if rows is not None:
            kk, cc, dd, wd, px, py, ph = kk[rows], cc[rows], dd[rows], world.select(rows), x[rows], y[rows], st[rows]
        idx = cc[:, :1] + offsets  # (R', W)
        idx = torch.remainder(idx, b) if full else idx
        ok = torch.isfinite(dd[:, :1]) & (idx >= 0) & (idx < b)
        idx = idx.clamp(0, b - 1)
        beam = angle_min + idx.to(x.dtype) * inc
        r = _own_hits(wd, kk, px, py, ph[:, None, None] + beam[:, None, :].expand(-1, jj, -1)).min(dim=1).values
        if config.scan_noise_std > 0:
            r = r + config.scan_noise_std * torch.randn(r.shape, generator=generator, dtype=r.dtype, device=r.device)
        # In view (the sensor at the reference point: a return's distance is its range, its bearing the beam's).
        keep = in_view[idx] & ok & (r >= 0) & (r <= reach)
        if config.scan_dropout > 0:
            keep &= torch.rand(r.shape, generator=generator, dtype=r.dtype, device=r.device) >= config.scan_dropout
        if body is None:
            best, which = torch.where(keep, r, torch.inf).min(dim=-1, keepdim=True)  # (R', 1)
        else:  # the return nearest to the body
            a = beam + yaw
            key = body_distance(r * torch.cos(a), r * torch.sin(a), body)
            which = torch.where(keep, key, torch.inf).argmin(dim=-1, keepdim=True)
            best = torch.where(keep.gather(-1, which), r.gather(-1, which), torch.inf)
        return perceive_returns(torch.where(torch.isfinite(best), best, torch.nan), beam.gather(-1, which),
                                config.field_of_view_deg, config.sensor_range, *mount)  # fmt: skip

    def replace_rows(p: Perception, rows: torch.Tensor, q: Perception) -> Perception:
        return Perception(*(t.index_copy(0, rows, u) for t, u in zip(p, q, strict=True)))

    p = window(None, 1)
    if j > 1:
        # The second primitive matters only where its nearest point is within REDO_SIGMAS noise of the answer:
        # inside the window its hits join the window's beams; outside it both windows are cast as one scan.
        second = dist[:, 1] < p.d_obs + REDO_SIGMAS * config.scan_noise_std
        gap = centre[:, 1] - centre[:, 0]
        gap = torch.remainder(gap + b // 2, b) - b // 2 if full else gap
        inside = gap.abs() <= NOISY_WINDOW - 1
        if (rows := torch.nonzero(second & inside).flatten()).numel():
            p = replace_rows(p, rows, window(rows, 2))
        if (rows := torch.nonzero(second & ~inside).flatten()).numel():
            p = replace_rows(p, rows, windows(rows))
    # Nothing found next to the nearest point (its beams out of view, or every one of them dropped): the windows.
    if (rows := torch.nonzero(~p.seen & torch.isfinite(dist[:, 0])).flatten()).numel():
        p = replace_rows(p, rows, windows(rows))
    return p


_VIEW: dict[tuple, torch.Tensor] = {}


def _beams_in_view(config: RobotConfig, like: torch.Tensor) -> torch.Tensor:
    """``(B,)`` bool: beam i of a sensor at the reference point lies in the controller's field of view (the
    test of :func:`~neurofuzzy.world.laser_scan.perceive_returns`, applied to a return at range 1)."""
    key = (config.scan_beams, config.scan_fov_deg, config.scan_mount_yaw_deg, config.field_of_view_deg,
           like.dtype, str(like.device))  # fmt: skip
    if key not in _VIEW:
        angle_min, inc = scan_angles(config)
        a = angle_min + torch.arange(config.scan_beams, dtype=like.dtype, device=like.device) * inc
        # A beam on the view's edge counts (as where its return's rounding puts it inside, which whole scans do).
        fov = config.field_of_view_deg * (1 + 1e-12) + 1e-9
        ones = torch.ones_like(a)
        _VIEW[key] = perceive_returns(ones[:, None], a[:, None], fov, math.inf, 0.0, 0.0,
                                      math.radians(config.scan_mount_yaw_deg)).seen  # fmt: skip
    return _VIEW[key]
