"""A trust region for the aggregation rounds: a round's refit is taken only as far as it does not drive worse.

Why (docs/safety.md, *Aggregation*): the controller's inputs are the obstacle's bearing and distance, but the
expert's label also depends on where the goal is, which the controller does not see; the 41 shared parameters
fit the weighted mean of labels that disagree. When a round's controller is worse, it visits worse states, their
labels move that mean further, and the rounds swing (from keyboard drives: 98.6 → 66.6 % validation success).
The fix cuts that loop where it starts. Each refit is a step from the controller that was driven last; the new
controller drives the aggregation suites (which the next aggregation drives anyway, so an accepted full step costs
nothing) and is accepted when it fails no more often than the last driven controller did, within a tolerance.
Otherwise the step is halved (the parameters interpolated, then projected onto the layer's constraints) up to
``backtracks`` times; when no step is accepted the controller stays, and since its rollout is already labelled,
the next round refits the same data with the demonstrations' weight lowered (``--demo-decay``; 0: the rounds
stop, nothing new would be learnt). Judged on the aggregation (training) suites only, never on
validation, which keeps choosing the round kept.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import torch

from neurofuzzy.fuzzy.shared_layer import FuzzyLayer, constrain_


def drive_rates(stats: Mapping[str, float]) -> tuple[float, float]:
    """``(collision rate, failure rate)`` of a drive's stats (failure: collision or timeout)."""
    return float(stats["collision_rate"]), 1.0 - float(stats["success_rate"])


def acceptable(stats: Mapping[str, float], reference: Mapping[str, float], tolerance: float) -> bool:
    """Whether a drive is no worse than the reference drive of the same scenarios: neither its collision rate
    nor its failure rate higher by more than ``tolerance`` (a share of the scenarios)."""
    collisions, failures = drive_rates(stats)
    ref_collisions, ref_failures = drive_rates(reference)
    return collisions <= ref_collisions + tolerance and failures <= ref_failures + tolerance


@torch.no_grad()
def interpolate_(layer: FuzzyLayer, start: Mapping[str, torch.Tensor], end: Mapping[str, torch.Tensor],
                 alpha: float) -> None:  # fmt: skip
    """Set the layer's parameters to ``start + alpha * (end - start)`` (state dicts of the layer), then
    project them onto its constraints (the width floor, the singletons' universe, the strong partition)."""
    state = {k: (s + alpha * (end[k] - s)) if torch.is_floating_point(s) else s for k, s in start.items()}
    layer.load_state_dict(state)
    constrain_(layer)


def backtrack(
    layer: FuzzyLayer,
    previous: Mapping[str, torch.Tensor],
    reference: Mapping[str, float],
    drive: Callable[[], Mapping[str, float]],
    backtracks: int,
    tolerance: float,
) -> tuple[float, list[dict[str, float]]]:
    """Take the longest acceptable step from ``previous`` towards the layer's current (refitted) parameters.

    Args:
        layer: holds the refitted controller; left at the accepted step (or at ``previous``).
        previous: the state dict of the controller driven last, whose drive is ``reference``.
        reference: that drive's stats (``success_rate``, ``collision_rate``).
        drive: drives the layer's current controller through the aggregation suites, returns its stats.
        backtracks: how many times the step may be halved (steps 1, 1/2, ..., 1/2^backtracks).
        tolerance: the worsening allowed (share of the scenarios).

    Returns:
        ``(step, tries)``: the accepted step (0.0: none, the layer holds ``previous``) and every tried step with
        its drive's rates.
    """
    refit = {k: v.detach().clone() for k, v in layer.state_dict().items()}
    tries = []
    for k in range(backtracks + 1):
        step = 0.5**k
        if k:
            interpolate_(layer, previous, refit, step)
        stats = drive()
        tries.append({"step": step, "success_rate": float(stats["success_rate"]),
                      "collision_rate": float(stats["collision_rate"])})  # fmt: skip
        if acceptable(stats, reference, tolerance):
            return step, tries
    layer.load_state_dict(dict(previous))
    return 0.0, tries
