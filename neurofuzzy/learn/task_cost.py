"""The closed-loop task cost of a candidate controller, from its simulated runs (no expert involved).

For candidate p over the S scenarios of a suite (``i`` a scenario):

    cost_p = w_collision · collision rate
           + w_spl · mean_i (1 − SPL_i)
           + w_clearance · mean_i max(0, margin − clearance_i)²
           + w_effort · mean_i effort_i

==================  ==================  ===========================================================================
weight / option     unit                meaning
==================  ==================  ===========================================================================
``collision``       cost per unit rate  5: one collision in 300 scenarios costs 5/300 = 0.017, what losing 0.017
                                        of SPL costs
``spl``             cost per unit SPL   1: SPL_i = success · L_opt / max(L_opt, L) (docs/design.md §5); a timeout or a
                                        collision has SPL_i = 0, so it pays the full 1 here too
``clearance``       cost per unit²      2: a barrier on each run's smallest clearance to the obstacle surface
``margin``          units               1: clearance below this is penalised, quadratically in the shortfall
``effort``          cost per degree     0 (off): mean abs(phi) over each run's steps (degrees); 0.01 makes
                                        10° of mean steering cost as much as 0.1 of SPL
``near_miss``       units               0 (off): a run whose smallest clearance falls below this counts in the
                                        collision rate as a collision does (the safety phase's margin)
==================  ==================  ===========================================================================

The defaults are those of the trial in issue 11. Any other cost is a function
:class:`~neurofuzzy.learn.population.PopulationResult` -> ``(P,)``; see :func:`neurofuzzy.learn.tuning.tune`.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from neurofuzzy.learn.population import PopulationResult


@dataclass(frozen=True)
class TaskCost:
    """The default cost of the module docstring; call it on a :class:`PopulationResult` for ``(P,)`` costs."""

    collision: float = 5.0
    spl: float = 1.0
    clearance: float = 2.0
    margin: float = 1.0
    effort: float = 0.0
    near_miss: float = 0.0

    def __post_init__(self) -> None:
        for name in ("collision", "spl", "clearance", "margin", "effort", "near_miss"):
            value = getattr(self, name)
            if not value >= 0:
                raise ValueError(f"TaskCost.{name} must be >= 0, got {value}")

    def terms(self, result: PopulationResult) -> dict[str, torch.Tensor]:
        """The four unweighted terms, each ``(P,)`` float64: collision rate (near misses included when
        ``near_miss`` > 0), mean 1 − SPL, mean squared clearance shortfall (units²), mean effort (deg)."""
        f64 = torch.float64
        shortfall = (self.margin - result.min_clearance.to(f64)).clamp_min(0.0)
        collided = result.collided
        if self.near_miss > 0:
            collided = collided | (result.min_clearance < self.near_miss)
        return {
            "collision_rate": collided.to(f64).mean(1),
            "spl_loss": 1.0 - result.spl.to(f64).mean(1),
            "clearance_shortfall": shortfall.square().mean(1),
            "effort_deg": result.steering_effort.to(f64).mean(1),
        }

    def __call__(self, result: PopulationResult) -> torch.Tensor:
        t = self.terms(result)
        return (
            self.collision * t["collision_rate"]
            + self.spl * t["spl_loss"]
            + self.clearance * t["clearance_shortfall"]
            + self.effort * t["effort_deg"]
        )
