"""The expert among any shapes wired to the simulator's types (issue 20's :class:`~neurofuzzy.world.obstacles.
Obstacles`, :class:`~neurofuzzy.world.scene.Scene`, :class:`~neurofuzzy.world.scenarios.Scenarios`).

:func:`shape_steering` is a steering policy for :func:`neurofuzzy.world.simulator.simulate` (the plan built
once per suite and reused every step); :func:`shape_labels` the expert's theta_rep for visited states, as
aggregation needs; :func:`shape_optimal_lengths` the suite's ``L_opt`` among any shapes.
"""

from __future__ import annotations

from collections.abc import Callable

import torch

from neurofuzzy.world.navigation import steer
from neurofuzzy.world.scenarios import Scenarios
from neurofuzzy.world.scene import Scene
from neurofuzzy.world.shape_expert import ShapeExpert, expert_heading
from neurofuzzy.world.shape_geometry import world_from_obstacles
from neurofuzzy.world.visibility_graph import shortest_path_lengths


def shape_steering(expert: ShapeExpert) -> Callable[[Scene], torch.Tensor]:
    """``state -> phi (R,)`` rad: the expert's steering among whatever obstacles the state holds."""

    def policy(state: Scene) -> torch.Tensor:
        goal = torch.stack([state.goal_x, state.goal_y], dim=-1)
        world = world_from_obstacles(state.obstacle_world())
        return steer(expert_heading(state.x, state.y, state.theta, goal, world, expert), state.theta, expert.config)

    return policy


def shape_labels(
    expert: ShapeExpert, scenarios: Scenarios, x: torch.Tensor, y: torch.Tensor, theta: torch.Tensor,
    scenario: torch.Tensor,
) -> torch.Tensor:  # fmt: skip
    """The expert's theta_rep ``(S,)`` (deg) at poses ``(S,)`` of the scenarios ``scenario`` ``(S,)`` int64."""
    goal = torch.stack([scenarios.goal_x, scenarios.goal_y], dim=-1)
    graph = expert.plan(goal, world_from_obstacles(scenarios.obstacles()))
    return expert.label(x, y, theta, graph, scenario)


def shape_optimal_lengths(scenarios: Scenarios, inflation: float = 0.0) -> torch.Tensor:
    """``L_opt`` ``(R,)``, units, keeping ``inflation`` (the body's radius) from every obstacle."""
    start = torch.stack([scenarios.start_x, scenarios.start_y], dim=-1)
    goal = torch.stack([scenarios.goal_x, scenarios.goal_y], dim=-1)
    return shortest_path_lengths(start, goal, world_from_obstacles(scenarios.obstacles()), inflation)
