"""The scene of R robots as one type: pose, target and obstacles, batched (docs/design.md §3, §5).

A :class:`Scene` is what perception, the navigation law, the scripted expert and the simulator pass around
(the simulator calls it ``RobotState``). Its obstacles are one :class:`~neurofuzzy.world.obstacles.Obstacles`
(discs and segments of any shape, padded with masks), ``world``; :meth:`Scene.obstacle_world` gives it for every
scene. The disc fields before it are the older forms, kept for the callers that still use them (a scene of discs
alone may leave ``world`` None: the disc code of before runs then, bit for bit).

=====================  ==========  ==============================================================
field                  shape       meaning (units, rad, world frame REP 103)
=====================  ==========  ==============================================================
``x, y, theta``        ``(R,)``    pose of the reference point (the rear axle, eq. 1; docs/simulation.md)
``goal_x, goal_y``     ``(R,)``    target
``obstacle_x/_y/_r``   ``(R,)``    the first obstacle (the one of a one-obstacle file)
``obstacles``          ``(R,K,3)`` every obstacle ``[x, y, r]``; padding rows are ``[0, 0, 0]``
                                   (None: the first obstacle is the only one, K = 1)
``obstacle_mask``      ``(R,K)``   bool, True where ``obstacles`` holds a real obstacle
``world``              --          every obstacle, discs and segments (None: the discs above only)
=====================  ==========  ==============================================================

``obstacles[:, 0]`` is always the first obstacle, so ``Scene(x, y, theta, gx, gy, ox, oy, r)`` with eight
``(R,)`` tensors is the one-obstacle scene of before.
"""

from __future__ import annotations

from typing import NamedTuple

import torch

from neurofuzzy.world.obstacles import Obstacles
from neurofuzzy.world.obstacles import clearance as world_clearance


class Scene(NamedTuple):
    """Pose, target and obstacles of R robots (see the module table for shapes and units)."""

    x: torch.Tensor
    y: torch.Tensor
    theta: torch.Tensor
    goal_x: torch.Tensor
    goal_y: torch.Tensor
    obstacle_x: torch.Tensor
    obstacle_y: torch.Tensor
    obstacle_r: torch.Tensor
    obstacles: torch.Tensor | None = None
    obstacle_mask: torch.Tensor | None = None
    world: Obstacles | None = None

    def obstacle_world(self) -> Obstacles:
        """Every obstacle as :class:`~neurofuzzy.world.obstacles.Obstacles` (``world``, else the discs)."""
        return self.world if self.world is not None else Obstacles.from_discs(*self.padded())

    @property
    def single(self) -> bool:
        """True when every robot has exactly one disc (K = 1) and no ``world``: the one-obstacle code runs."""
        return self.world is None and (self.obstacles is None or self.obstacles.shape[-2] == 1)

    def padded(self) -> tuple[torch.Tensor, torch.Tensor]:
        """``(obstacles (R, K, 3), mask (R, K))``; built from the first obstacle when there are no others."""
        if self.obstacles is not None:
            mask = self.obstacle_mask
            if mask is None:
                mask = torch.ones(self.obstacles.shape[:-1], dtype=torch.bool, device=self.obstacles.device)
            return self.obstacles, mask
        first = torch.stack([self.obstacle_x, self.obstacle_y, self.obstacle_r], dim=-1).unsqueeze(-2)  # (R,1,3)
        return first, torch.ones(first.shape[:-1], dtype=torch.bool, device=first.device)

    def surface_distances(self) -> torch.Tensor:
        """``(R, K)`` distance from the reference point to every obstacle surface, units (+inf on padding)."""
        obs, mask = self.padded()
        d = torch.hypot(obs[..., 0] - self.x.unsqueeze(-1), obs[..., 1] - self.y.unsqueeze(-1)) - obs[..., 2]
        return torch.where(mask, d, torch.full_like(d, torch.inf))

    def clearance(self) -> torch.Tensor:
        """``(R,)`` distance to the nearest obstacle surface, units (negative inside an obstacle)."""
        if self.world is not None:
            return world_clearance(self.world, self.x, self.y)
        if self.single:
            return torch.hypot(self.obstacle_x - self.x, self.obstacle_y - self.y) - self.obstacle_r
        return self.surface_distances().min(dim=-1).values


def pad_obstacles(first: torch.Tensor, extra: torch.Tensor | None) -> tuple[torch.Tensor, torch.Tensor]:
    """Padded obstacles ``(R, K, 3)`` and mask ``(R, K)`` from the first obstacle ``(R, 3)`` and the others
    ``(R, K-1, 3)`` with NaN rows where a scenario has fewer (the file layout); padding becomes ``[0, 0, 0]``."""
    first = first.unsqueeze(-2)  # (R, 1, 3)
    first_present = ~torch.isnan(first).any(dim=-1)  # (R, 1): a world of shapes may have no first disc
    if not bool(first_present.all()):
        first = torch.where(first_present.unsqueeze(-1), first, torch.zeros_like(first))
    if extra is None or extra.shape[-2] == 0:
        return first, first_present
    present = ~torch.isnan(extra).any(dim=-1)  # (R, K-1)
    extra = torch.where(present.unsqueeze(-1), extra, torch.zeros_like(extra))
    obstacles = torch.cat([first, extra], dim=-2)  # (R, K, 3)
    mask = torch.cat([first_present, present], dim=-1)  # (R, K)
    return obstacles, mask
