"""ROS 2 bags (MCAP) → drive files: what a real robot records, time-aligned into one row per scan.

``python -m neurofuzzy.world.bags BAG.mcap --out DRIVE.csv`` reads, without a ROS install (the optional extra
``ros``: ``mcap`` + ``mcap-ros2-support``):

===================  ===========================================  ==================================================
topic (option)       message                                      what the drive takes
===================  ===========================================  ==================================================
``/scan``            ``sensor_msgs/LaserScan``                    one row per scan; the scan goes to the side file
``/odom``            ``nav_msgs/Odometry``                        x, y, heading (yaw of the orientation) and v
                                                                  (``twist.linear.x``), interpolated at the scan time
``/drive``, ``/cmd`` ``ackermann_msgs/AckermannDriveStamped``     phi: the latest command at or before the scan time
                     (or ``AckermannDrive``; a ``Twist`` /        (a ``Twist``'s phi = atan(l ω / v), which needs
                     ``TwistStamped`` with ``--wheelbase``)       ``--wheelbase``)
===================  ===========================================  ==================================================

Times are the messages' ``header.stamp`` (the log time where a message has no header or a zero stamp); the
drive's ``t`` starts at 0 at its first row. Rows before the first command or outside the odometry's time span,
and rows where the robot stands or reverses (``v <= --min-speed``), are left out and counted. The goal is
``--goal X Y``, else the drive's last position; ``--phi-max-deg`` stores the robot's steering limit with the
drive (column ``phi_max``); ``--scan-mount-x/-y/-yaw-deg`` is the sensor's pose in the odometry's body frame
(the reference point), stored in the side file. Odometry's pose is taken as the reference point's
(``base_link`` at the rear axle of a car-like robot).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from neurofuzzy.extras import MissingExtraError, require
from neurofuzzy.world.drive_files import DriveFileError, write_drive
from neurofuzzy.world.laser_scan import LaserScan

#: Command topics tried, in order, when none is given.
COMMAND_TOPICS = ("/drive", "/cmd", "/ackermann_cmd", "/cmd_vel")


class BagError(ValueError):
    """A bag that cannot become a drive; the message names the bag and the topic."""


@dataclass(frozen=True)
class BagDrive:
    """A drive read from a bag: per-row columns ``(T,)`` float64 (``t`` s from the first row, ``x, y`` units,
    ``theta, phi`` rad, ``v`` units/s), the goal, the scans ``(T, B)`` and what was left out."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    phi: np.ndarray
    v: np.ndarray
    goal: tuple[float, float]
    scan: LaserScan
    command_topic: str
    left_out: dict[str, int]

    def __len__(self) -> int:
        return len(self.t)


def _stamp(message: Any, log_time_ns: int) -> int:
    """The message's header stamp in integer nanoseconds (exact: float seconds since 1970 keep only ~0.2 us),
    else its log time."""
    header = getattr(message, "header", None)
    if header is not None:
        ns = int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)
        if ns > 0:
            return ns
    return int(log_time_ns)


def _yaw(q: Any) -> float:
    """Heading (rad) of a quaternion: the rotation about z (REP 103)."""
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


def _messages(path: Path, topics: Sequence[str]) -> tuple[dict[str, list[tuple[int, Any]]], set[str]]:
    """``{topic: [(time ns, message), ...]}`` for ``topics``, in time order, and every topic of the bag."""
    make_reader = require("mcap.reader", "ros", "reading ROS 2 bags").make_reader
    DecoderFactory = require("mcap_ros2.decoder", "ros", "reading ROS 2 bags").DecoderFactory  # noqa: N806
    out: dict[str, list[tuple[int, Any]]] = {t: [] for t in topics}
    try:
        with open(path, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            summary = reader.get_summary()
            present = {c.topic for c in summary.channels.values()} if summary is not None else set()
            wanted = [t for t in topics if t in present] if summary is not None else list(topics)
            if wanted:
                for _, channel, message, decoded in reader.iter_decoded_messages(topics=wanted):
                    out[channel.topic].append((_stamp(decoded, message.log_time), decoded))
    except BagError:
        raise
    except Exception as error:  # mcap raises its own errors, struct and EOF errors for a damaged file
        raise BagError(f"{path}: cannot be read as an MCAP bag: {error}") from None
    for series in out.values():
        series.sort(key=lambda item: item[0])
    return out, present if summary is not None else set(topics)


def _scans(path: Path, topic: str, series: list[tuple[int, Any]]) -> tuple[np.ndarray, np.ndarray, LaserScan]:
    """Times ``(N,)`` int64 ns, ranges ``(N, B)`` float32 (beams counter-clockwise) and the scan geometry."""
    first = series[0][1]
    n_beams = len(first.ranges)
    increment = float(first.angle_increment)
    geometry = (float(first.angle_min), increment, float(first.range_min), float(first.range_max))
    rows = []
    for i, (_, m) in enumerate(series):
        if len(m.ranges) != n_beams:
            raise BagError(f"{path}: topic {topic}: scan {i + 1} has {len(m.ranges)} beams, the first {n_beams} (one "
                           "geometry per drive expected)")  # fmt: skip
        if (float(m.angle_min), float(m.angle_increment)) != geometry[:2]:
            raise BagError(f"{path}: topic {topic}: scan {i + 1} changes angle_min / angle_increment")
        rows.append(np.asarray(m.ranges, dtype=np.float32))
    ranges = np.stack(rows)
    angle_min = geometry[0]
    if increment < 0:  # a clockwise scanner: the same beams, listed counter-clockwise
        ranges, angle_min, increment = ranges[:, ::-1].copy(), angle_min + (n_beams - 1) * increment, -increment
    try:
        scan = LaserScan(torch.from_numpy(ranges), angle_min, increment, geometry[2], geometry[3])
    except ValueError as error:
        raise BagError(f"{path}: topic {topic}: {error}") from None
    return np.array([s for s, _ in series], dtype=np.int64), ranges, scan


def _steering(message: Any, speed: float, wheelbase: float | None, where: str) -> float:
    """The steering angle (rad) of one command message."""
    drive = getattr(message, "drive", message)
    if hasattr(drive, "steering_angle"):
        return float(drive.steering_angle)
    twist = getattr(message, "twist", message)
    if hasattr(twist, "angular"):
        if wheelbase is None:
            raise BagError(f"{where}: a Twist command needs --wheelbase to become a steering angle")
        return math.atan2(wheelbase * float(twist.angular.z), max(speed, 1e-9))
    raise BagError(f"{where}: expected an ackermann_msgs AckermannDrive(Stamped) or a geometry_msgs Twist(Stamped)")


def read_bag(
    path: str | os.PathLike,
    *,
    scan_topic: str = "/scan",
    odom_topic: str = "/odom",
    command_topic: str | None = None,
    goal: tuple[float, float] | None = None,
    wheelbase: float | None = None,
    min_speed: float = 0.05,
) -> BagDrive:
    """The drive recorded in an MCAP bag: one row per scan, time-aligned (see the module docstring).

    Raises:
        BagError: the bag cannot be read, a topic is missing or empty, or no row is left.
        MissingExtraError: the extra ``ros`` (mcap, mcap-ros2-support) is not installed.
    """
    path = Path(path)
    candidates = [command_topic] if command_topic else list(COMMAND_TOPICS)
    series, present = _messages(path, [scan_topic, odom_topic, *candidates])
    for topic in (scan_topic, odom_topic, *([command_topic] if command_topic else [])):
        if not series[topic]:
            why = "holds no message" if topic in present else "is not in the bag"
            raise BagError(f"{path}: topic {topic} {why} (topics: {', '.join(sorted(present)) or 'none'})")
    command = next((c for c in candidates if series[c]), None)
    if command is None:
        raise BagError(f"{path}: no steering command: none of {', '.join(candidates)} holds a message (topics: "
                       f"{', '.join(sorted(present)) or 'none'}); name it with --command-topic")  # fmt: skip
    ns_scan, _, scan = _scans(path, scan_topic, series[scan_topic])
    t0 = int(ns_scan[0])

    def seconds(ns: Sequence[int]) -> np.ndarray:  # from the first scan; exact differences of integers
        return (np.asarray(ns, dtype=np.int64) - t0) * 1e-9

    t_scan = seconds(ns_scan)
    odom = series[odom_topic]
    t_odom = seconds([s for s, _ in odom])
    ox = np.array([m.pose.pose.position.x for _, m in odom])
    oy = np.array([m.pose.pose.position.y for _, m in odom])
    oyaw = np.unwrap(np.array([_yaw(m.pose.pose.orientation) for _, m in odom]))
    ov = np.array([m.twist.twist.linear.x for _, m in odom])
    t_cmd = seconds([s for s, _ in series[command]])
    inside = (t_scan >= t_odom[0]) & (t_scan <= t_odom[-1])
    commanded = t_scan >= t_cmd[0]
    x, y = np.interp(t_scan, t_odom, ox), np.interp(t_scan, t_odom, oy)
    theta = np.remainder(np.interp(t_scan, t_odom, oyaw) + math.pi, 2 * math.pi) - math.pi
    v = np.interp(t_scan, t_odom, ov)
    moving = v > min_speed
    keep = inside & commanded & moving
    if not keep.any():
        raise BagError(f"{path}: no scan lies within the odometry and after the first command with the robot moving "
                       f"(v > {min_speed:g}); nothing to write")  # fmt: skip
    held = np.searchsorted(t_cmd, t_scan, side="right") - 1  # the command in force at each scan
    phi = np.array([_steering(series[command][max(k, 0)][1], float(s), wheelbase, f"{path}: topic {command}")
                    for k, s in zip(held[keep], v[keep], strict=True)])  # fmt: skip
    rows = np.flatnonzero(keep)
    t = t_scan[rows] - t_scan[rows[0]]
    if (dup := np.flatnonzero(np.diff(t) <= 0)).size:
        raise BagError(f"{path}: topic {scan_topic}: scans {rows[dup[0]] + 1} and {rows[dup[0] + 1] + 1} have the "
                       "same time; a drive's t must increase")  # fmt: skip
    end = (float(x[rows[-1]]), float(y[rows[-1]]))
    kept = LaserScan(scan.ranges[torch.from_numpy(rows)], scan.angle_min, scan.angle_increment, scan.range_min,
                     scan.range_max)  # fmt: skip
    left_out = {
        "outside the odometry": int((~inside).sum()),
        "before the first command": int((inside & ~commanded).sum()),
        "standing or reversing (v <= min speed)": int((inside & commanded & ~moving).sum()),
    }
    return BagDrive(t, x[rows], y[rows], theta[rows], phi, v[rows], goal if goal is not None else end, kept, command,
                    left_out)  # fmt: skip


def write_bag_drive(
    drive: BagDrive,
    out: str | os.PathLike,
    *,
    phi_max: float | None = None,
    scan_mount: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> Path:
    """Write a bag's drive as a drive file and its scan side file ``<stem>.scan.npz`` (both atomically).
    ``phi_max`` (rad) is the robot's steering limit; ``scan_mount`` ``(x, y, yaw)`` units, units, rad."""
    return write_drive(out, t=drive.t, x=drive.x, y=drive.y, theta=drive.theta, phi=drive.phi, v=drive.v,
                       goal_x=drive.goal[0], goal_y=drive.goal[1], phi_max=phi_max, scan=drive.scan,
                       scan_mount=scan_mount)  # fmt: skip


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m neurofuzzy.world.bags BAG.mcap --out DRIVE.csv``: a ROS 2 bag as a drive file (+ .scan.npz)."""
    import argparse

    p = argparse.ArgumentParser(prog="python -m neurofuzzy.world.bags", description=main.__doc__)
    p.add_argument("bag", help="a ROS 2 bag in MCAP format")
    p.add_argument("--out", required=True, help="the drive file to write (its scan goes to <stem>.scan.npz)")
    p.add_argument("--scan-topic", default="/scan", help="sensor_msgs/LaserScan topic")
    p.add_argument("--odom-topic", default="/odom", help="nav_msgs/Odometry topic")
    p.add_argument(
        "--command-topic",
        default=None,
        help=f"steering command topic (default: the first of {', '.join(COMMAND_TOPICS)} in the bag)",
    )
    p.add_argument("--goal", nargs=2, type=float, metavar=("X", "Y"), help="target, units (default: the last pose)")
    p.add_argument("--phi-max-deg", type=float, help="the robot's steering limit, stored with the drive (phi_max)")
    p.add_argument("--wheelbase", type=float, help="l, units: turns a Twist command into a steering angle")
    p.add_argument("--min-speed", type=float, default=0.05, help="rows with v <= this are left out, units/s")
    p.add_argument("--scan-mount-x", type=float, default=0.0, help="sensor position ahead of the reference point")
    p.add_argument("--scan-mount-y", type=float, default=0.0, help="sensor position left of the reference point")
    p.add_argument("--scan-mount-yaw-deg", type=float, default=0.0, help="sensor yaw, deg counter-clockwise")
    a = p.parse_args(argv)  # fmt: skip
    try:
        drive = read_bag(
            a.bag,
            scan_topic=a.scan_topic,
            odom_topic=a.odom_topic,
            command_topic=a.command_topic,
            goal=tuple(a.goal) if a.goal else None,
            wheelbase=a.wheelbase,
            min_speed=a.min_speed,
        )
        mount = (a.scan_mount_x, a.scan_mount_y, math.radians(a.scan_mount_yaw_deg))
        limit = math.radians(a.phi_max_deg) if a.phi_max_deg is not None else None
        out = write_bag_drive(drive, a.out, phi_max=limit, scan_mount=mount)
    except (BagError, DriveFileError, MissingExtraError) as error:
        p.exit(2, f"error: {error}\n")  # fmt: skip
    skipped = ", ".join(f"{n} {why}" for why, n in drive.left_out.items() if n) or "none"
    print(f"wrote {out} ({len(drive)} rows, {drive.scan.n_beams} beams, steering from {drive.command_topic}; scans "
          f"left out: {skipped})")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
