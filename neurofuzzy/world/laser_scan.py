"""A 2-D range scan in ROS ``sensor_msgs/LaserScan`` conventions, and what the paper's controller perceives of it.

A scan is what a LiDAR or a sonar ring gives: one range per beam, beams evenly spaced counter-clockwise from
``angle_min`` in the sensor's frame (REP 103: x forward, y left). This module is the one place that turns a scan
into the controller's two inputs, for the simulated sensor, for drives logged by a real robot and for IR-SIM.

==================  ===========  ===========================================================================
field               shape        meaning (ROS LaserScan)
==================  ===========  ===========================================================================
``ranges``          ``(..., B)`` range of each beam, units; ``inf`` = no return, ``nan`` = no measurement
``angle_min``       scalar       angle of beam 0, rad, counter-clockwise positive, sensor frame
``angle_increment`` scalar       angle between neighbouring beams, rad
``range_min``       scalar       returns below it are discarded, units
``range_max``       scalar       returns above it are discarded, units
==================  ===========  ===========================================================================

**In view** means the same as for exact geometry (:func:`neurofuzzy.world.navigation.perceive_scene`): a
surface point within ``sensor_range`` of the reference point and within ``field_of_view_deg`` of its heading.
The sensor may be mounted away from the reference point (``mount_x``, ``mount_y`` in units, ``mount_yaw`` in rad,
in the reference point's frame): each return is moved into that frame first, so θ_obs and d_obs are always the
reference point's, as the navigation law expects. With a body (``--d-obs-from body``) the return in view
nearest to the body wins and d_obs is its distance from the body (θ_obs is still its bearing from the reference
point; :mod:`neurofuzzy.world.body_view`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from neurofuzzy.world.body import BodyBox, body_distance
from neurofuzzy.world.navigation import Perception, theta_obs_from_bearing


@dataclass(frozen=True)
class LaserScan:
    """One scan per robot: ``ranges`` ``(R, B)`` (or ``(B,)`` for one robot), the geometry shared by all."""

    ranges: torch.Tensor
    angle_min: float
    angle_increment: float
    range_min: float = 0.0
    range_max: float = math.inf

    def __post_init__(self) -> None:
        if self.ranges.ndim < 1 or self.ranges.shape[-1] < 1:
            raise ValueError(f"LaserScan: ranges must have at least one beam, got shape {tuple(self.ranges.shape)}")
        if not self.ranges.is_floating_point():
            raise ValueError(f"LaserScan: ranges must be floating point, got {self.ranges.dtype}")
        for name in ("angle_min", "angle_increment", "range_min"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"LaserScan: {name} must be finite, got {getattr(self, name)}")
        if self.angle_increment <= 0:
            raise ValueError(f"LaserScan: angle_increment must be > 0 (beams counter-clockwise), got "
                             f"{self.angle_increment}")  # fmt: skip
        if not 0 <= self.range_min < self.range_max:
            raise ValueError(f"LaserScan: need 0 <= range_min < range_max, got {self.range_min}, {self.range_max}")

    @property
    def n_beams(self) -> int:
        """B, the number of beams."""
        return self.ranges.shape[-1]

    def angles(self) -> torch.Tensor:
        """``(B,)`` beam angles, rad, sensor frame (dtype and device of ``ranges``)."""
        i = torch.arange(self.n_beams, dtype=self.ranges.dtype, device=self.ranges.device)
        return self.angle_min + i * self.angle_increment

    def valid(self) -> torch.Tensor:
        """``(..., B)`` bool: a return ROS counts, finite and within ``[range_min, range_max]``."""
        r = self.ranges
        return torch.isfinite(r) & (r >= self.range_min) & (r <= self.range_max)

    @classmethod
    def from_message(cls, message: Any, dtype: torch.dtype = torch.float64) -> LaserScan:
        """A scan from anything with LaserScan's fields as attributes or keys: a ROS 2 message, a decoded MCAP
        message, a dict (IR-SIM's ``get_lidar_scan()``). The ranges are copied (some producers reuse them)."""

        def field(name: str) -> Any:
            if isinstance(message, Mapping):
                if name not in message:
                    raise ValueError(f"LaserScan: the message has no field {name!r}")
                return message[name]
            if not hasattr(message, name):
                raise ValueError(f"LaserScan: the message has no field {name!r}")
            return getattr(message, name)

        ranges = torch.as_tensor(np.asarray(field("ranges"), dtype=np.float64), dtype=dtype).clone()
        return cls(ranges, float(field("angle_min")), float(field("angle_increment")),
                   float(field("range_min")), float(field("range_max")))  # fmt: skip


def scan_points(
    scan: LaserScan, mount_x: float = 0.0, mount_y: float = 0.0, mount_yaw: float = 0.0
) -> tuple[torch.Tensor, torch.Tensor]:
    """Every beam's return as a point ``(px, py)`` in the reference point's frame, each ``(..., B)`` units;
    invalid beams give ``nan``."""
    a = scan.angles() + mount_yaw  # (B,)
    r = torch.where(scan.valid(), scan.ranges, torch.nan)  # (..., B)
    return mount_x + r * torch.cos(a), mount_y + r * torch.sin(a)


def perceive_scan(
    scan: LaserScan,
    field_of_view_deg: float = 90.0,
    sensor_range: float = 30.0,
    mount_x: float = 0.0,
    mount_y: float = 0.0,
    mount_yaw: float = 0.0,
    body: BodyBox | None = None,
) -> Perception:
    """The controller's inputs from a scan: the **nearest valid return in view**.

    Args:
        scan: ``ranges`` ``(R, B)`` or ``(B,)``.
        field_of_view_deg: a return is in view when its bearing from the reference point is within ± this, deg.
        sensor_range: ... and its distance from the reference point at most this, units.
        mount_x, mount_y, mount_yaw: the sensor's pose in the reference point's frame (units, units, rad).
        body: None: d_obs is a return's distance from the reference point; a body (in the reference point's
            frame): the return nearest to the body wins and d_obs is its distance from the body, clamped at 0
            (:mod:`neurofuzzy.world.body_view`).

    Returns:
        :class:`~neurofuzzy.world.navigation.Perception` with ``theta_obs`` (deg, negative = left), ``d_obs``
        (units) and ``seen``, each of the scan's batch shape (``(R,)``, or ``()`` for one robot). Where no return
        is in view, ``seen`` is False, ``theta_obs`` 0 and ``d_obs`` ``inf`` (a scan knows nothing further).
    """
    r = torch.where(scan.valid(), scan.ranges, torch.nan)
    return perceive_returns(r, scan.angles(), field_of_view_deg, sensor_range, mount_x, mount_y, mount_yaw, body)


def perceive_returns(
    ranges: torch.Tensor,
    angles: torch.Tensor,
    field_of_view_deg: float = 90.0,
    sensor_range: float = 30.0,
    mount_x: float = 0.0,
    mount_y: float = 0.0,
    mount_yaw: float = 0.0,
    body: BodyBox | None = None,
) -> Perception:
    """:func:`perceive_scan` for returns given beam by beam: ``ranges`` ``(..., C)`` (``nan`` = not a valid
    return) at sensor-frame ``angles`` (rad, ``(..., C)`` or ``(C,)``), e.g. the few beams the simulated sensor
    casts (:mod:`neurofuzzy.world.range_sensor`). Same outputs as :func:`perceive_scan`."""
    a = angles + mount_yaw
    px, py = mount_x + ranges * torch.cos(a), mount_y + ranges * torch.sin(a)  # (..., C)
    dist = torch.hypot(px, py)
    theta_obs = theta_obs_from_bearing(torch.atan2(py, px))  # (..., C), deg, the paper's sign
    in_view = (dist <= sensor_range) & (theta_obs.abs() <= field_of_view_deg)  # False where nan
    d = torch.where(in_view, dist if body is None else body_distance(px, py, body), torch.inf)
    k = d.argmin(dim=-1, keepdim=True)  # (..., 1)
    d_obs = d.gather(-1, k).squeeze(-1)
    if body is not None:
        d_obs = d_obs.clamp_min(0.0)
    seen = torch.isfinite(d_obs)
    theta = torch.where(seen, theta_obs.gather(-1, k).squeeze(-1), torch.zeros_like(d_obs))
    return Perception(theta, d_obs, seen)
