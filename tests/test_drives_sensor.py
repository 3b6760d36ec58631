"""Drives that carry the sensor's view instead of obstacle geometry: theta_obs / d_obs columns, a scan side file
(<stem>.scan.npz), the robot's steering limit (phi_max), and a run trained on them."""

from __future__ import annotations

import dataclasses
import logging
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

from neurofuzzy.world.drives import (
    DriveFileError,
    load_demonstrations,
    read_drive,
    read_drives,
    scan_path,
    write_drive,
)
from neurofuzzy.world.laser_scan import LaserScan
from neurofuzzy.world.navigation import RobotConfig, perceive_scene

DEMOS = Path(__file__).resolve().parents[1] / "data" / "demos"
CFG = RobotConfig()


def as_sensor_drive(drive, out: Path, keep_geometry: bool = False) -> Path:
    """The drive with its obstacle columns replaced by their perception (NaN where nothing is in view)."""
    p = perceive_scene(drive.scene_at(), CFG)
    geometry = dict(obstacle_x=drive.obstacle_x, obstacle_y=drive.obstacle_y, obstacle_r=drive.obstacle_r)
    return write_drive(
        out, t=drive.t, x=drive.x, y=drive.y, theta=drive.theta, phi=drive.phi, v=drive.v, goal_x=drive.goal_x,
        goal_y=drive.goal_y, theta_des=drive.theta_des, extra_obstacles=drive.extra_obstacles if keep_geometry else (),
        theta_obs=torch.where(p.seen, p.theta_obs, math.nan), d_obs=torch.where(p.seen, p.d_obs, math.nan),
        **(geometry if keep_geometry else {}),
    )  # fmt: skip


@pytest.fixture(scope="module")
def worlds(tmp_path_factory):
    """Six shipped drives as they are, and as sensor drives (no geometry)."""
    root = tmp_path_factory.mktemp("sensor")
    (root / "geometry").mkdir()
    (root / "sensor").mkdir()
    for path in sorted(DEMOS.glob("*.csv"))[:6]:
        (root / "geometry" / path.name).write_bytes(path.read_bytes())
        as_sensor_drive(read_drive(path), root / "sensor" / path.name)
    return root


def test_columns_give_the_samples_geometry_gives(worlds):
    geo, sen = load_demonstrations(worlds / "geometry"), load_demonstrations(worlds / "sensor")
    assert sen.summary == dataclasses.replace(geo.summary, without_geometry=6)
    torch.testing.assert_close(sen.inputs, geo.inputs, rtol=0, atol=1e-12)
    torch.testing.assert_close(sen.targets, geo.targets, rtol=0, atol=1e-12)
    assert torch.equal(sen.row_index, geo.row_index) and torch.equal(sen.drive_index, geo.drive_index)
    header = pd.read_csv(sorted((worlds / "sensor").glob("*.csv"))[0], nrows=0).columns
    assert "obstacle_x" not in header and {"theta_obs", "d_obs"} <= set(header)


def test_the_run_settings_still_decide_what_is_in_view(worlds):
    near = RobotConfig(sensor_range=10.0, field_of_view_deg=45.0)
    geo, sen = load_demonstrations(worlds / "geometry", near), load_demonstrations(worlds / "sensor", near)
    assert (
        sen.summary == dataclasses.replace(geo.summary, without_geometry=6)
        and sen.summary.samples < load_demonstrations(worlds / "sensor").summary.samples
    )
    assert float(sen.inputs[:, 1].max()) <= 10.0 and float(sen.inputs[:, 0].abs().max()) <= 45.0


def test_a_sensor_drive_trains_to_the_same_controller(worlds, tmp_path, caplog):
    """--aggregate 0: the sensor drives and the geometry drives they came from give the same controller."""
    from neurofuzzy.fuzzy.controller_file import build_controller, load_controller
    from neurofuzzy.learn.config import AggregationConfig, DataConfig, RunConfig, ValidationConfig
    from neurofuzzy.learn.pipeline import TrainingRun
    from neurofuzzy.learn.training import TrainConfig
    from neurofuzzy.world.scenarios import VALIDATION_PATH, load_scenarios, save_scenarios

    save_scenarios(load_scenarios(VALIDATION_PATH).select(range(6)), tmp_path / "val.csv")
    layers = {}
    for kind in ("geometry", "sensor"):
        cfg = RunConfig(out=str(tmp_path / kind), tensorboard=False, threads=1,
                        data=DataConfig(demos=str(worlds / kind)), train=TrainConfig(epochs=4),
                        aggregation=AggregationConfig(rounds=0),
                        validation=ValidationConfig(scenarios=str(tmp_path / "val.csv")))  # fmt: skip
        with caplog.at_level(logging.INFO, logger="neurofuzzy"):
            TrainingRun.from_config(cfg).run()
        layers[kind] = load_controller(tmp_path / kind / "controller.json", dtype=torch.float64)
    assert "hold no obstacle geometry (sensor drives)" in caplog.text
    g, s = (torch.cat([p.detach().reshape(-1) for p in layers[k].parameters()]) for k in ("geometry", "sensor"))
    untrained = torch.cat([p.detach().reshape(-1) for p in build_controller(dtype=torch.float64).parameters()])
    assert g.shape == untrained.shape == (41,) and float((g - untrained).abs().max()) > 0.1  # it trained
    torch.testing.assert_close(s, g, rtol=0, atol=1e-6)


def test_a_drive_with_both_keeps_geometry_as_its_scenario(worlds, tmp_path):
    path = sorted((worlds / "geometry").glob("*.csv"))[0]
    as_sensor_drive(read_drive(path), tmp_path / "both.csv", keep_geometry=True)
    as_sensor_drive(read_drive(path), tmp_path / "only.csv")
    data = load_demonstrations(tmp_path)
    assert read_drive(tmp_path / "both.csv").view == "columns" and data.n_drives == 2
    suite = data.scenarios()
    assert suite.ids == ["both"] and float(suite.obstacle_r[0]) == read_drive(path).obstacle_r
    ((level, line),) = data.summary.notes()
    assert level == logging.INFO and line.startswith("1 of the 2 drives hold no obstacle geometry")
    assert len(data.subset([1]).scenarios()) == 0


# --- scans ---------------------------------------------------------------------------------------------------


def small_drive(n: int = 3) -> dict:
    return dict(t=np.arange(n) * 0.1, x=np.zeros(n), y=np.zeros(n), theta=np.zeros(n), phi=np.zeros(n), v=1.0,
                goal_x=50.0, goal_y=0.0)  # fmt: skip


def test_a_scan_is_perceived_with_the_mount_and_the_run_settings(tmp_path):
    """Hand example: beams every 45 deg from -90; row 0 sees a return 5 units dead ahead of the sensor, row 1 a
    return 4 units on its left (bearing +90, theta_obs -90) and one at 20 units ahead, row 2 nothing valid."""
    ranges = torch.full((3, 5), math.inf, dtype=torch.float64)
    ranges[0, 2] = 5.0
    ranges[1, 4], ranges[1, 2] = 4.0, 20.0
    ranges[2, 1] = 0.01  # below range_min: discarded
    scan = LaserScan(ranges, -math.pi / 2, math.pi / 4, range_min=0.05, range_max=25.0)
    path = write_drive(tmp_path / "s.csv", **small_drive(), scan=scan, scan_mount=(0.5, 0.0, 0.0))
    assert scan_path(path).is_file() and read_drive(path).view == "scan"
    data = load_demonstrations(path)
    assert data.summary.seen == 2 and data.row_index.tolist() == [0, 1]
    torch.testing.assert_close(data.inputs[0], torch.tensor([0.0, 5.5], dtype=torch.float64))  # mounted 0.5 ahead
    d1 = math.hypot(0.5, 4.0)  # the left return, seen from the reference point
    torch.testing.assert_close(data.inputs[1], torch.tensor([-math.degrees(math.atan2(4.0, 0.5)), d1],
                                                            dtype=torch.float64))  # fmt: skip
    narrow = load_demonstrations(path, RobotConfig(field_of_view_deg=60.0))  # the left return leaves the view
    torch.testing.assert_close(narrow.inputs[1], torch.tensor([0.0, 20.5], dtype=torch.float64))
    assert load_demonstrations(path, RobotConfig(sensor_range=4.0)).summary.seen == 0  # 5.5 and 4.03 beyond


def test_a_scan_side_file_reads_back_bit_for_bit(tmp_path):
    ranges = torch.rand(3, 7, dtype=torch.float64) * 10 + 0.2
    ranges[1, 3] = math.inf
    ranges[2, 0] = math.nan
    scan = LaserScan(ranges, -1.0, 1 / 3, 0.1, 12.0)
    drive = read_drive(write_drive(tmp_path / "r.csv", **small_drive(), scan=scan, scan_mount=(0.1, -0.2, 0.3)))
    assert torch.equal(drive.scan.ranges.nan_to_num(-1.0), ranges.nan_to_num(-1.0))
    assert (drive.scan.angle_min, drive.scan.angle_increment, drive.scan.range_min, drive.scan.range_max) == (
        -1.0, 1 / 3, 0.1, 12.0)  # fmt: skip
    assert drive.scan_mount == (0.1, -0.2, 0.3)


def bad_npz(tmp_path, **change):
    arrays = dict(ranges=np.ones((3, 4)), angle_min=-1.0, angle_increment=0.5, range_min=0.0, range_max=10.0,
                  t=np.arange(3) * 0.1) | change  # fmt: skip
    arrays = {k: v for k, v in arrays.items() if v is not None}
    pd.DataFrame({k: np.broadcast_to(v, 3) for k, v in small_drive().items()}).to_csv(tmp_path / "d.csv", index=False)
    np.savez(tmp_path / "d.scan.npz", **arrays)
    return tmp_path / "d.csv"


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(ranges=np.ones((2, 4))), r"d.scan.npz: key 'ranges': 2 scans for the drive's 3 rows"),
        (dict(angle_increment=None), r"d.scan.npz: missing key 'angle_increment'"),
        (dict(ranges=np.ones(3)), r"key 'ranges': expected a \(T, B\) float array"),
        (dict(ranges=-np.ones((3, 4))), r"key 'ranges': row 1, beam 0: a range >= 0 expected, got -1"),
        (dict(t=np.array([0.0, 0.1, 0.3])), r"key 't': row 3: scan time 0.3 s, but the drive's t is"),
        (dict(angle_increment=-0.5), r"d.scan.npz: LaserScan: angle_increment must be > 0"),
        (dict(range_min=np.array([0.0, 1.0])), r"key 'range_min': expected one number"),
    ],
)
def test_a_bad_scan_file_names_file_and_key(tmp_path, change, message):
    with pytest.raises(DriveFileError, match=message):
        read_drive(bad_npz(tmp_path, **change))


def test_a_scan_file_that_is_no_npz(tmp_path):
    path = bad_npz(tmp_path)
    scan_path(path).write_bytes(b"garbage")
    with pytest.raises(DriveFileError, match=r"d.scan.npz: cannot be read as a .npz scan file"):
        read_drive(path)


# --- sensor columns: what is refused ------------------------------------------------------------------------


@pytest.mark.parametrize(
    "cells, message",
    [
        ({"theta_obs": ["", "10", ""], "d_obs": ["", "3", "4"]},
         r"row 3 \(line 4\), column 'theta_obs': theta_obs and d_obs must be both empty"),
        ({"theta_obs": ["", "200", ""], "d_obs": ["", "3", ""]},
         r"row 2 \(line 3\), column 'theta_obs': 200 is not a bearing in degrees"),
        ({"theta_obs": ["", "20", ""], "d_obs": ["", "-1", ""]},
         r"row 2 \(line 3\), column 'd_obs': a distance in \[0, 1e6\] units was expected, got -1"),
        ({"theta_obs": ["", "x", ""], "d_obs": ["", "1", ""]},
         r"column 'theta_obs': expected a finite number, or an empty cell where nothing is in view, got 'x'"),
        ({"theta_obs": ["", "1", ""]}, r"missing column\(s\) 'd_obs'"),
        ({}, r"missing column\(s\) 'obstacle_x', 'obstacle_y', 'obstacle_r'; .* or a scan side file d.scan.npz"),
    ],
)  # fmt: skip
def test_bad_sensor_columns_name_row_and_column(tmp_path, cells, message):
    frame = pd.DataFrame({k: np.broadcast_to(v, 3) for k, v in small_drive().items()} | cells)
    frame.to_csv(tmp_path / "d.csv", index=False)
    with pytest.raises(DriveFileError, match=message):
        read_drive(tmp_path / "d.csv")


def test_columns_and_a_scan_together_are_refused(tmp_path):
    path = bad_npz(tmp_path)
    frame = pd.read_csv(path).assign(theta_obs=1.0, d_obs=2.0)
    frame.to_csv(path, index=False)
    with pytest.raises(DriveFileError, match=r"both sensor columns \(theta_obs, d_obs\) and a scan side file"):
        read_drive(path)


# --- the steering limit --------------------------------------------------------------------------------------


def test_the_recorded_steering_limit_judges_saturation(tmp_path):
    """A robot that steers up to 40 deg: with phi_max recorded, a 35-deg step is an exact label; without, it is
    beyond the run's 30 deg, counts as saturated, and the drive is named in a warning."""
    n = 10
    phi = np.radians(np.r_[np.full(5, 35.0), np.full(5, 10.0)])
    common = dict(small_drive(n), phi=phi, theta_obs=np.full(n, -20.0), d_obs=np.full(n, 5.0))
    write_drive(tmp_path / "with" / "a.csv", **common, phi_max=math.radians(40))
    write_drive(tmp_path / "without" / "a.csv", **common)
    assert read_drive(tmp_path / "with" / "a.csv").phi_max == pytest.approx(math.radians(40))
    labelled = load_demonstrations(tmp_path / "with")
    assert labelled.summary.samples == 10 and labelled.summary.saturated == 0
    # the label is the law's inverse: heading error phi / k_phi off the attraction (goal straight ahead)
    torch.testing.assert_close(labelled.targets[0, 0], torch.tensor(-35.0 / CFG.k_phi, dtype=torch.float64))
    unlabelled = load_demonstrations(tmp_path / "without")
    assert unlabelled.summary.samples == 5 and unlabelled.summary.beyond_limit == 5
    assert [level for level, _ in labelled.summary.notes()] == [logging.INFO]  # only: no geometry
    ((level, warning), _) = unlabelled.summary.notes()
    assert level == logging.WARNING and "a.csv (5 of 10 rows beyond 30 deg, --robot-phi-max-deg)" in warning
    assert "5 rows beyond the steering limit" in str(unlabelled.summary)


def test_a_steering_limit_in_degrees_is_refused(tmp_path):
    with pytest.raises(DriveFileError, match=r"column 'phi_max': 30 is not an angle in radians"):
        write_drive(tmp_path / "a.csv", **small_drive(), theta_obs=1.0, d_obs=2.0, phi_max=30.0)
    assert not (tmp_path / "a.csv").exists()


def test_todays_drives_load_unchanged():
    """The shipped drives: the documented counts, and inputs computed here from the raw columns."""
    data = load_demonstrations(DEMOS)
    assert str(data.summary).startswith("40 drives, 37924 rows: 14523 samples")
    assert data.has_geometry is None and data.summary.beyond_limit == 0
    drive = read_drives(DEMOS)[7]
    raw = pd.read_csv(drive.path)
    dx, dy = raw.obstacle_x - raw.x, raw.obstacle_y - raw.y
    bearing = np.remainder(np.arctan2(dy, dx) - raw.theta + math.pi, 2 * math.pi) - math.pi
    theta_obs, d_obs = -np.degrees(bearing), np.hypot(dx, dy) - raw.obstacle_r
    rows = data.row_index[data.drive_index == 7].numpy()
    got = data.inputs[data.drive_index == 7].numpy()
    np.testing.assert_allclose(got[:, 0], theta_obs.to_numpy()[rows], atol=1e-9)
    np.testing.assert_allclose(got[:, 1], d_obs.to_numpy()[rows], atol=1e-9)


def test_a_stale_side_file_is_not_taken_for_a_new_drives_scan(tmp_path):
    path = bad_npz(tmp_path)  # d.csv with d.scan.npz beside it
    with pytest.raises(DriveFileError, match=r"d.scan.npz lies beside it and would be read as this drive's scan"):
        write_drive(path, **small_drive(), theta_obs=1.0, d_obs=2.0)


def test_the_check_command_prints_the_notes(worlds, capsys):
    from neurofuzzy.world.drives import main

    assert main([str(worlds / "sensor")]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("6 drives, ") and out[1].startswith("6 of the 6 drives hold no obstacle geometry")


def test_long_scans_are_perceived_in_chunks(tmp_path, monkeypatch):
    from neurofuzzy.world import demonstrations
    from neurofuzzy.world.laser_scan import perceive_scan

    ranges = (torch.rand(7, 19, generator=torch.Generator().manual_seed(1)) * 40).to(torch.float32)  # some beyond 30
    scan = LaserScan(ranges, -math.pi / 2, math.pi / 18, 0.0, 50.0)
    drive = read_drive(write_drive(tmp_path / "c.csv", **small_drive(7), scan=scan, scan_mount=(0.3, 0.1, 0.05)))
    assert drive.scan.ranges.dtype == torch.float32  # kept as stored
    monkeypatch.setattr(demonstrations, "SCAN_CHUNK", 3)
    chunked = demonstrations.perceive_drive(drive)
    whole = perceive_scan(scan, 90.0, 30.0, 0.3, 0.1, 0.05)
    assert chunked.theta_obs.dtype == torch.float64 and chunked.seen.dtype == torch.bool
    assert torch.equal(chunked.seen, whole.seen) and bool(whole.seen.any())
    torch.testing.assert_close(chunked.d_obs, whole.d_obs.double(), rtol=0, atol=1e-5)
    torch.testing.assert_close(chunked.theta_obs, whole.theta_obs.double(), rtol=0, atol=1e-4)
