"""Closed-loop tuning without an expert: CMA-ES on a task cost measured in the batched simulator.

Each generation, CMA-ES (the ``cmaes`` package) proposes P candidate parameter vectors θ; every candidate is
projected onto the feasible set of its :class:`~neurofuzzy.learn.parametrisation.Parametrisation` (width
floor, strong partition, ...), the P candidates drive the S tuning scenarios together in one batch of P × S
robots (:func:`~neurofuzzy.learn.population.simulate_population`), and a cost of the simulated runs (by default
:class:`~neurofuzzy.learn.task_cost.TaskCost`: collisions, 1 − SPL, a clearance barrier) ranks them. No
demonstration and no expert label is used. After each generation the generation's best candidate and the
distribution mean are scored on the validation suite with the same cost, and the best candidate so far is kept,
starting with the controller as it was (so tuning never returns something worse on validation than its start).

=======================  =========  ==============================================================================
:class:`TuneConfig`      default    meaning
=======================  =========  ==============================================================================
``generations``          150        CMA-ES generations at most
``population``           16         candidates per generation (λ); all simulated in one batch
``sigma``                0.15       initial step size in θ units (θ = parameter / scale; see the parametrisation)
``seed``                 0          CMA-ES sampling and the per-generation scenario subsets
``scenarios``            100        tuning scenarios drawn per generation (0: the whole suite every generation)
``patience``             60         stop after this many generations without a better validation cost (0: never)
``dtype``                float32    dtype of the tuning simulation (the validation runs in ``validation_dtype``)
``validation_dtype``     float64    dtype of the validation runs that choose the best candidate
``threads``              1          CPU threads of the simulation loop (as in ``simulate``)
``projection_penalty``   1.0        CMA-ES is told cost + penalty · ‖θ − project(θ)‖² of the unprojected θ
``max_steps``            0          step limit of the tuning runs (0: the robot's own, 3000)
=======================  =========  ==============================================================================

The tuner's whole state (CMA-ES's mean, covariance, paths, step size and generator; the best candidate; the
history) is :meth:`CMAESTuner.state_dict`, made of tensors, numbers and lists, so a checkpoint that holds it loads
with ``torch.load(weights_only=True)`` and a resumed run gives the same result as one that was not interrupted.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import sys
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, NamedTuple, Protocol

import numpy as np
import torch
from cmaes import CMA

from neurofuzzy.learn.cma_state import cma_from_state_dict, cma_state_dict
from neurofuzzy.learn.parametrisation import Parametrisation, parametrisation_for
from neurofuzzy.learn.population import PopulationResult, simulate_population
from neurofuzzy.learn.task_cost import TaskCost
from neurofuzzy.world.metrics import optimal_lengths
from neurofuzzy.world.navigation import DEFAULT_CONFIG, RobotConfig
from neurofuzzy.world.scenarios import TRAIN_PATH, VALIDATION_PATH, Scenarios, load_scenarios

log = logging.getLogger("neurofuzzy.tune")

#: A cost: the simulated runs of P candidates -> ``(P,)`` costs, lower is better (see :class:`TaskCost`).
CostFunction = Callable[[PopulationResult], torch.Tensor]


@dataclass(frozen=True)
class TuneConfig:
    """Settings of a tuning run (see the module table). Their defaults are the run's too: ``train.py --tune
    cmaes`` (:class:`neurofuzzy.learn.tuning_phase.TuningSettings`) takes them from here."""

    generations: int = 150
    population: int = 16
    sigma: float = 0.15
    seed: int = 0
    scenarios: int = 100
    patience: int = 60  # 30 stopped an imitation-only run at generation 49 (99.8 % on validation): docs/tuning.md
    dtype: str = "float32"
    validation_dtype: str = "float64"
    threads: int = 1
    projection_penalty: float = 1.0
    max_steps: int = 0

    def __post_init__(self) -> None:
        if self.generations < 0:
            raise ValueError(f"generations must be >= 0, got {self.generations}")
        if self.population < 2:
            raise ValueError(f"population must be >= 2 (CMA-ES recombines the better half), got {self.population}")
        if not self.sigma > 0:
            raise ValueError(f"sigma must be > 0, got {self.sigma}")
        if self.scenarios < 0 or self.patience < 0 or self.max_steps < 0 or self.projection_penalty < 0:
            raise ValueError("scenarios, patience, max_steps and projection_penalty must be >= 0")
        for name in ("dtype", "validation_dtype"):
            if getattr(self, name) not in ("float32", "float64"):
                raise ValueError(f"{name} must be float32 or float64, got {getattr(self, name)!r}")


class GenerationCallback(Protocol):
    """Called after every generation with its scalars (``cost/best``, ``cost/mean``, ``sigma``, ``val/*`` ...)."""

    def on_generation(self, generation: int, scalars: dict[str, float]) -> None: ...


@dataclass
class TunerState:
    """Where a tuning run is (tensors, numbers, strings and lists only)."""

    generation: int = 0
    best_theta: torch.Tensor | None = None
    best_cost: float = math.inf
    best_generation: int = -1
    best_validation: dict[str, float] = field(default_factory=dict)
    since_best: int = 0
    stopped: str = ""
    history: list[dict[str, float]] = field(default_factory=list)


class TuneResult(NamedTuple):
    """What :meth:`CMAESTuner.run` returns.

    ``theta`` ``(D,)`` is the best candidate (projected; already loaded into the controller by :func:`tune`);
    ``generation`` the generation it came from (0: the start); ``validation`` its figures on the validation
    suite (``cost``, ``success_rate``, ``collision_rate``, ``spl``, ``min_clearance`` ...); ``generations`` how
    many ran; ``stopped`` why it stopped; ``history`` one dict of scalars per generation.
    """

    theta: torch.Tensor
    generation: int
    validation: dict[str, float]
    generations: int
    stopped: str
    history: list[dict[str, float]]


def _finite_costs(cost: torch.Tensor, n: int) -> torch.Tensor:
    cost = torch.as_tensor(cost).detach().to("cpu", torch.float64).reshape(-1)
    if cost.shape[0] != n:
        raise ValueError(f"the cost function returned {cost.shape[0]} values for {n} candidates")
    return torch.nan_to_num(cost, nan=math.inf)


class CMAESTuner:
    """CMA-ES over a :class:`Parametrisation`, scored by simulating populations (see the module docstring).

    Args:
        parametrisation: θ ↔ controller (``initial`` gives the start, ``load`` is not called here).
        scenarios: the tuning suite (S scenarios).
        validation: the suite that chooses the best candidate; None: the whole tuning suite.
        cost: ``PopulationResult -> (P,)``; default :class:`TaskCost`.
        config: a :class:`TuneConfig`.
        robot: the robot and the law.
        callbacks: objects with ``on_generation(generation, scalars)``.
    """

    def __init__(
        self,
        parametrisation: Parametrisation,
        scenarios: Scenarios,
        validation: Scenarios | None = None,
        cost: CostFunction | None = None,
        config: TuneConfig | None = None,
        robot: RobotConfig = DEFAULT_CONFIG,
        callbacks: Iterable[GenerationCallback] = (),
    ) -> None:
        self.param = parametrisation
        self.config = cfg = config or TuneConfig()
        self.cost = cost if cost is not None else TaskCost()
        self.robot = robot
        self.tune_robot = dataclasses.replace(robot, max_steps=cfg.max_steps) if cfg.max_steps else robot
        self.callbacks = list(callbacks)
        self.scenarios = scenarios.to("cpu", torch.float64)
        self.validation = (validation if validation is not None else scenarios).to("cpu", torch.float64)
        self.l_opt = optimal_lengths(self.scenarios, robot)
        self.val_l_opt = optimal_lengths(self.validation, robot)
        self.dtype, self.val_dtype = getattr(torch, cfg.dtype), getattr(torch, cfg.validation_dtype)
        self.start = self.param.project(self.param.initial().reshape(1, -1))[0]
        self.optimizer = CMA(
            mean=self.start.numpy().copy(), sigma=cfg.sigma, seed=cfg.seed, population_size=cfg.population
        )
        self.state = TunerState()

    # --- checkpoints ---------------------------------------------------------------------------------------

    def state_dict(self) -> dict[str, Any]:
        """Config, CMA-ES state and tuner state: tensors, numbers, strings, lists and dicts only."""
        return {"config": asdict(self.config), "cma": cma_state_dict(self.optimizer), "state": asdict(self.state)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        saved = TuneConfig(**state["config"])
        if saved != self.config:
            raise ValueError(f"the saved tuner ran with {saved}, not {self.config}")
        self.optimizer = cma_from_state_dict(state["cma"])
        self.state = TunerState(**state["state"])

    # --- scoring -------------------------------------------------------------------------------------------

    def _subset(self, generation: int) -> tuple[Scenarios, torch.Tensor]:
        """The tuning scenarios of a generation: all, or a seeded draw of ``config.scenarios`` of them."""
        k = self.config.scenarios
        if not k or k >= len(self.scenarios):
            return self.scenarios, self.l_opt
        g = torch.Generator().manual_seed(self.config.seed * 1_000_003 + generation)
        index = torch.randperm(len(self.scenarios), generator=g)[:k].sort().values
        return self.scenarios.select(index), self.l_opt[index]

    def score(
        self, theta: torch.Tensor, scenarios: Scenarios, l_opt: torch.Tensor, dtype: torch.dtype, robot: RobotConfig
    ) -> tuple[torch.Tensor, PopulationResult]:
        """Costs ``(P,)`` of the (feasible) candidates ``theta`` ``(P, D)`` on ``scenarios``, and their runs."""
        p = theta.shape[0]
        controller = self.param.population(theta, dtype)
        result = simulate_population(
            controller, p, scenarios, robot, dtype=dtype, threads=self.config.threads, l_opt=l_opt
        )
        return _finite_costs(self.cost(result), p), result

    def _validate(self, theta: torch.Tensor) -> tuple[torch.Tensor, PopulationResult]:
        return self.score(theta, self.validation, self.val_l_opt, self.val_dtype, self.robot)

    def _keep_if_better(self, theta: torch.Tensor, cost: torch.Tensor, result: PopulationResult) -> dict[str, float]:
        """Remember the best of ``theta`` ``(P, D)`` by validation cost; return its validation figures."""
        st = self.state
        j = int(torch.argmin(cost))
        figures = {"cost": float(cost[j]), **{k: float(v[j]) for k, v in result.summary().items()}}
        if figures["cost"] < st.best_cost:
            st.best_theta, st.best_cost = theta[j].clone(), figures["cost"]
            st.best_generation, st.best_validation, st.since_best = st.generation, figures, 0
        else:
            st.since_best += 1
        return figures

    # --- the loop ------------------------------------------------------------------------------------------

    def begin(self) -> None:
        """Generation 0: score the start on the validation suite; it is the best until a candidate beats it."""
        if self.state.best_theta is not None:
            return
        cost, result = self._validate(self.start.reshape(1, -1))
        figures = self._keep_if_better(self.start.reshape(1, -1), cost, result)
        self.state.since_best = 0
        scalars = {"sigma": self.config.sigma, **{f"val/{k}": v for k, v in figures.items()},
                   "val/best_cost": self.state.best_cost}  # fmt: skip
        self._record(scalars)

    def step(self) -> dict[str, float]:
        """One generation: ask, project, simulate the population, tell, validate. Returns its scalars."""
        cfg, st, opt = self.config, self.state, self.optimizer
        st.generation += 1
        raw = np.stack([opt.ask() for _ in range(cfg.population)])  # (P, D)
        theta = torch.from_numpy(raw)
        feasible = self.param.project(theta)
        penalty = cfg.projection_penalty * (theta - feasible).square().sum(1)  # (P,)
        scenarios, l_opt = self._subset(st.generation)
        cost, result = self.score(feasible, scenarios, l_opt, self.dtype, self.tune_robot)
        told = cost + penalty
        opt.tell([(raw[i], float(told[i])) for i in range(cfg.population)])

        i = int(torch.argmin(told))
        mean = self.param.project(torch.from_numpy(opt.mean.copy()).reshape(1, -1))
        val_cost, val_result = self._validate(torch.cat([feasible[i : i + 1], mean]))
        figures = self._keep_if_better(torch.cat([feasible[i : i + 1], mean]), val_cost, val_result)
        train = {k: float(v[i]) for k, v in result.summary().items()}
        finite = cost[torch.isfinite(cost)]
        scalars = {
            "cost/best": float(cost[i]),
            "cost/mean": float(finite.mean()) if len(finite) else math.inf,
            "sigma": float(opt._sigma),
            "penalty/mean": float(penalty.mean()),
            **{f"train/{k}": v for k, v in train.items()},
            **{f"val/{k}": v for k, v in figures.items()},
            "val/best_cost": st.best_cost,
        }
        self._record(scalars)
        return scalars

    def _record(self, scalars: dict[str, float]) -> None:
        self.state.history.append({"generation": float(self.state.generation), **scalars})
        for cb in self.callbacks:
            cb.on_generation(self.state.generation, scalars)

    def finished(self) -> bool:
        """Whether the run has stopped (and why, in ``state.stopped``)."""
        cfg, st = self.config, self.state
        if st.stopped:
            return True
        if st.generation >= cfg.generations:
            st.stopped = f"{cfg.generations} generations"
        elif cfg.patience and st.since_best >= cfg.patience:
            st.stopped = f"no better validation cost in {cfg.patience} generations"
        elif st.generation and self.optimizer.should_stop():
            st.stopped = "CMA-ES converged"
        return bool(st.stopped)

    def run(self) -> TuneResult:
        """Run (or finish, after :meth:`load_state_dict`) the tuning; returns the best candidate."""
        self.begin()
        while not self.finished():
            self.step()
        return self.result()

    def result(self) -> TuneResult:
        st = self.state
        if st.best_theta is None:
            raise RuntimeError("the tuner has not run")
        return TuneResult(st.best_theta.clone(), st.best_generation, dict(st.best_validation), st.generation,
                          st.stopped, list(st.history))  # fmt: skip


class TuningProgress:
    """A tqdm bar over the generations when stderr is a terminal; otherwise a log line every ``every``."""

    def __init__(self, total: int, every: int = 10, initial: int = 0, stream: Any = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.every, self.total = every, total
        self.bar = None
        if getattr(self.stream, "isatty", lambda: False)():
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=initial, unit="gen", desc="tuning", file=self.stream,
                            dynamic_ncols=True)  # fmt: skip

    def on_generation(self, generation: int, scalars: dict[str, float]) -> None:
        if generation == 0:
            log.info("tuning: start on validation: cost %.4f, success %.1f%%, collision %.1f%%, SPL %.3f",
                     scalars["val/cost"], 100 * scalars["val/success_rate"], 100 * scalars["val/collision_rate"],
                     scalars["val/spl"])  # fmt: skip
            return
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix(cost=f"{scalars['cost/best']:.4f}", val=f"{scalars['val/best_cost']:.4f}",
                                 sigma=f"{scalars['sigma']:.3f}")  # fmt: skip
            if generation >= self.total:
                self.close()
        elif generation % self.every == 0 or generation == self.total:
            log.info(
                "tuning generation %d/%d: cost best %.4f mean %.4f, sigma %.3f; validation cost %.4f "
                "(success %.1f%%, collision %.1f%%, SPL %.3f), best so far %.4f",
                generation, self.total, scalars["cost/best"], scalars["cost/mean"], scalars["sigma"],
                scalars["val/cost"], 100 * scalars["val/success_rate"], 100 * scalars["val/collision_rate"],
                scalars["val/spl"], scalars["val/best_cost"],
            )  # fmt: skip

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def tune(
    controller: torch.nn.Module,
    cost: CostFunction | None = None,
    scenarios: Scenarios | None = None,
    *,
    validation: Scenarios | None = None,
    parametrisation: Parametrisation | None = None,
    config: TuneConfig | None = None,
    robot: RobotConfig = DEFAULT_CONFIG,
    callbacks: Sequence[GenerationCallback] = (),
    progress: bool = True,
) -> TuneResult:
    """Tune ``controller`` in place against ``cost`` of its simulated runs — like MATLAB's ``tunefis`` with a
    custom cost function, but every generation's candidates drive together in one batch.

    Args:
        controller: a ``SharedTermLayer`` (its terms and singletons, the strong partition kept for every
            candidate), a ``TSFuzzyLayer`` (per-rule parameters), or any ``nn.Module`` ``(B, 2) -> (B, 1)`` (all
            of its parameters); give ``parametrisation`` for anything else.
        cost: ``PopulationResult -> (P,)``, lower is better (fields ``(P, S)``: ``outcome``, ``steps``,
            ``path_length``, ``min_clearance``, ``steering_effort``; ``spl``, ``success``, ``collided``;
            ``l_opt`` ``(S,)``). Default :class:`TaskCost`.
        scenarios: the tuning suite; default ``data/scenarios/train.csv``.
        validation: the suite that chooses the best candidate; default ``data/scenarios/validation.csv``.
        parametrisation: θ ↔ controller; default :func:`parametrisation_for` ``(controller)``.
        config: a :class:`TuneConfig`.
        robot: the robot and the law.
        callbacks: objects with ``on_generation(generation, scalars)``.
        progress: a progress bar (or log lines) over the generations.

    Returns:
        a :class:`TuneResult`; the best candidate is loaded into ``controller``.
    """
    param = parametrisation if parametrisation is not None else parametrisation_for(controller)
    scenarios = scenarios if scenarios is not None else load_scenarios(TRAIN_PATH)
    validation = validation if validation is not None else load_scenarios(VALIDATION_PATH)
    cfg = config or TuneConfig()
    bar = TuningProgress(cfg.generations) if progress else None
    tuner = CMAESTuner(param, scenarios, validation, cost, cfg, robot, [*callbacks, *([bar] if bar else [])])
    try:
        result = tuner.run()
    finally:
        if bar is not None:
            bar.close()
    param.load(result.theta)
    return result
