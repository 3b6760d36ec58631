"""Clearance, swept collision and the scan's noise source of both environments, on tensors.

The checks are the simulator's (:class:`neurofuzzy.world.simulator.BatchRobots`), composed of the same functions
of :mod:`neurofuzzy.world.obstacles` and :mod:`neurofuzzy.world.body`: the clearance is the rectangle's
(:func:`~neurofuzzy.world.body.body_clearance`) when ``config.length > 0``, else the reference point's
(:func:`~neurofuzzy.world.obstacles.clearance`), minus ``robot_radius``; a collision is a clearance below 0 at the
new pose or a touch on the way there: the body's sweep (:func:`~neurofuzzy.world.body.swept_body_hits`) for the
robots within a step of an obstacle at the new pose (farther, the sweep touches nothing), or the step's chord
(:func:`~neurofuzzy.world.obstacles.chord_hits`, widened by ``robot_radius``) for the robots within half a step
of an obstacle at either end (a chord that meets one passes that close to an end), as the simulator checks it.
Poses ``(R,)``, units and rad; device and dtype follow them.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from neurofuzzy.world.body import body_clearance, swept_body_hits
from neurofuzzy.world.navigation import RobotConfig
from neurofuzzy.world.obstacles import Obstacles, chord_hits
from neurofuzzy.world.obstacles import clearance as point_clearance


def clearance_at(
    world: Obstacles, x: torch.Tensor, y: torch.Tensor, theta: torch.Tensor, config: RobotConfig
) -> torch.Tensor:
    """``(R,)`` signed distance from the robot (body, disc or point) to the nearest obstacle, units (negative:
    a collision)."""
    c = body_clearance(world, x, y, theta, config) if config.has_body else point_clearance(world, x, y)
    return c - config.robot_radius if config.robot_radius else c  # (x - 0.0 is x: the point skips the op)


def swept_hits(
    world: Obstacles,
    before: tuple[torch.Tensor, torch.Tensor],
    x: torch.Tensor,
    y: torch.Tensor,
    theta: torch.Tensor,
    config: RobotConfig,
    clearance: torch.Tensor,
    previous: torch.Tensor,
) -> torch.Tensor:
    """``(R,)`` bool: the robot touched an obstacle on its way from ``before`` (the previous positions) to the pose;
    ``clearance`` and ``previous`` are :func:`clearance_at` at the two ends."""
    step = config.speed * config.dt  # the chord's length is at most the arc's
    if config.has_body:
        # The sweep is the body at the new pose (its box widened by robot_radius, square corners) swept back by
        # the step: farther than the step (and the corners' r (sqrt 2 - 1)) from the body, nothing is touched.
        near = clearance <= step + config.robot_radius * (math.sqrt(2.0) - 1.0) + 1e-9
    else:
        near = torch.minimum(previous, clearance) <= 0.5 * step
    hit = torch.zeros_like(near)
    if bool(near.any()):
        rows = torch.nonzero(near).flatten()
        world, bx, by = world.select(rows), before[0][rows], before[1][rows]
        if config.has_body:
            hit[rows] = swept_body_hits(world, (bx, by), x[rows], y[rows], theta[rows], config)
        else:
            hit[rows] = chord_hits(world, bx, by, x[rows], y[rows], config.robot_radius)
    return hit


def noisy_scan(config: RobotConfig) -> bool:
    """The simulated scan draws random numbers (noise or dropouts)."""
    return config.perception == "scan" and (config.scan_noise_std > 0 or config.scan_dropout > 0)


def scan_generator(np_random: np.random.Generator, config: RobotConfig) -> torch.Generator | None:
    """A torch generator for the scan's noise and dropouts, seeded from ``np_random`` (so ``reset(seed=...)``
    reproduces an episode); None without a noisy scan, and ``np_random`` is then not drawn from (the scenarios it
    picks stay those of a geometry run)."""
    if not noisy_scan(config):
        return None
    return torch.Generator().manual_seed(int(np_random.integers(2**63 - 1)))
