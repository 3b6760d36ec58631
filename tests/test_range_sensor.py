"""The simulated range sensor (neurofuzzy.world.range_sensor): ROS LaserScan conventions by hand, scan perception
against exact geometry on disc worlds, the few-beam path against the whole scan, noise and dropouts."""

import math
from dataclasses import replace

import pytest
import torch

from neurofuzzy.fuzzy.controller_file import paper_controller
from neurofuzzy.world.laser_scan import perceive_scan
from neurofuzzy.world.navigation import RobotConfig, perceive_scene
from neurofuzzy.world.obstacles import Obstacles, segments_from_padded
from neurofuzzy.world.range_sensor import perceive_by_scan, scan_angles, simulate_scan
from neurofuzzy.world.scenarios import CLUTTERED_TEST_PATH, canonical_scenario, load_scenarios
from neurofuzzy.world.scene import Scene
from neurofuzzy.world.shapes import shapes_tensor
from neurofuzzy.world.simulator import Outcome, simulate

F64 = torch.float64
SCAN = RobotConfig(perception="scan")


def random_poses(s, n_seed=0):
    g = torch.Generator().manual_seed(n_seed)
    r = len(s)
    x = s.start_x + 60 * torch.rand(r, generator=g, dtype=F64) - 30
    y = s.start_y + 60 * torch.rand(r, generator=g, dtype=F64) - 30
    return x, y, 2 * math.pi * torch.rand(r, generator=g, dtype=F64)


def test_scan_follows_ros_conventions_by_hand():
    # A wall 5 units ahead, from y = -5 to y = 5: beam i at angle -90 + i deg hits it at 5 / cos(angle) while
    # |angle| <= 45 deg; the others return nothing (inf).
    seg, pid = shapes_tensor(["LINESTRING (5 -5, 5 5)"])
    world = Obstacles.from_discs(torch.zeros(1, 0, 3, dtype=F64)).with_segments(*segments_from_padded(seg, pid))
    z = torch.zeros(1, dtype=F64)
    scan = simulate_scan(world, z, z, z, RobotConfig())
    assert scan.n_beams == 181 and scan.angle_min == pytest.approx(-math.pi / 2)
    assert scan.angle_increment == pytest.approx(math.pi / 180) and scan.range_max == 30.0
    a = torch.deg2rad(torch.arange(-90.0, 91.0, dtype=F64))
    want = torch.where(a.abs() <= math.pi / 4 + 1e-12, 5 / torch.cos(a), torch.inf)
    assert torch.allclose(scan.ranges[0], want, rtol=1e-12)
    assert scan_angles(replace(RobotConfig(), scan_fov_deg=360, scan_beams=360)) == pytest.approx(
        (-math.pi, math.pi / 180)
    )


def test_scan_perception_is_geometry_on_disc_worlds_away_from_the_edges():
    s = load_scenarios(CLUTTERED_TEST_PATH)
    cfg = RobotConfig()
    spacing = math.pi / 180
    checked = 0
    for seed in range(3):
        x, y, th = random_poses(s, seed)
        obs, mask = s.obstacles()[:2]
        scene = Scene(x, y, th, s.goal_x, s.goal_y, Obstacles.from_discs(obs, mask))
        geo = perceive_scene(scene, cfg)
        scan = perceive_by_scan(scene.obstacles, x, y, th, cfg)
        # Keep the poses where no disc straddles the view's edges (its angular extent, one beam spacing wider,
        # is wholly inside or wholly outside +-90 deg), none is near the range's end, and no two are near a tie.
        dx, dy = obs[..., 0] - x[:, None], obs[..., 1] - y[:, None]
        dist = torch.hypot(dx, dy)
        bearing = torch.remainder(torch.atan2(dy, dx) - th[:, None] + math.pi, 2 * math.pi) - math.pi
        half = torch.asin((obs[..., 2] / dist).clamp(max=1)) + spacing
        inside = (bearing.abs() + half <= math.pi / 2) | (bearing.abs() - half >= math.pi / 2)
        surface = dist - obs[..., 2]
        in_view = (surface <= 30) & (bearing.abs() <= math.pi / 2) & mask
        d_view = torch.where(in_view, surface, torch.inf).sort(dim=-1).values
        clean = (inside | ~mask).all(-1) & ((surface - 30).abs() > 1).all(-1) & ~(d_view[:, 1] - d_view[:, 0] < 0.5)
        clean &= (surface > 0.5).all(-1)
        assert torch.equal(geo.seen[clean], scan.seen[clean])
        both = clean & geo.seen
        # One beam is within half a spacing of the centre's bearing: theta_obs to half a degree, and d_obs between
        # the exact distance and the range along a ray that far off the centre.
        assert (geo.theta_obs[both] - scan.theta_obs[both]).abs().max() <= 0.5 + 1e-9
        k = torch.where(in_view, surface, torch.inf).argmin(-1)[both]
        c, r = dist[both].gather(-1, k[:, None])[:, 0], obs[both][torch.arange(len(k)), k, 2]
        eps = spacing / 2
        worst = c * math.cos(eps) - torch.sqrt(r * r - (c * math.sin(eps)) ** 2)
        assert bool((scan.d_obs[both] >= geo.d_obs[both] - 1e-9).all())
        assert bool((scan.d_obs[both] <= worst + 1e-9).all())
        checked += int(both.sum())
    assert checked > 100


def test_few_beams_are_the_whole_scan_without_noise():
    s = load_scenarios(CLUTTERED_TEST_PATH)
    tri = "POLYGON (({a} {b}, {c} {b}, {d} {e}, {a} {b}))"
    s.shapes = [
        tri.format(a=x - 3, b=y, c=x + 3, d=x, e=y + 5)
        for x, y in zip(s.start_x.tolist(), (s.start_y + 10).tolist(), strict=True)
    ]
    world = s.obstacles()
    x, y, th = random_poses(s)
    variants = [{}, {"scan_mount_yaw_deg": 30, "scan_fov_deg": 120}, {"scan_mount_x": 1.0, "scan_mount_y": 0.2},
                {"scan_fov_deg": 360, "field_of_view_deg": 120, "scan_beams": 360}, {"scan_beams": 50}]  # fmt: skip
    for cfg in (replace(RobotConfig(), **v) for v in variants):
        fast = perceive_by_scan(world, x, y, th, cfg)
        full = perceive_scan(simulate_scan(world, x, y, th, cfg), cfg.field_of_view_deg, cfg.sensor_range,
                             cfg.scan_mount_x, cfg.scan_mount_y, math.radians(cfg.scan_mount_yaw_deg))  # fmt: skip
        assert torch.equal(fast.seen, full.seen) and int(fast.seen.sum()) > 100
        assert torch.allclose(fast.d_obs[fast.seen], full.d_obs[fast.seen], rtol=1e-12)
        assert torch.allclose(fast.theta_obs[fast.seen], full.theta_obs[fast.seen], atol=1e-9)


def test_noise_and_dropouts_have_their_share():
    seg, pid = shapes_tensor(["LINESTRING (5 -100, 5 100)"] * 200)
    world = Obstacles.from_discs(torch.zeros(200, 0, 3, dtype=F64)).with_segments(*segments_from_padded(seg, pid))
    z = torch.zeros(200, dtype=F64)
    cfg = replace(RobotConfig(), scan_noise_std=0.05, scan_dropout=0.02)
    scan = simulate_scan(world, z, z, z, cfg, torch.Generator().manual_seed(3))
    clean = simulate_scan(world, z, z, z, RobotConfig()).ranges
    hit = torch.isfinite(clean)
    dropped = hit & torch.isinf(scan.ranges)
    assert 0.015 < float(dropped.sum()) / float(hit.sum()) < 0.025
    err = (scan.ranges - clean)[hit & ~dropped]
    assert abs(float(err.std()) - 0.05) < 0.003 and abs(float(err.mean())) < 0.003
    near = perceive_by_scan(world, z, z, z, cfg, torch.Generator().manual_seed(4))
    assert bool(near.seen.all()) and float((near.d_obs - 5).abs().max()) < 0.3


def test_the_simulator_drives_with_the_scan():
    ctrl = paper_controller(dtype=F64)
    s = canonical_scenario()
    geo = simulate(s, ctrl, config=RobotConfig(), record=True)
    scan = simulate(s, ctrl, config=SCAN, record=True)
    assert int(geo.outcome[0]) == int(scan.outcome[0]) == Outcome.GOAL
    assert float(scan.path_length[0]) == pytest.approx(float(geo.path_length[0]), rel=0.02)
    seen = scan.trajectory.seen[:, 0]
    assert bool(seen.any()) and bool(torch.isinf(scan.trajectory.d_obs[~seen, 0]).all())


def test_noisy_few_beams_follow_the_whole_noisy_scan():
    """The noisy fast path (one window of beams round the nearest point, the second primitive only where it
    can matter) against the dense reference, every beam cast with its own noise and dropout: the same share
    seen, the same bias and spread of d_obs about the noiseless value, theta_obs as close to the noiseless one."""
    from neurofuzzy.world.obstacles import clearance
    from neurofuzzy.world.scenarios import SCENARIO_DIR

    s = load_scenarios(SCENARIO_DIR / "rooms-test.csv")
    s = s.select(torch.arange(1200) % len(s))
    world = s.obstacles()
    x, y, th = random_poses(s, 5)
    keep = torch.nonzero(clearance(world, x, y) > 0.3).flatten()
    world, x, y, th = world.select(keep), x[keep], y[keep], th[keep]
    cfg = replace(SCAN, scan_noise_std=0.05, scan_dropout=0.02)
    clean = perceive_by_scan(world, x, y, th, SCAN)
    fast = perceive_by_scan(world, x, y, th, cfg, torch.Generator().manual_seed(1))
    dense = perceive_scan(simulate_scan(world, x, y, th, cfg, torch.Generator().manual_seed(2)),
                          cfg.field_of_view_deg, cfg.sensor_range)  # fmt: skip
    assert int(clean.seen.sum()) > 1000
    assert float((fast.seen != dense.seen).double().mean()) < 0.005
    both = fast.seen & dense.seen & clean.seen
    e_fast, e_dense = (fast.d_obs - clean.d_obs)[both], (dense.d_obs - clean.d_obs)[both]
    assert abs(float(e_fast.mean() - e_dense.mean())) < 0.01  # the min over noisy beams is biased low alike
    assert abs(float(e_fast.median() - e_dense.median())) < 0.01
    assert float((e_fast.abs() > 0.3).double().mean()) < 0.01  # a dropped key beam at grazing incidence
    t_fast = (fast.theta_obs - clean.theta_obs)[both].abs()
    t_dense = (dense.theta_obs - clean.theta_obs)[both].abs()
    assert float(t_fast.mean()) < float(t_dense.mean()) + 0.5 and float(t_fast.median()) <= float(t_dense.median())
