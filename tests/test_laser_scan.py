"""The scan's perception against hand examples: signs, the view wedge, the mount, invalid beams."""

import math

import numpy as np
import pytest
import torch

from neurofuzzy.world.laser_scan import LaserScan, perceive_scan, scan_points


def _scan(ranges, angle_min=-math.pi / 2, n=181, **kw) -> LaserScan:
    return LaserScan(torch.as_tensor(ranges, dtype=torch.float64), angle_min, math.pi / (n - 1), **kw)


def test_a_return_on_the_left_gives_a_negative_theta_obs():
    ranges = torch.full((181,), math.inf, dtype=torch.float64)
    ranges[135] = 4.0  # beam 135: -90 + 135 deg = +45 deg, counter-clockwise = left
    p = perceive_scan(_scan(ranges))
    assert p.seen.item() and p.d_obs.item() == pytest.approx(4.0)
    assert p.theta_obs.item() == pytest.approx(-45.0)


def test_the_nearest_return_in_view_wins_and_the_wedge_and_range_are_kept():
    ranges = torch.full((2, 361), math.inf, dtype=torch.float64)  # a full circle, 1 deg apart, from -180 deg
    ranges[0, 180 + 100] = 1.0  # 100 deg left: outside a 90 deg field of view
    ranges[0, 180 - 30] = 6.0  # 30 deg right
    ranges[0, 180 + 10] = 7.0
    ranges[1, 180] = 31.0  # straight ahead but beyond the sensor range
    scan = LaserScan(ranges, -math.pi, math.radians(1.0))
    p = perceive_scan(scan, field_of_view_deg=90.0, sensor_range=30.0)
    assert p.seen.tolist() == [True, False]
    assert p.d_obs[0].item() == pytest.approx(6.0) and p.theta_obs[0].item() == pytest.approx(30.0)
    assert p.d_obs[1].item() == math.inf and p.theta_obs[1].item() == 0.0


def test_invalid_returns_are_ignored():
    ranges = torch.full((181,), 5.0, dtype=torch.float64)
    ranges[90] = 0.01  # below range_min
    ranges[91] = math.nan
    ranges[92] = 3.0
    p = perceive_scan(_scan(ranges, range_min=0.1, range_max=10.0))
    assert p.d_obs.item() == pytest.approx(3.0) and p.theta_obs.item() == pytest.approx(-2.0)


def test_a_mounted_sensor_reports_from_the_reference_point():
    # Sensor 2 units ahead of the reference point, turned 90 deg left; a return 3 units along its beam 0 lies
    # at (2, 3) in the reference point's frame: bearing atan2(3, 2) to the left, distance sqrt(13).
    scan = LaserScan(torch.tensor([3.0], dtype=torch.float64), 0.0, 0.1)
    px, py = scan_points(scan, mount_x=2.0, mount_yaw=math.pi / 2)
    assert px.item() == pytest.approx(2.0) and py.item() == pytest.approx(3.0)
    p = perceive_scan(scan, mount_x=2.0, mount_yaw=math.pi / 2)
    assert p.d_obs.item() == pytest.approx(math.sqrt(13.0))
    assert p.theta_obs.item() == pytest.approx(-math.degrees(math.atan2(3.0, 2.0)))


def test_from_message_copies_the_ranges_and_checks_fields():
    message = {"ranges": np.array([1.0, 2.0]), "angle_min": -0.1, "angle_increment": 0.1, "range_min": 0.0,
               "range_max": 10.0}  # fmt: skip
    scan = LaserScan.from_message(message)
    message["ranges"][0] = 9.0  # a producer reusing its buffer must not change the scan
    assert scan.ranges.tolist() == [1.0, 2.0]
    with pytest.raises(ValueError, match="no field 'angle_increment'"):
        LaserScan.from_message({"ranges": [1.0], "angle_min": 0.0})
    with pytest.raises(ValueError, match="angle_increment must be > 0"):
        LaserScan(torch.ones(3), 0.0, -0.1)
