"""ROS 2 bags (MCAP) read back as drive files (neurofuzzy.world.bags): a bag written here, with the message
definitions as text, becomes the drive it was made from."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest
import torch

pytest.importorskip("mcap_ros2.writer")

from mcap_ros2.writer import Writer  # noqa: E402

from neurofuzzy.world import bags  # noqa: E402
from neurofuzzy.world.drives import load_demonstrations, read_drive  # noqa: E402

SEP = "=" * 80 + "\n"
HEADER = (SEP + "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
          + SEP + "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n")  # fmt: skip
LASER_SCAN = (
    "std_msgs/Header header\nfloat32 angle_min\nfloat32 angle_max\nfloat32 angle_increment\nfloat32 time_increment\n"
    "float32 scan_time\nfloat32 range_min\nfloat32 range_max\nfloat32[] ranges\nfloat32[] intensities\n" + HEADER
)
VECTOR = "float64 x\nfloat64 y\nfloat64 z\n"
ODOMETRY = (
    "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\n"
    "geometry_msgs/TwistWithCovariance twist\n" + HEADER
    + SEP + "MSG: geometry_msgs/PoseWithCovariance\nPose pose\nfloat64[36] covariance\n"
    + SEP + "MSG: geometry_msgs/Pose\nPoint position\nQuaternion orientation\n"
    + SEP + "MSG: geometry_msgs/Point\n" + VECTOR
    + SEP + "MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n"
    + SEP + "MSG: geometry_msgs/TwistWithCovariance\nTwist twist\nfloat64[36] covariance\n"
    + SEP + "MSG: geometry_msgs/Twist\nVector3 linear\nVector3 angular\n"
    + SEP + "MSG: geometry_msgs/Vector3\n" + VECTOR
)  # fmt: skip
ACKERMANN = (
    "std_msgs/Header header\nAckermannDrive drive\n" + HEADER + SEP + "MSG: ackermann_msgs/AckermannDrive\n"
    "float32 steering_angle\nfloat32 steering_angle_velocity\nfloat32 speed\nfloat32 acceleration\nfloat32 jerk\n"
)

T0 = 1_700_000_000 * 10**9  # ns, a plausible wall-clock start
BEAMS, ANGLE_MIN, INCREMENT = 37, -math.pi / 2, math.pi / 36


def stamp(t: float) -> int:
    """ns since 1970 of ``t`` s after T0 (integers: float seconds since 1970 keep only ~0.2 us)."""
    return T0 + round(t * 1e9)


def header(ns: int) -> dict:
    return {"stamp": {"sec": ns // 10**9, "nanosec": ns % 10**9}, "frame_id": "base_link"}


def original_drive(n: int = 25):
    """A made-up drive at 10 Hz: a gentle curve, steering that changes every row (float32 values, as the
    message holds them), scans with some beams without return."""
    rng = np.random.default_rng(3)
    t = np.arange(n) * 0.1
    theta = 0.4 * np.sin(t)  # rad, within [-pi, pi)
    x, y = 2.0 + np.cumsum(np.cos(theta)) * 0.1, -1.0 + np.cumsum(np.sin(theta)) * 0.1
    v = 1.0 + 0.1 * np.cos(t)
    phi = np.float32(0.3) * np.sin(3 * t).astype(np.float32)
    ranges = rng.uniform(0.5, 20.0, (n, BEAMS)).astype(np.float32)
    ranges[rng.random((n, BEAMS)) < 0.2] = np.inf
    return dict(t=t, x=x, y=y, theta=theta, v=v, phi=phi.astype(np.float64), ranges=ranges)


def write_bag(path, d, *, odom_every: float = 1.0, extra_scans_before: int = 0, command_topic: str = "/drive"):
    with open(path, "wb") as f:
        w = Writer(f)
        scan_s = w.register_msgdef("sensor_msgs/msg/LaserScan", LASER_SCAN)
        odom_s = w.register_msgdef("nav_msgs/msg/Odometry", ODOMETRY)
        cmd_s = w.register_msgdef("ackermann_msgs/msg/AckermannDriveStamped", ACKERMANN)
        n = len(d["t"])
        for i in range(-extra_scans_before, n):  # scans before the first command are left out by the reader
            s = stamp(0.1 * i)
            ranges = d["ranges"][max(i, 0)]
            w.write_message("/scan", scan_s, {
                "header": header(s), "angle_min": ANGLE_MIN, "angle_max": ANGLE_MIN + (BEAMS - 1) * INCREMENT,
                "angle_increment": INCREMENT, "time_increment": 0.0, "scan_time": 0.1, "range_min": 0.1,
                "range_max": 25.0, "ranges": ranges.tolist(), "intensities": []}, log_time=s)  # fmt: skip
        for i in range(n):
            s = stamp(d["t"][i] - 0.02)  # the command in force at row i was sent just before its scan
            w.write_message(command_topic, cmd_s, {"header": header(s), "drive": {
                "steering_angle": float(d["phi"][i]), "steering_angle_velocity": 0.0, "speed": 1.0,
                "acceleration": 0.0, "jerk": 0.0}}, log_time=s)  # fmt: skip
        k = np.arange(-2, round((n - 1) / odom_every) + 3) * odom_every  # odometry covers the scans, both sides
        for j in k:
            tj = 0.1 * j
            x, y, th, v = (np.interp(tj, d["t"], d[c], left=None) for c in ("x", "y", "theta", "v"))
            if j < 0 or j > n - 1:  # straight extrapolation keeps interpolation exact in the covered span
                i0 = 0 if j < 0 else n - 1
                x, y, th, v = d["x"][i0], d["y"][i0], d["theta"][i0], d["v"][i0]
            q = {"x": 0.0, "y": 0.0, "z": math.sin(th / 2), "w": math.cos(th / 2)}
            w.write_message("/odom", odom_s, {
                "header": header(stamp(tj)), "child_frame_id": "base_link",
                "pose": {"pose": {"position": {"x": x, "y": y, "z": 0.0}, "orientation": q}, "covariance": [0.0] * 36},
                "twist": {"twist": {"linear": {"x": v, "y": 0.0, "z": 0.0}, "angular": {"x": 0.0, "y": 0.0, "z": 0.0}},
                          "covariance": [0.0] * 36}}, log_time=stamp(tj))  # fmt: skip
        w.finish()
    return path


def test_a_bag_reads_back_as_the_drive_it_was_made_from(tmp_path):
    d = original_drive()
    bag = write_bag(tmp_path / "run.mcap", d, extra_scans_before=3)
    assert bags.main([str(bag), "--out", str(tmp_path / "run.csv"), "--goal", "30", "4", "--phi-max-deg", "35",
                      "--scan-mount-x", "0.25"]) == 0  # fmt: skip
    assert (tmp_path / "run.scan.npz").is_file()
    assert bags.read_bag(bag).left_out == {"outside the odometry": 1, "before the first command": 2,
                                           "standing or reversing (v <= min speed)": 0}  # fmt: skip
    drive = read_drive(tmp_path / "run.csv")
    assert not drive.has_geometry and drive.view == "scan" and len(drive) == len(d["t"])
    np.testing.assert_allclose(drive.t.numpy(), d["t"], atol=1e-9)
    for c in ("x", "y", "theta", "v"):
        np.testing.assert_allclose(getattr(drive, c).numpy(), d[c], atol=1e-9, err_msg=c)
    np.testing.assert_allclose(drive.phi.numpy(), d["phi"], atol=1e-7)  # float32 in the message
    np.testing.assert_array_equal(drive.scan.ranges.numpy(), d["ranges"].astype(np.float64))
    assert drive.scan.angle_min == pytest.approx(ANGLE_MIN, abs=1e-6)
    assert drive.scan.angle_increment == pytest.approx(INCREMENT, abs=1e-6)
    assert drive.scan_mount == (0.25, 0.0, 0.0)
    assert (drive.goal_x, drive.goal_y) == (30.0, 4.0)
    assert drive.phi_max == pytest.approx(math.radians(35))
    # and it trains: the nearest valid return in view is the input of every row with a return ahead
    data = load_demonstrations(tmp_path / "run.csv")
    assert data.summary.rows == len(d["t"]) and data.summary.samples > 0


def test_odometry_is_interpolated_at_the_scan_times(tmp_path):
    """Odometry at a third of the scan rate on a straight line at constant speed: linear interpolation is exact."""
    n = 16
    t = np.arange(n) * 0.1
    d = dict(t=t, x=1.0 + 0.8 * t, y=-0.5 * t, theta=np.full(n, math.atan2(-0.5, 0.8)), v=np.full(n, 0.943),
             phi=np.zeros(n), ranges=np.full((n, BEAMS), np.inf, dtype=np.float32))  # fmt: skip
    bag = write_bag(tmp_path / "line.mcap", d, odom_every=3.0)
    drive = bags.read_bag(bag)
    np.testing.assert_allclose(drive.x, d["x"], atol=1e-9)
    np.testing.assert_allclose(drive.y, d["y"], atol=1e-9)
    assert drive.goal == pytest.approx((d["x"][-1], d["y"][-1]))  # no --goal: the last pose
    assert drive.command_topic == "/drive"


def test_command_topic_is_found_or_named(tmp_path):
    d = original_drive(5)
    bag = write_bag(tmp_path / "cmd.mcap", d, command_topic="/cmd")
    assert bags.read_bag(bag).command_topic == "/cmd"
    with pytest.raises(bags.BagError, match=r"topic /steer is not in the bag \(topics: /cmd, /odom, /scan\)"):
        bags.read_bag(bag, command_topic="/steer")
    with pytest.raises(bags.BagError, match="topic /laser is not in the bag"):
        bags.read_bag(bag, scan_topic="/laser")


def test_a_broken_bag_is_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not an mcap file at all")
    assert pytest.raises(SystemExit, bags.main, [str(bad), "--out", str(tmp_path / "x.csv")]).value.code == 2
    err = capsys.readouterr().err
    assert "bad.mcap: cannot be read as an MCAP bag" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.csv").exists()


def test_without_the_extra_one_line_names_it(tmp_path, monkeypatch, capsys):
    from neurofuzzy.extras import MissingExtraError

    for name in ("mcap", "mcap.reader"):  # None in sys.modules: the import fails as if not installed
        monkeypatch.setitem(sys.modules, name, None)
    with pytest.raises(MissingExtraError, match=r"optional extra 'ros' .*pip install 'neurofuzzy\[ros\]'"):
        bags.read_bag(tmp_path / "any.mcap")
    assert pytest.raises(SystemExit, bags.main, [str(tmp_path / "any.mcap"), "--out", "x.csv"]).value.code == 2
    assert "pip install 'neurofuzzy[ros]'" in capsys.readouterr().err


def test_clockwise_scans_are_listed_counter_clockwise(tmp_path):
    d = original_drive(4)
    scans = [(stamp(0.1 * i), type("Scan", (), {"ranges": d["ranges"][i][::-1].tolist(), "angle_min": -ANGLE_MIN,
              "angle_increment": -INCREMENT, "range_min": 0.1, "range_max": 25.0})()) for i in range(4)]  # fmt: skip
    _, ranges, scan = bags._scans(tmp_path, "/scan", scans)
    np.testing.assert_array_equal(ranges, d["ranges"])
    assert scan.angle_min == pytest.approx(ANGLE_MIN) and scan.angle_increment == pytest.approx(INCREMENT)
    assert torch.is_tensor(scan.ranges)
