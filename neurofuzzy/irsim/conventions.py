"""Every convention between IR-SIM 2.12 and neurofuzzy, in one place; each item was a trap once.

Each item: what IR-SIM does / what we do / how it is handled here.

- **Pose.** The ``acker`` state ``[x, y, theta, psi]`` is the **rear axle** (psi: the steering angle applied
  last) / our eq. 1 moves the reference point exactly as the rear axle of a bicycle model / :func:`law_pose` and
  :func:`rear_pose`: the law's point is the rear axle plus ``law_offset`` along theta (default 0: the same point).
- **Steering lag.** In ``steer`` mode the heading update uses psi, the *previous* step's command, then sets
  psi := the new command / our phi_t acts in step t / ``lag="native"`` keeps IR-SIM's and records psi as the
  applied angle; ``lag="compensate"`` writes the command into psi first (:func:`compensate_lag`).
- **Integration.** Explicit Euler, ``x += v cos(theta) dt``, ``theta += v tan(psi) / l dt`` / the exact arc of
  the step / not converted: the parity check measures it (docs/irsim.md).
- **Steering limit.** ``vel_max`` defaults to ``[1, 1]``, i.e. +-1 rad / +-30 deg / :func:`robot_yaml` writes
  +-phi_max, the bridge clips to it, :func:`robot_problems` names a world whose limit differs.
- **Wheelbase.** ``kinematics.wheelbase``, else the shape's, else **1.0** / 2.0 (turning radius 3.46) /
  :func:`robot_yaml` names it; :func:`robot_problems` warns when a world's differs.
- **Beam angles.** Counter-clockwise positive / theta_obs negative = left / ``perceive_scan``:
  theta_obs = -degrees(bearing).
- **No return.** ``range_max`` with ``valid`` False / ``inf`` / :func:`scan_from_message`.
- **In place.** ``scan["ranges"]`` and ``scan["valid"]`` are the sensor's arrays, rewritten each step /
  :func:`scan_from_message` copies both at once.
- **LiDAR mount.** ``offset [x, y, yaw]`` from the rear axle / from the law's point / :func:`lidar_mount`.
- **Arrival.** The rear axle, distance ``<`` ``goal_threshold`` (default **0.1**) / the law's point, distance
  ``<=`` goal_tolerance (1.0) / the bridge decides at the law's point; :func:`robot_yaml` writes the threshold too.
- **Collision.** The body's shapely geometry intersects an obstacle after the step (not swept) / d_obs <
  robot_radius / IR-SIM's flag is the outcome.
- **Circles.** ``Point.buffer(r)``, a 64-gon inside the circle (at most 0.12 % of r short) / an exact disc / --.
- **An obstacle's frame.** Its shape (a circle's ``center``, a polygon's or linestring's ``vertices``) is placed
  by its ``state`` ``[x, y, theta]``, which defaults to **[1, 1, 0]** when absent / world coordinates / every
  obstacle we write has an explicit ``state`` (``[0, 0, 0]`` for polygons and walls), and
  :func:`neurofuzzy.irsim.worlds.world_scenario` reads a world without one as IR-SIM does. (Our benchmark worlds
  had none before 2026-12-17: IR-SIM drew their polygons and walls 1 unit off in x and in y.)
- **Step order.** Every object moves, then the sensors, then collision and arrival / the same.

Units are ours (units, s, rad; the fuzzy variables in degrees). Nothing here imports IR-SIM: the functions take
its objects (a robot, a scan dict) and plain numbers.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from neurofuzzy.world.body import BodyBox
from neurofuzzy.world.laser_scan import LaserScan, perceive_scan
from neurofuzzy.world.navigation import DEFAULT_CONFIG, Perception, RobotConfig

#: A point-sized body is a circle of this radius around the rear axle (IR-SIM needs a shape), units.
POINT_BODY_RADIUS = 1e-3
#: Beams of the LiDAR :func:`robot_yaml` mounts (1 deg apart over +-90 deg).
DEFAULT_BEAMS = 181
#: The two lag modes of the bridge.
LAG_MODES = ("native", "compensate")


@dataclass(frozen=True)
class Car:
    """The car IR-SIM drives: its body relative to the rear axle and where the law and the LiDAR sit.

    Args:
        length, width: body rectangle, units (the issue's 2.6 x 1.2 car by default).
        rear_overhang: how far the body reaches behind the rear axle, units (0.3: with the wheelbase 2.0 the
            front overhang is 0.3 too).
        point: a point-sized body instead (a circle of :data:`POINT_BODY_RADIUS`), for parity with our point robot.
        law_offset: the point the navigation law steers and perceives from, units ahead of the rear axle (0: the
            rear axle, where IR-SIM's ``acker`` moves exactly as our eq. 1; the wheelbase: the front axle).
        lidar_x, lidar_y, lidar_yaw: the LiDAR's mount relative to the rear axle, units and rad (``lidar_x``
            None: at the law's point).
        beams: LiDAR beams over the field of view.
        lidar: mount the LiDAR (False: none, for exact sensing; IR-SIM's ray casting is most of its step's cost).
    """

    length: float = 2.6
    width: float = 1.2
    rear_overhang: float = 0.3
    point: bool = False
    law_offset: float = 0.0
    lidar_x: float | None = None
    lidar_y: float = 0.0
    lidar_yaw: float = 0.0
    beams: int = DEFAULT_BEAMS
    lidar: bool = True

    def __post_init__(self) -> None:
        if not self.point and (self.length <= 0 or self.width <= 0 or not 0 <= self.rear_overhang < self.length):
            raise ValueError(f"Car: need length, width > 0 and 0 <= rear_overhang < length, got {self}")
        if self.beams < 2:
            raise ValueError(f"Car: need at least 2 beams, got {self.beams}")

    def body_vertices(self) -> list[list[float]]:
        """The body rectangle counter-clockwise, ``[[x, y], ...]`` in the rear axle's frame, units."""
        back, front, half = -self.rear_overhang, self.length - self.rear_overhang, self.width / 2
        return [[back, -half], [front, -half], [front, half], [back, half]]

    def shape_yaml(self) -> dict[str, Any]:
        """IR-SIM's ``shape`` of the robot (a polygon about the rear axle, or the point-sized circle)."""
        if self.point:
            return {"name": "circle", "radius": POINT_BODY_RADIUS}
        return {"name": "polygon", "vertices": self.body_vertices()}

    def lidar_offset(self) -> list[float]:
        """The LiDAR's ``offset [x, y, yaw]`` from the rear axle (units, units, rad)."""
        x = self.law_offset if self.lidar_x is None else self.lidar_x
        return [float(x), float(self.lidar_y), float(self.lidar_yaw)]


#: The issue's car (2.6 x 1.2, rear overhang 0.3), the law and the LiDAR at the rear axle.
DEFAULT_CAR = Car()
#: The point robot of the paper with exact sensing, for parity (no LiDAR).
POINT_CAR = Car(point=True, lidar=False)


def rear_pose(x: float, y: float, theta: float, law_offset: float) -> tuple[float, float, float]:
    """IR-SIM's rear-axle pose for the law's point ``(x, y, theta)`` (units, rad)."""
    return x - law_offset * math.cos(theta), y - law_offset * math.sin(theta), theta


def law_pose(state: np.ndarray, law_offset: float) -> tuple[float, float, float]:
    """The law's point ``(x, y, theta)`` from IR-SIM's ``acker`` state ``(4, 1)`` (rear axle, units and rad)."""
    xr, yr, theta = float(state[0, 0]), float(state[1, 0]), float(state[2, 0])
    return xr + law_offset * math.cos(theta), yr + law_offset * math.sin(theta), theta


def robot_yaml(
    start: tuple[float, float, float],
    goal: tuple[float, float],
    car: Car = DEFAULT_CAR,
    config: RobotConfig = DEFAULT_CONFIG,
) -> dict[str, Any]:
    """IR-SIM's ``robot`` entry for a run from the law's point ``start (x, y, theta)`` to ``goal (x, y)``.

    Every value that IR-SIM would otherwise default is written: the wheelbase (else 1.0), the steering limit
    +-phi_max (else +-1 rad), the speed range, the arrival threshold (else 0.1) and the LiDAR (181 beams over
    the field of view, range = sensor_range).
    """
    xr, yr, theta = rear_pose(*start, car.law_offset)
    fov = math.radians(2 * config.field_of_view_deg)
    lidar = {"name": "lidar2d", "range_min": 0.0, "range_max": float(config.sensor_range), "angle_range": fov,
             "number": int(car.beams), "offset": car.lidar_offset()}  # fmt: skip
    return {
        "kinematics": {"name": "acker", "mode": "steer", "wheelbase": float(config.wheelbase)},
        "shape": car.shape_yaml(),
        "state": [float(xr), float(yr), float(theta), 0.0],
        "goal": [float(goal[0]), float(goal[1]), 0.0],
        "goal_threshold": float(config.goal_tolerance),
        "vel_min": [-float(config.speed), -config.phi_max],
        "vel_max": [float(config.speed), config.phi_max],
        "sensors": [lidar] if car.lidar else [],
    }


def action(phi: float, config: RobotConfig = DEFAULT_CONFIG) -> np.ndarray:
    """IR-SIM's ``acker`` command ``[[v], [phi]]`` (units/s, rad; positive phi turns left, as ours)."""
    return np.array([[float(config.speed)], [float(phi)]])


def compensate_lag(robot: Any, phi: float) -> None:
    """Write ``phi`` into the robot's steering state, so that the coming step's heading update uses it (IR-SIM's
    ``steer`` mode would use the previous command: a one-step lag)."""
    robot.state[3, 0] = float(phi)


def applied_steering(robot: Any) -> float:
    """The steering angle (rad) the coming step turns the heading with: the robot's steering state."""
    return float(robot.state[3, 0])


def scan_from_message(message: Mapping[str, Any], dtype: torch.dtype = torch.float64) -> LaserScan:
    """Our :class:`~neurofuzzy.world.laser_scan.LaserScan` from IR-SIM's ``get_lidar_scan()``: ranges and the
    ``valid`` mask copied at once (IR-SIM rewrites them in place each step), invalid beams set to ``inf`` (IR-SIM
    reports a beam that hits nothing as ``range_max`` with ``valid`` False)."""
    scan = LaserScan.from_message(message, dtype=dtype)
    valid = message.get("valid")
    if valid is None:
        return scan
    valid = torch.as_tensor(np.array(valid, dtype=bool, copy=True))
    return LaserScan(torch.where(valid, scan.ranges, torch.inf), scan.angle_min, scan.angle_increment,
                     scan.range_min, scan.range_max)  # fmt: skip


def lidar_mount(robot: Any, law_offset: float) -> tuple[float, float, float]:
    """The first LiDAR's mount relative to the law's point (units, units, rad); ValueError without a LiDAR."""
    lidar = next((s for s in getattr(robot, "sensors", []) if getattr(s, "sensor_type", "") == "lidar2d"), None)
    if lidar is None:
        raise ValueError("the robot has no lidar2d sensor (LiDAR sensing needs one; or use exact sensing)")
    off = np.asarray(lidar.offset, dtype=float).reshape(-1)
    return float(off[0]) - law_offset, float(off[1]), float(off[2]) if off.size > 2 else 0.0


def body_box_of(robot: Any, law_offset: float) -> BodyBox:
    """The IR-SIM robot's body as a box in the law's frame (``--d-obs-from body``): the bounding rectangle of its
    geometry at the current pose, turned into the rear axle's frame and moved back by ``law_offset`` (a circle:
    its centre, rounded by its radius)."""
    import shapely

    xr, yr, th = (float(v) for v in np.asarray(robot.state, dtype=float).reshape(-1)[:3])
    g = robot.geometry
    c, s = math.cos(th), math.sin(th)
    if getattr(robot, "shape", None) == "circle":
        p = g.centroid
        ux, uy = (p.x - xr) * c + (p.y - yr) * s, -(p.x - xr) * s + (p.y - yr) * c
        return BodyBox(ux - law_offset, uy, 0.0, 0.0, float(robot.radius))
    xy = shapely.get_coordinates(g)
    ux, uy = (xy[:, 0] - xr) * c + (xy[:, 1] - yr) * s, -(xy[:, 0] - xr) * s + (xy[:, 1] - yr) * c
    return BodyBox((ux.max() + ux.min()) / 2 - law_offset, (uy.max() + uy.min()) / 2, (ux.max() - ux.min()) / 2,
                   (uy.max() - uy.min()) / 2, 0.0)  # fmt: skip


def scan_perception(
    message: Mapping[str, Any],
    mount: tuple[float, float, float],
    config: RobotConfig = DEFAULT_CONFIG,
    body: BodyBox | None = None,
) -> Perception:
    """theta_obs (deg, the paper's sign), d_obs (units) and seen, each ``(1,)``, from IR-SIM's scan dict: the
    nearest valid return in view of the law's point (``mount`` from :func:`lidar_mount`); with ``body``
    (:func:`body_box_of`), the return nearest to the body and d_obs from the body."""
    scan = scan_from_message(message)
    scan = LaserScan(scan.ranges.unsqueeze(0), scan.angle_min, scan.angle_increment, scan.range_min, scan.range_max)
    return perceive_scan(scan, config.field_of_view_deg, config.sensor_range, *mount, body)


def robot_problems(robot: Any, config: RobotConfig = DEFAULT_CONFIG) -> list[str]:
    """What in a world's robot differs from the robot our controllers were trained for (one line each)."""
    problems = []
    kf = getattr(robot, "kf", None)
    if getattr(kf, "name", None) != "acker" or getattr(kf, "mode", "steer") != "steer":
        problems.append(f"the robot's kinematics is {getattr(kf, 'name', None)!r}, not acker in steer mode")
        return problems
    if not math.isclose(kf.wheelbase, config.wheelbase, rel_tol=1e-9):
        problems.append(f"the robot's wheelbase is {kf.wheelbase:g} (IR-SIM uses 1.0 when the kinematics does not "
                        f"name it), the controllers were trained with {config.wheelbase:g}")  # fmt: skip
    vmax = np.asarray(robot.vel_max, dtype=float).reshape(-1)
    vmin = np.asarray(robot.vel_min, dtype=float).reshape(-1)
    limit = min(vmax[1], -vmin[1])
    if not math.isclose(limit, config.phi_max, rel_tol=1e-6):
        how = "the bridge clips to" if limit > config.phi_max else "narrower than"
        problems.append(f"the world's steering limit is +-{math.degrees(limit):.1f} deg (IR-SIM's default is +-1 rad); "
                        f"{how} +-{config.phi_max_deg:g} deg")  # fmt: skip
    if vmax[0] < config.speed - 1e-9:
        problems.append(f"the world caps the speed at {vmax[0]:g} < {config.speed:g}")
    return problems
