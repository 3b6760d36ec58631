"""d_obs from the body (``--d-obs-from body``): hand cases, shapely, geometry against the scan, the default kept."""

import math
from dataclasses import replace

import pytest
import torch
from shapely import affinity
from shapely.geometry import LineString, Point, Polygon

from neurofuzzy.world.body import body_box, body_distance
from neurofuzzy.world.body_view import nearest_to_body, perceive_from_body
from neurofuzzy.world.laser_scan import perceive_scan
from neurofuzzy.world.navigation import RobotConfig, perceive_scene
from neurofuzzy.world.obstacles import Obstacles
from neurofuzzy.world.range_sensor import simulate_scan
from neurofuzzy.world.scene import Scene

CAR = RobotConfig(length=2.6, width=1.2, rear_overhang=0.3, d_obs_from="body")
SCAN = replace(CAR, perception="scan")
F64 = torch.float64


def t(*v, dtype=F64):
    return torch.tensor(v, dtype=dtype)


def at_origin(world, config, dtype=F64):
    z = torch.zeros(world.discs.shape[0], dtype=dtype)
    return perceive_scene(Scene(z, z, z, z + 50, z, world), config)


def walls(segments):
    seg = torch.tensor([segments], dtype=F64)
    k = seg.shape[1]
    empty = Obstacles.from_discs(torch.zeros(1, 0, 3, dtype=F64))
    return empty.with_segments(seg, torch.ones(1, k, dtype=torch.bool), torch.full((1, k), -1))


@pytest.mark.parametrize("config", [CAR, SCAN], ids=["geometry", "scan"])
def test_a_disc_straight_ahead_is_its_distance_less_the_radius_and_the_nose(config):
    p = at_origin(Obstacles.disc(t(10.0), t(0.0), t(2.0)), config)
    assert bool(p.seen[0])
    assert float(p.d_obs[0]) == pytest.approx(10.0 - 2.0 - (2.6 - 0.3), abs=1e-9)
    assert float(p.theta_obs[0]) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("config", [CAR, SCAN], ids=["geometry", "scan"])
def test_a_disc_beside_the_car_is_its_distance_to_the_side(config):
    # centre (1, 5) r 1: above the side edge (x in [-0.3, 2.3]), the nearest point (1, 4) on the left
    p = at_origin(Obstacles.disc(t(1.0), t(5.0), t(1.0)), config)
    assert float(p.d_obs[0]) == pytest.approx(5.0 - 1.0 - 0.6, abs=1e-9 if config is CAR else 1e-4)  # beams 1 deg
    bearing = math.degrees(math.atan2(4.0, 1.0))
    assert float(p.theta_obs[0]) == pytest.approx(-bearing, abs=1e-9 if config is CAR else 0.5)


@pytest.mark.parametrize("config", [CAR, SCAN], ids=["geometry", "scan"])
def test_a_wall_beside_the_car_is_its_distance_to_the_side(config):
    p = at_origin(walls([[-10.0, -3.0, 10.0, -3.0]]), config)
    assert float(p.d_obs[0]) == pytest.approx(3.0 - 0.6, abs=1e-9)
    # every wall point beside the body is as near; the one in view nearest to it lies at the view's edge (right)
    assert float(p.theta_obs[0]) == pytest.approx(90.0, abs=1e-9)
    ref = at_origin(walls([[-10.0, -3.0, 10.0, -3.0]]), replace(config, d_obs_from="reference"))
    assert float(ref.d_obs[0]) == pytest.approx(3.0, abs=1e-9)


def test_a_wall_across_the_nose_is_contact_and_a_disc_robot_subtracts_its_radius():
    p = at_origin(walls([[2.0, -5.0, 2.0, 5.0]]), CAR)
    assert float(p.d_obs[0]) == 0.0 and bool(p.seen[0])
    disc_robot = RobotConfig(robot_radius=1.5, d_obs_from="body")
    q = at_origin(Obstacles.disc(t(3.0), t(4.0), t(1.0)), disc_robot)
    assert float(q.d_obs[0]) == pytest.approx(5.0 - 1.0 - 1.5, abs=1e-12)
    assert float(q.theta_obs[0]) == pytest.approx(-math.degrees(math.atan2(4.0, 3.0)), abs=1e-9)


def test_in_view_is_the_reference_points_view_for_the_body_too():
    # behind the rear axle and close to the rear bumper: out of view, so not seen
    behind = at_origin(Obstacles.disc(t(-2.0), t(0.0), t(1.0)), CAR)
    assert not bool(behind.seen[0])
    assert float(behind.d_obs[0]) == pytest.approx(2.0 - 1.0 - 0.3, abs=1e-9)  # the nearest of all, unseen
    # straddling the view's left edge: its part in view is seen, at the edge (theta_obs = -90)
    edge = at_origin(Obstacles.disc(t(-0.5), t(4.0), t(1.0)), CAR)
    hit = 4.0 - math.sqrt(1.0 - 0.25)  # the edge ray x = 0 enters the disc here
    assert bool(edge.seen[0]) and float(edge.theta_obs[0]) == pytest.approx(-90.0, abs=1e-9)
    assert float(edge.d_obs[0]) == pytest.approx(hit - 0.6, abs=1e-9)
    scan = at_origin(Obstacles.disc(t(-0.5), t(4.0), t(1.0)), SCAN)
    assert float(scan.d_obs[0]) == pytest.approx(hit - 0.6, abs=1e-6)


def _random_world(n, seed, dtype=F64):
    g = torch.Generator().manual_seed(seed)

    def u(*s):
        return torch.rand(*s, generator=g, dtype=dtype)

    pose = (u(n) * 4 - 2, u(n) * 4 - 2, u(n) * 6.2 - 3.1)
    discs = torch.stack([u(n, 3) * 30 - 15, u(n, 3) * 30 - 15, u(n, 3) * 3 + 0.5], dim=-1)
    segs = u(n, 2, 4) * 30 - 15
    world = Obstacles.from_discs(discs).with_segments(segs, torch.ones(n, 2, dtype=torch.bool), torch.full((n, 2), -1))
    return pose, world


@pytest.mark.parametrize("radius", [0.0, 0.4])
def test_the_body_distance_is_shapelys_polygon_distance(radius):
    config = replace(CAR, robot_radius=radius)
    (x, y, th), world = _random_world(150, 1)
    near = nearest_to_body(world, x, y, th, math.pi, math.inf, body_box(config))
    checked = 0
    for i in range(len(x)):
        body = Polygon([(-0.3, -0.6), (2.3, -0.6), (2.3, 0.6), (-0.3, 0.6)])
        body = affinity.translate(
            affinity.rotate(body, float(th[i]), origin=(0, 0), use_radians=True), float(x[i]), float(y[i])
        )
        shapes = [(Point(*world.discs[i, k, :2].tolist()), float(world.discs[i, k, 2])) for k in range(3)]
        shapes += [(LineString(world.segments[i, k].view(2, 2).tolist()), 0.0) for k in range(2)]
        for k, (shape, r) in enumerate(shapes):
            expect = body.distance(shape) - r - radius  # exact for a rounded box: distances shrink by the radius
            got = float(near.any_distance[i, k])
            if expect > 0:
                assert got == pytest.approx(expect, abs=1e-9)
                checked += 1
            else:
                assert got <= 1e-9
    assert checked > 500


def test_geometry_and_scan_agree_to_the_beam_spacing_on_disc_worlds():
    (x, y, th), world = _random_world(1500, 3)
    world = Obstacles.from_discs(world.discs)
    scene = Scene(x, y, th, x, y, world)
    geo, scan = perceive_scene(scene, CAR), perceive_scene(scene, SCAN)
    near = nearest_to_body(world, x, y, th, math.pi / 2, 30.0, body_box(CAR)).distance.sort(dim=-1).values
    clear = near[:, 1] - near[:, 0] > 0.05  # no near tie between two discs (which one a beam sees first)
    away = geo.seen & (geo.theta_obs.abs() < 85) & (geo.d_obs > 0) & clear
    assert int(away.sum()) > 800
    assert bool((scan.seen[away]).all())
    gap = scan.d_obs[away] - geo.d_obs[away]
    assert float(gap.min()) > -1e-9  # a beam never sees nearer than the nearest surface point
    assert float(gap.max()) < 0.03  # ranges up to 30 at 1 deg apart, on round surfaces
    # the beam of least body distance is one of the two around the nearest point: within one beam spacing
    assert float((scan.theta_obs - geo.theta_obs)[away].abs().max()) <= 1.0 + 1e-9


def test_the_windowed_scan_is_the_whole_scan_and_noise_stays_unbiased():
    (x, y, th), world = _random_world(600, 4)
    fast = perceive_scene(Scene(x, y, th, x, y, world), SCAN)
    whole = perceive_scan(simulate_scan(world, x, y, th, SCAN), 90.0, 30.0, body=body_box(CAR))
    assert torch.equal(fast.seen, whole.seen)
    torch.testing.assert_close(fast.d_obs[fast.seen], whole.d_obs[whole.seen], atol=1e-9, rtol=0)
    noisy = replace(SCAN, scan_noise_std=0.05, scan_dropout=0.02)
    p = perceive_scene(Scene(x, y, th, x, y, world), noisy, torch.Generator().manual_seed(0))
    both = p.seen & fast.seen & (fast.d_obs > 0.5)
    err = p.d_obs[both] - fast.d_obs[both]
    assert abs(float(err.median())) < 0.05 and float(err.abs().max()) < 0.5


def test_float32_and_the_point_body_match_the_reference():
    (x, y, th), world = _random_world(300, 5, torch.float32)
    world = Obstacles.from_discs(world.discs)
    point = RobotConfig(d_obs_from="body")
    scene = Scene(x, y, th, x, y, world)
    body, ref = perceive_scene(scene, point), perceive_scene(scene, RobotConfig())
    assert body.d_obs.dtype == torch.float32
    # a point body sees every surface point in view (the reference counts a disc by its centre's bearing): never
    # farther, and the same distance wherever the nearest point is well in view
    outside = nearest_to_body(world, x, y, th, math.pi, math.inf, body_box(point)).any_distance.min(-1).values > 0
    seen = ref.seen & outside
    assert bool((body.d_obs[seen] <= ref.d_obs[seen] + 1e-5).all())
    same = seen & (body.theta_obs.abs() < 80)
    torch.testing.assert_close(body.d_obs[same], ref.d_obs[same], atol=1e-4, rtol=0)
    assert int(same.sum()) > 150
    assert float(body_distance(t(3.0), t(4.0), body_box(RobotConfig()))) == pytest.approx(5.0)


def test_the_default_is_the_reference_point():
    assert RobotConfig().d_obs_from == "reference"
    p = at_origin(Obstacles.disc(t(10.0), t(0.0), t(2.0)), RobotConfig(length=2.6, width=1.2, rear_overhang=0.3))
    assert float(p.d_obs[0]) == pytest.approx(8.0, abs=1e-12)  # the reference point's, the body notwithstanding
    q = perceive_from_body(t(0.0), t(0.0), t(0.0), Obstacles.disc(t(10.0), t(0.0), t(2.0)), CAR)
    assert float(q.d_obs[0]) == pytest.approx(5.7, abs=1e-12)


def test_the_gym_environment_and_drive_scans_see_from_the_body():
    from neurofuzzy.envs.environment import _scan_view

    theta, d, seen = _scan_view([(10.0, 0.0, 2.0)], 0.0, 0.0, 0.0, CAR)
    assert seen and d == pytest.approx(5.7, abs=1e-9) and theta == pytest.approx(0.0, abs=1e-9)
    assert _scan_view([(10.0, 0.0, 2.0)], 0.0, 0.0, 0.0, replace(SCAN, d_obs_from="reference"))[1] == pytest.approx(8)
