"""The closed-loop tuning phase of a training run (``train.py --tune cmaes``), resumable generation by generation.

Everything the run needs is here; the run (:mod:`neurofuzzy.learn.pipeline`) only keeps the tuner's state in its
checkpoint and calls :meth:`TuningPhase.run` after the fit and the aggregation rounds. No expert is called.

The settings are the ``tune`` section of the run's configuration (:class:`TuningSettings`; ``--tune``,
``--tune-generations``, ... in ``train.py``; the README's option table lists them with units and defaults).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, Literal

import torch

from neurofuzzy.learn.parametrisation import Parametrisation, parametrisation_for
from neurofuzzy.learn.task_cost import TaskCost
from neurofuzzy.learn.tuning import CMAESTuner, GenerationCallback, TuneConfig, TuneResult, TuningProgress
from neurofuzzy.settings import check_fields, setting
from neurofuzzy.shipped import SHIPPED
from neurofuzzy.world.navigation import RobotConfig
from neurofuzzy.world.scenarios import Scenarios

#: The step size ``sigma = 0`` stands for: from an imitation-only fit (far from good: 58 % on validation) a large
#: step; after aggregation (already 100 %, SPL 0.997 on validation) a small one. Chosen on the validation suite:
#: from the aggregated controller, 0.15 found no better candidate in 30 generations, 0.03 took the validation cost
#: from 0.0028 to 0.0013.
AUTO_SIGMA = {"imitation": TuneConfig.sigma, "aggregated": 0.03}


def _tuning(cfg: TuningSettings) -> bool:
    return cfg.method != "none"


def _tuned(default: Any, help: str, unit: str = "", **kw: Any) -> Any:
    """A tuning setting: used only with ``--tune cmaes``."""
    return setting(default, help, unit, applies=_tuning, applies_text="--tune cmaes", **kw)


@dataclass(frozen=True)
class TuningSettings:
    """Closed-loop tuning after the fit and aggregation: CMA-ES against the simulated task cost, no expert
    (the ``tune`` section of :class:`neurofuzzy.learn.config.RunConfig`; docs/tuning.md). The tuner's settings
    and the cost's weights default to :class:`~neurofuzzy.learn.tuning.TuneConfig`'s and
    :class:`~neurofuzzy.learn.task_cost.TaskCost`'s (one default each); ``sigma`` 0 picks :data:`AUTO_SIGMA`."""

    method: Literal["none", "cmaes"] = setting("none", "closed-loop tuning after the fit and aggregation "
                                               "(cmaes: CMA-ES on the task cost, no expert)", flag="--tune",
                                               legacy="none")  # fmt: skip
    scenarios: str = setting(f"{SHIPPED}scenarios/train.csv,{SHIPPED}scenarios/cluttered-train.csv,"
                             f"{SHIPPED}scenarios/stress-train.csv", "scenario suites (comma-separated) the "
                             "candidates of --tune cmaes drive (and the safety tuning's with --safety-scenarios '')",
                             metavar="PATHS")  # fmt: skip
    generations: int = _tuned(TuneConfig.generations, "CMA-ES generations at most", "generations", minimum=0)
    population: int = _tuned(TuneConfig.population, "candidates per generation, simulated in one batch",
                             "candidates", minimum=2)  # fmt: skip
    sigma: float = _tuned(0.0, "initial CMA-ES step size in theta units (theta = parameter / scale); 0: 0.15 after "
                          "an imitation-only fit, 0.03 after aggregation", "1", minimum=0)  # fmt: skip
    subset: int = _tuned(TuneConfig.scenarios, "tuning scenarios drawn per generation (0: all)", "scenarios",
                         minimum=0)  # fmt: skip
    patience: int = _tuned(TuneConfig.patience, "stop after this many generations without a better validation "
                           "cost (0: never)", "generations", minimum=0)  # fmt: skip
    dtype: Literal["float32", "float64"] = _tuned(TuneConfig.dtype, "dtype of the tuning simulation (validation "
                                                  "runs in the run's dtype)")  # fmt: skip
    collision: float = _tuned(TaskCost.collision, "cost per unit collision rate", "1", flag="--tune-collision-weight",
                              minimum=0)  # fmt: skip
    spl: float = _tuned(TaskCost.spl, "cost per unit of mean (1 - SPL)", "1", flag="--tune-spl-weight", minimum=0)
    clearance: float = _tuned(TaskCost.clearance, "cost per unit^2 of mean max(0, margin - clearance)^2",
                              "1/units^2", flag="--tune-clearance-weight", minimum=0)  # fmt: skip
    margin: float = _tuned(TaskCost.margin, "clearance below this is penalised", "units",
                           flag="--tune-clearance-margin", minimum=0)  # fmt: skip
    effort: float = _tuned(TaskCost.effort, "cost per degree of mean steering effort", "1/deg",
                           flag="--tune-effort-weight", minimum=0)  # fmt: skip

    def __post_init__(self) -> None:
        check_fields(self)

    def resolved(self, after_aggregation: bool) -> TuningSettings:
        """These settings with ``sigma = 0`` replaced by its :data:`AUTO_SIGMA` value for the start."""
        if self.sigma:
            return self
        return dataclasses.replace(self, sigma=AUTO_SIGMA["aggregated" if after_aggregation else "imitation"])

    def cost(self) -> TaskCost:
        return TaskCost(self.collision, self.spl, self.clearance, self.margin, self.effort)

    def tune_config(self, seed: int, validation_dtype: str) -> TuneConfig:
        return TuneConfig(
            generations=self.generations, population=self.population, sigma=self.sigma or AUTO_SIGMA["imitation"],
            seed=seed,
            scenarios=self.subset, patience=self.patience, dtype=self.dtype, validation_dtype=validation_dtype,
        )  # fmt: skip


class _SaveEveryGeneration:
    """Hands the tuner's state to ``save`` after every generation (the run writes its checkpoint there)."""

    def __init__(self, tuner: CMAESTuner, save: Callable[[dict[str, Any]], None]) -> None:
        self.tuner, self.save = tuner, save

    def on_generation(self, generation: int, scalars: dict[str, float]) -> None:
        self.save(self.tuner.state_dict())


class TuningPhase:
    """CMA-ES on the run's controller against the task cost; the validation suite keeps the best candidate.

    Args:
        controller: the run's controller, tuned in place (its parameters when :meth:`run` starts are the start).
        settings: the :class:`TuningSettings` (``sigma`` 0 resolved: :meth:`TuningSettings.resolved`).
        scenarios: the tuning suite (``settings.scenarios``, read by the run before it starts).
        validation: the run's validation suite.
        robot: the robot and the law.
        seed: the run's seed.
        parametrisation: θ ↔ controller; default :func:`parametrisation_for` (per-rule for a ``TSFuzzyLayer``).
        callbacks: generation callbacks (e.g. :class:`neurofuzzy.views.tuning_board.TuningTensorBoard`).
    """

    def __init__(
        self,
        controller: torch.nn.Module,
        settings: TuningSettings,
        scenarios: Scenarios,
        validation: Scenarios,
        robot: RobotConfig,
        seed: int,
        parametrisation: Parametrisation | None = None,
        callbacks: Iterable[GenerationCallback] = (),
    ) -> None:
        self.controller, self.settings = controller, settings
        self.param = parametrisation if parametrisation is not None else parametrisation_for(controller)
        dtype = str(next(iter(controller.parameters())).dtype).removeprefix("torch.")
        self.config = settings.tune_config(seed, validation_dtype=dtype)
        self.scenarios = scenarios
        self.validation, self.robot = validation, robot
        self.callbacks = list(callbacks)

    def run(self, saved: dict[str, Any] | None, save: Callable[[dict[str, Any]], None]) -> TuneResult:
        """Tune (or go on from the ``saved`` tuner state), calling ``save(state)`` after every generation;
        load the best candidate into the controller and return the result."""
        tuner = CMAESTuner(self.param, self.scenarios, self.validation, self.settings.cost(), self.config, self.robot)
        if saved is not None:
            tuner.load_state_dict(saved)
        progress = TuningProgress(self.config.generations, initial=tuner.state.generation)
        # The checkpoint first: a generation is logged (TensorBoard) once it is saved, so a run killed in between
        # and resumed never logs it twice (it may miss that one generation's points instead).
        tuner.callbacks = [_SaveEveryGeneration(tuner, save), *self.callbacks, progress]
        try:
            result = tuner.run()
        finally:
            progress.close()
        self.param.load(result.theta)
        return result
