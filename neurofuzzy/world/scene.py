"""The scene of R robots as one type: pose, target and obstacles, batched (docs/design.md §3, §5).

A :class:`Scene` is what perception, the navigation law, the scripted expert and the simulator pass around
(the simulator calls it ``RobotState``). Its obstacles are one :class:`~neurofuzzy.world.obstacles.Obstacles`:
discs ``(R, Kd, 3)`` and segments ``(R, Ks, 4)`` of any shape, padded with masks — the only obstacle form.

=====================  ==========  ==============================================================
field                  shape       meaning (units, rad, world frame REP 103)
=====================  ==========  ==============================================================
``x, y, theta``        ``(R,)``    pose of the reference point (the rear axle, eq. 1; docs/simulation.md)
``goal_x, goal_y``     ``(R,)``    target
``obstacles``          --          every obstacle of each robot's world (:class:`Obstacles`)
=====================  ==========  ==============================================================

The one-obstacle scene of the paper is ``Scene(x, y, theta, gx, gy, Obstacles.disc(ox, oy, r))``; its fast
code paths are chosen from the obstacles' shape (:attr:`Obstacles.single`), not from a field of their own.
"""

from __future__ import annotations

from typing import NamedTuple

import torch

from neurofuzzy.world.obstacles import Obstacles, clearance


class Scene(NamedTuple):
    """Pose, target and obstacles of R robots (see the module table for shapes and units)."""

    x: torch.Tensor
    y: torch.Tensor
    theta: torch.Tensor
    goal_x: torch.Tensor
    goal_y: torch.Tensor
    obstacles: Obstacles

    def clearance(self) -> torch.Tensor:
        """``(R,)`` distance to the nearest obstacle surface, units (negative inside an obstacle)."""
        return clearance(self.obstacles, self.x, self.y)
