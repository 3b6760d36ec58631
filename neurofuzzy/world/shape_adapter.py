"""The expert among any shapes wired to the simulator's types (issue 20's :class:`~neurofuzzy.world.obstacles.
Obstacles`, :class:`~neurofuzzy.world.scene.Scene`, :class:`~neurofuzzy.world.scenarios.Scenarios`).

:func:`shape_steering` is a steering policy for :func:`neurofuzzy.world.simulator.simulate` (the plan built
once per suite and reused every step); :func:`shape_labels` the expert's theta_rep for visited states, as
aggregation needs; :func:`shape_optimal_lengths` the suite's ``L_opt`` among any shapes.

The scripted expert (:class:`~neurofuzzy.world.expert.ScriptedExpert`) calls the ``scripted_*`` functions here
for the scenarios that hold walls or polygons (a non-empty ``obstacles`` WKT cell); scenarios of discs alone keep
the disc expert's code. Its visibility-graph plan keeps ``margin`` + :func:`body_radius` from every surface.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Callable

import torch

from neurofuzzy.world.navigation import RobotConfig, steer
from neurofuzzy.world.scenarios import Scenarios
from neurofuzzy.world.scene import Scene
from neurofuzzy.world.shape_expert import ShapeExpert, _fingerprint, expert_heading
from neurofuzzy.world.shape_geometry import world_from_obstacles
from neurofuzzy.world.visibility_graph import VisibilityGraph, shortest_path_lengths

#: Suite plans kept (aggregation, validation and test suites alternate within a run).
_KEEP = 4
_SUITE_PLANS: OrderedDict[tuple, tuple] = OrderedDict()
_SUITE_LENGTHS: OrderedDict[tuple, tuple] = OrderedDict()


def body_radius(config: RobotConfig) -> float:
    """Units: the radius of the smallest disc round the reference point (the rear axle) that covers the body:
    ``robot_radius`` for a point or a disc; for the rectangle, its farthest corner plus ``robot_radius``
    (the 2.6 x 1.2 car with 0.3 rear overhang: hypot(2.3, 0.6) = 2.38, :data:`neurofuzzy.world.rooms.BODY_RADIUS`)."""
    if not config.has_body:
        return config.robot_radius
    reach = max(config.length - config.rear_overhang, config.rear_overhang)
    return math.hypot(reach, config.width / 2) + config.robot_radius


def shape_expert_of(config: RobotConfig, margin: float, recovery_gain: float) -> ShapeExpert:
    """The shape expert with the scripted expert's settings, planning round the body's covering disc."""
    return ShapeExpert(config, margin, recovery_gain, body_radius(config))


def shaped_rows(scenarios: Scenarios) -> torch.Tensor:
    """``(R,)`` bool: the scenarios whose ``obstacles`` cell holds a wall or a polygon."""
    cells = scenarios.shapes or [""] * len(scenarios)
    return torch.tensor([bool(c.strip()) for c in cells], dtype=torch.bool, device=scenarios.start_x.device)


def _cached(store: OrderedDict, key: tuple, make: Callable[[], object]) -> object:
    hit = store.get(key)
    if hit is None:
        hit = (make(),)
        store[key] = hit
        while len(store) > _KEEP:
            store.popitem(last=False)
    store.move_to_end(key)
    return hit[0]


def _suite_key(tag: object, scenarios: Scenarios) -> tuple:
    goal = torch.stack([scenarios.goal_x, scenarios.goal_y], dim=-1)
    start = torch.stack([scenarios.start_x, scenarios.start_y], dim=-1)
    return (tag, tuple(scenarios.shapes or ()), _fingerprint(goal), _fingerprint(start),
            _fingerprint(scenarios.obstacles().discs), goal.dtype, str(goal.device))  # fmt: skip


def suite_plan(expert: ShapeExpert, scenarios: Scenarios) -> VisibilityGraph:
    """The expert's plan of every scenario (built once per suite and expert, then reused)."""

    def make() -> VisibilityGraph:
        goal = torch.stack([scenarios.goal_x, scenarios.goal_y], dim=-1)
        return expert.plan(goal, world_from_obstacles(scenarios.obstacles()))

    return _cached(_SUITE_PLANS, _suite_key(expert, scenarios), make)  # type: ignore[return-value]


def shape_steering(expert: ShapeExpert) -> Callable[[Scene], torch.Tensor]:
    """``state -> phi (R,)`` rad: the expert's steering among whatever obstacles the state holds."""

    def policy(state: Scene) -> torch.Tensor:
        goal = torch.stack([state.goal_x, state.goal_y], dim=-1)
        world = world_from_obstacles(state.obstacles)
        return steer(expert_heading(state.x, state.y, state.theta, goal, world, expert), state.theta, expert.config)

    return policy


def shape_labels(
    expert: ShapeExpert, scenarios: Scenarios, x: torch.Tensor, y: torch.Tensor, theta: torch.Tensor,
    scenario: torch.Tensor,
) -> torch.Tensor:  # fmt: skip
    """The expert's theta_rep ``(S,)`` (deg) at poses ``(S,)`` of the scenarios ``scenario`` ``(S,)`` int64."""
    return expert.label(x, y, theta, suite_plan(expert, scenarios), scenario)


def shape_optimal_lengths(scenarios: Scenarios, inflation: float = 0.0) -> torch.Tensor:
    """``L_opt`` ``(R,)``, units, keeping ``inflation`` (the body's radius) from every obstacle."""

    def make() -> torch.Tensor:
        start = torch.stack([scenarios.start_x, scenarios.start_y], dim=-1)
        goal = torch.stack([scenarios.goal_x, scenarios.goal_y], dim=-1)
        return shortest_path_lengths(start, goal, world_from_obstacles(scenarios.obstacles()), inflation)

    return _cached(_SUITE_LENGTHS, _suite_key(("L_opt", inflation), scenarios), make).clone()  # type: ignore


def scripted_heading(config: RobotConfig, margin: float, recovery_gain: float, state: Scene) -> tuple[
        torch.Tensor, torch.Tensor]:  # fmt: skip
    """For the scripted expert driving a suite: ``(rows, theta_des)``, the robots whose world holds segments
    ``(S,)`` int64 and their desired heading ``(S,)`` rad (plan cached while the worlds stay the same)."""
    world = state.obstacles
    rows = world.segment_mask.any(dim=-1).nonzero().flatten()
    if not rows.numel():
        return rows, state.x.new_empty(0)
    goal = torch.stack([state.goal_x, state.goal_y], dim=-1)[rows]
    sub = world_from_obstacles(world.select(rows))
    ex = shape_expert_of(config, margin, recovery_gain)
    return rows, expert_heading(state.x[rows], state.y[rows], state.theta[rows], goal, sub, ex)


def scripted_labels(
    config: RobotConfig, margin: float, recovery_gain: float, scenarios: Scenarios, x: torch.Tensor,
    y: torch.Tensor, theta: torch.Tensor, scenario: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor]:  # fmt: skip
    """For aggregation: ``(pick, theta_rep)``, which of the S visited states ``(S,)`` (bool) are in a scenario
    with walls or polygons, and the expert's label there (deg, ``(pick.sum(),)``)."""
    shaped = shaped_rows(scenarios)
    pick = shaped[scenario]
    if not bool(pick.any()):
        return pick, x.new_empty(0)
    index = shaped.nonzero().flatten()
    remap = torch.full((len(scenarios),), -1, dtype=torch.long, device=scenario.device)
    remap[index] = torch.arange(index.numel(), device=index.device)  # scenario -> its row in the sub-suite
    ex = shape_expert_of(config, margin, recovery_gain)
    sub = scenarios.select(index)
    return pick, shape_labels(ex, sub, x[pick], y[pick], theta[pick], remap[scenario[pick]])
