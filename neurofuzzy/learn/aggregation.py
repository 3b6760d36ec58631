"""Closed-loop data aggregation (DAgger; Ross, Gordon and Bagnell 2011) for the repulsive controller.

Drive the current controller through a set of scenarios, and at the states it visits (where the obstacle is
seen) ask the scripted expert which theta_rep it would have commanded. Those samples, added to the
demonstrations, teach the rules what to do in the states the controller itself drifts into — which the
expert's own drives never show.

Among several obstacles the controller's inputs at a visited state are those of the nearest obstacle surface in
view, and the expert's label is what it would command there planning among **all** the discs (its tangent graph,
:meth:`neurofuzzy.world.expert.ScriptedExpert.scene_label`); a suite may mix one-obstacle and cluttered scenarios
(:func:`neurofuzzy.world.scenarios.load_suites`), and the one-obstacle ones are labelled exactly as before.
"""

from __future__ import annotations

import torch

from neurofuzzy.learn.training import TrainingData
from neurofuzzy.world.evaluation import run_controller
from neurofuzzy.world.expert import ScriptedExpert, label_trajectory
from neurofuzzy.world.navigation import RepulsiveController, RobotConfig
from neurofuzzy.world.scenarios import Scenarios
from neurofuzzy.world.simulator import Outcome


def near_obstacle_weights(d_obs: torch.Tensor, near_weight: float, near_distance: float) -> torch.Tensor | None:
    """Sample weights ``(S,)`` = 1 + near_weight * exp(-d_obs / near_distance); None when near_weight is 0."""
    if near_weight == 0:
        return None
    return 1.0 + near_weight * torch.exp(-d_obs.clamp_min(0.0) / near_distance)


def demo_share_weights(demos: TrainingData, aggregated: list[TrainingData], share: float) -> TrainingData:
    """The demonstrations with their weights scaled so that they carry at most ``share`` of the total weight of
    demonstrations + ``aggregated`` (DAgger's mixture with a decaying demonstrator share: as the expert's
    labels accumulate, a demonstrator who disagrees with the expert stops pulling the fit its own way). A
    share they do not reach is left as it is (never raised). Unweighted samples count 1.
    """
    if not 0 <= share <= 1:
        raise ValueError(f"share must be in [0, 1], got {share}")
    ones = demos.inputs.new_ones(demos.inputs.shape[0])
    w_demo = demos.weights if demos.weights is not None else ones
    total_demo = float(w_demo.sum())
    total_agg = sum(float(a.weights.sum()) if a.weights is not None else a.inputs.shape[0] for a in aggregated)
    if total_demo == 0 or share == 1 or total_demo <= share * (total_demo + total_agg):
        return demos
    factor = share * total_agg / ((1 - share) * total_demo) if share < 1 else 1.0
    return TrainingData(demos.inputs, demos.targets, w_demo * factor)


@torch.no_grad()
def aggregate(
    controller: RepulsiveController,
    scenarios: Scenarios,
    expert: ScriptedExpert,
    config: RobotConfig,
    stride: int = 1,
    label_limit: float = 135.0,
) -> tuple[TrainingData, dict[str, float]]:
    """Expert labels at the states the controller visits.

    Args:
        controller: the current repulsive controller, driven through the navigation law.
        scenarios: R scenarios to drive.
        expert: answers theta_rep in any state.
        config: the robot.
        stride: keep every ``stride``-th step of each run (neighbouring steps are nearly the same state).
        label_limit: labels are clipped to +-label_limit degrees (the output universe).

    Returns:
        ``(samples, stats)``: inputs ``(S, 2)`` [theta_obs, d_obs], targets ``(S, 1)`` in the dtype of
        ``scenarios``; stats of the drive (success and collision rate, samples).
    """
    result = run_controller(controller, scenarios, config, record=True)
    tr = result.trajectory
    # run_controller drove the scenarios in the controller's dtype and on its device: label them there too
    labels = label_trajectory(expert, tr, scenarios.to(device=tr.x.device, dtype=tr.x.dtype), stride)
    outcome = result.outcome.to("cpu")
    stats = {
        "success_rate": float((outcome == Outcome.GOAL).double().mean()),
        "collision_rate": float((outcome == Outcome.COLLISION).double().mean()),
        "samples": float(labels.inputs.shape[0]),
    }
    return TrainingData(labels.inputs, labels.targets.clamp(-label_limit, label_limit)), stats
