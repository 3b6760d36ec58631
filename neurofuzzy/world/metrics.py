"""Suite metrics of docs/design.md §5 from a :class:`~neurofuzzy.world.simulator.SimulationResult`.

===================  =====  ==================================================================================
key                  unit   meaning
===================  =====  ==================================================================================
``n``                --     number of scenarios
``success_rate``     1      share that reached the goal (no collision, no timeout)
``collision_rate``   1      share that collided
``timeout_rate``     1      share that timed out
``mean_path_ratio``  1      path length / L_opt, mean over successes (None when there is none); L_opt is the
                            shortest collision-free path to the goal point (tangent–arc–tangent), so a run that
                            stops within the goal tolerance can score slightly below 1
``spl``              1      mean over all scenarios of success * L_opt / max(L_opt, L) (0 / 0 = 1: a start at
                            the goal, which the scenario loader refuses, scores 1 when reached, not NaN)
``min_clearance``    units  smallest clearance to the obstacle surface over the whole suite
``mean_clearance``   units  mean over scenarios of each run's smallest clearance
``steering_effort``  deg    mean over scenarios of each run's mean abs(phi)
===================  =====  ==================================================================================

The obstacle radius used for L_opt is ``obstacle_r + config.robot_radius`` (the footprint's configuration-space
obstacle), capped so that it never covers the start or the goal. Among several obstacles L_opt is the shortest
path in their tangent graph (:mod:`neurofuzzy.world.tangent_graph`); a scenario with one obstacle keeps the
tangent–arc–tangent formula, bit for bit. A scenario with walls or polygons gets the visibility graph's L_opt
among every obstacle inflated by ``config.robot_radius`` (:func:`neurofuzzy.world.shape_adapter.
shape_optimal_lengths`; docs/planning.md).
"""

from __future__ import annotations

import math

import torch

from neurofuzzy.world.geometry import shortest_path_length
from neurofuzzy.world.navigation import DEFAULT_CONFIG, RobotConfig
from neurofuzzy.world.scenarios import Scenarios
from neurofuzzy.world.simulator import Outcome, SimulationResult
from neurofuzzy.world.tangent_graph import TangentGraph

#: The keys of :func:`suite_metrics`, in table order.
METRIC_KEYS = (
    "n",
    "success_rate",
    "collision_rate",
    "timeout_rate",
    "mean_path_ratio",
    "spl",
    "min_clearance",
    "mean_clearance",
    "steering_effort",
)


def optimal_lengths(scenarios: Scenarios, config: RobotConfig = DEFAULT_CONFIG) -> torch.Tensor:
    """L_opt ``(R,)``, units: the shortest collision-free path from each start to its goal."""
    s = scenarios
    start = torch.stack([s.start_x, s.start_y], dim=-1)  # (R, 2)
    goal = torch.stack([s.goal_x, s.goal_y], dim=-1)  # (R, 2)
    world = s.obstacles()
    obs, mask = world.discs, world.disc_mask  # (R, K, 3), (R, K); padding (an absent first disc too): 0, 0, 0
    centre = obs[:, 0, :2]  # (R, 2)
    d_s = torch.linalg.vector_norm(start - centre, dim=-1)
    d_g = torch.linalg.vector_norm(goal - centre, dim=-1)
    first_r = torch.where(mask[:, 0], obs[:, 0, 2], -config.robot_radius)  # a world without discs: radius 0
    radius = torch.minimum(first_r + config.robot_radius, torch.minimum(d_s, d_g))
    one = shortest_path_length(start, goal, centre, radius)
    if obs.shape[-2] == 1:
        return _among_shapes(s, one, config)
    c = obs[..., :2]
    reach = torch.minimum(
        torch.linalg.vector_norm(start[:, None] - c, dim=-1), torch.linalg.vector_norm(goal[:, None] - c, dim=-1)
    )
    discs = torch.cat([c, torch.minimum(obs[..., 2:] + config.robot_radius, reach[..., None])], dim=-1)
    many = TangentGraph(goal, discs, mask).plan(start).length
    return _among_shapes(s, torch.where(mask.sum(-1) == 1, one, many), config)


def _among_shapes(s: Scenarios, lengths: torch.Tensor, config: RobotConfig) -> torch.Tensor:
    """``lengths`` with the scenarios that hold walls or polygons replaced by the visibility graph's L_opt."""
    if s.shapes is None:
        return lengths
    from neurofuzzy.world.shape_adapter import shape_optimal_lengths, shaped_rows

    rows = shaped_rows(s).nonzero().flatten()
    if not rows.numel():
        return lengths
    return lengths.index_put((rows,), shape_optimal_lengths(s.select(rows), config.robot_radius).to(lengths))


def _float(t: torch.Tensor) -> float | None:
    v = float(t)
    return v if math.isfinite(v) else None


def suite_metrics(
    result: SimulationResult, scenarios: Scenarios, config: RobotConfig = DEFAULT_CONFIG
) -> dict[str, float | int | None]:
    """The suite's metrics (see the module table) as plain Python numbers; None where undefined."""
    n = len(scenarios)
    if n == 0:
        raise ValueError("suite_metrics: empty suite")
    out = result.outcome.to("cpu")
    success = out == Outcome.GOAL
    length = result.path_length.to("cpu", torch.float64)
    l_opt = optimal_lengths(scenarios.to("cpu", torch.float64), config)
    # A start at the goal (L_opt = 0; the scenario loader refuses it, a suite made in code may hold it) ends
    # at once with L = 0: 0 / 0 is taken as 1, the limit of a path no longer than the shortest one.
    at_goal = (l_opt == 0) & (length == 0)
    ratio = torch.where(at_goal, 1.0, length / l_opt)
    spl = torch.where(success, torch.where(at_goal, 1.0, l_opt / torch.maximum(l_opt, length)), 0.0).mean()
    clearance = result.min_clearance.to("cpu", torch.float64)
    return {
        "n": n,
        "success_rate": float(success.double().mean()),
        "collision_rate": float((out == Outcome.COLLISION).double().mean()),
        "timeout_rate": float((out == Outcome.TIMEOUT).double().mean()),
        "mean_path_ratio": _float(ratio[success].mean()) if bool(success.any()) else None,
        "spl": float(spl),
        "min_clearance": _float(clearance.min()),
        "mean_clearance": _float(clearance.mean()),
        "steering_effort": _float(result.steering_effort.to("cpu", torch.float64).mean()),
    }
