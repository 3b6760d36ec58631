"""The robot's kinematics (eq. 1 integrated exactly over one step), written once for the batched simulator's
tensors and for the one-robot environment's plain floats.

The formula is generic over its arithmetic (``_FLOAT`` / ``_TENSOR``): ``torch`` functions on ``(R,)`` tensors for
:mod:`neurofuzzy.world.simulator`, ``math`` functions on floats for :mod:`neurofuzzy.envs.environment`, whose step
must cost microseconds (a one-element tensor costs tens of them). tests/test_kinematics.py checks that the two
agree on random states.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TypeVar

import torch

from neurofuzzy.world.navigation import RobotConfig, wrap_angle

Number = TypeVar("Number", float, torch.Tensor)


def _sinc_float(u: float) -> float:
    return math.sin(u) / u if u != 0.0 else 1.0


def wrap_float(angle: float) -> float:
    """Wrap radians into [-pi, pi) (a float; :func:`neurofuzzy.world.navigation.wrap_angle` for tensors)."""
    return (angle + math.pi) % (2 * math.pi) - math.pi


#: (tan, cos, sin, sinc, wrap) for each arithmetic; sinc(u) = sin(u) / u, 1 at 0. A plain tuple: unpacking it
#: costs less than a named tuple's attribute lookups on the float path.
_FLOAT: tuple[Callable, ...] = (math.tan, math.cos, math.sin, _sinc_float, wrap_float)
_TENSOR: tuple[Callable, ...] = (torch.tan, torch.cos, torch.sin, lambda u: torch.sinc(u / math.pi), wrap_angle)


def integrate(x: Number, y: Number, theta: Number, phi: Number, config: RobotConfig) -> tuple[Number, Number, Number]:
    """Exact solution of eq. 1 over ``config.dt`` for constant ``phi``: (x', y', theta').

    x, y in units, theta and phi in rad (world frame, counter-clockwise positive); all ``(R,)`` tensors (the
    simulator) or all floats (the one-robot environment). The robot moves ``v dt`` along a circular arc of turn
    ``v dt tan(phi) / L``: the chord of that arc from the pose, at the mean heading; theta' is wrapped into
    [-pi, pi).
    """
    tan, cos, sin, sinc, wrap = _TENSOR if isinstance(x, torch.Tensor) else _FLOAT
    step = config.speed * config.dt  # arc length, units
    turn = step * tan(phi) / config.wheelbase  # omega * dt, rad
    half = 0.5 * turn
    chord = step * sinc(half)
    mid = theta + half
    return x + chord * cos(mid), y + chord * sin(mid), wrap(theta + turn)
