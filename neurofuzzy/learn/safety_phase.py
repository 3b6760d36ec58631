"""No silent unsafe controller: closed-loop safety tuning of a run's kept controller, on the safety suites.

After the aggregation rounds (and ``--tune cmaes``) the run drives its kept controller through the validation
suites. If it collides in any of them, or passes closer than the safety margin (``--safety-margin``, units) to an
obstacle, the run does not stop there: it tunes that controller with CMA-ES
(:class:`~neurofuzzy.learn.tuning.CMAESTuner`, the task cost of issue 11 with a heavier collision weight) on the
**safety suites** (``--safety-scenarios``: the one-obstacle and cluttered training suites and the large stress
training suite, 2,100 scenarios), never on
validation, which stays the check it reports. Within the phase a pass closer than the safety margin is *unsafe*
and counts as a collision (in the cost's collision rate, the working set and the stop): a controller tuned only
until its training scenarios were collision-free still grazed validation scenarios it had not seen, by a few
hundredths of a unit (docs/safety.md), so the phase asks the safety suites for a margin that leaves room for what
it has not seen. The search works on a *working set*: every safety scenario the controller is unsafe in or passes
closer than the clearance target, plus a seeded sample of the others (so a fix of the hard cases is not paid for
elsewhere); the best candidate on the working set is kept. Whenever it is safe there, it drives the whole tuning
suites: safe there ends the phase, else the new unsafe scenarios join the working set and the search restarts
from it. When the safety suites are safe and ``--safety-draws`` asks for it, fresh draws of the stress and
several-disc generators (seeds no shipped suite uses) join them, once, if the budget covers 100 looks at the
joined suites (without the expert in the loop it does; with it, it does not), and the search goes on from the
unsafe draws: a controller safe on 2,100 scenarios still collided in about 1 of 1,400 it had not seen. A search
whose best unsafe rate on the working set has not fallen in 30 generations first takes in the unsafe safety
scenarios outside its working set, else restarts from its best candidate with twice the population (IPOP-CMA-ES);
when the restarted search stalls again without lowering the rate it restarted at, the phase ends. A phase that
ends on its budget (or that stall) hands back the best of its looks at the whole safety suites.
Otherwise a scenario-run budget (``--safety-budget``, a multiple of what the run simulated before, so the
phase stays within the run's own time scale) or a generation cap (``--safety-generations``; it binds only where
that budget is large, without the expert) ends it. The validation suites are then driven again and the run
reports what they say (:func:`validation_collisions`): ``metrics.json`` ``validation`` (collisions and near
misses), the last line of ``train.py`` (collisions), and with ``--require-safe`` exit status 3.

Deterministic (seeded CMA-ES, seeded sample, limits counted in scenario runs and generations, not seconds), and
resumable generation by generation: :meth:`SafetyPhase.run` takes the state :meth:`SafetyPhase.run` last handed
to ``save``.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import torch

from neurofuzzy.learn.parametrisation import Parametrisation, parametrisation_for
from neurofuzzy.learn.population import simulate_population
from neurofuzzy.learn.task_cost import TaskCost
from neurofuzzy.learn.tuning import CMAESTuner, TuneConfig, TunerState
from neurofuzzy.settings import check_fields, setting
from neurofuzzy.shipped import SHIPPED
from neurofuzzy.world.evaluation import run_controller
from neurofuzzy.world.navigation import RobotConfig
from neurofuzzy.world.scenario_generators import generate_cluttered
from neurofuzzy.world.scenarios import Scenarios
from neurofuzzy.world.simulator import Outcome, SimulationResult
from neurofuzzy.world.stress_suites import solvable_stress

log = logging.getLogger("neurofuzzy.train")

#: Seeds of the fresh draws that join the safety suites (:attr:`SafetySettings.draws`).
DRAWS_STRESS_SEED, DRAWS_CLUTTERED_SEED = 40, 41
#: The draws join only when the phase's budget covers this many looks at the joined suites.
DRAWS_LOOKS = 100

#: A search whose working-set unsafe rate has not fallen in this many generations restarts from its best with twice
#: the population (IPOP-CMA-ES). Without the expert only the two phases that spent the cap stalled this long
#: (127 and 128 generations; every other search's longest stall was 25 or shorter). At a stall the unsafe
#: scenarios outside the working set join it first; a restarted search that stalls again at the rate it
#: restarted at ends the phase.
STALL_GENERATIONS = 30

#: Exit status of ``train.py --require-safe`` when the final controller still collides on validation.
UNSAFE_EXIT = 3


def _enabled(cfg: SafetySettings) -> bool:
    return cfg.tuning


@dataclass(frozen=True)
class SafetySettings:
    """What a run does when its kept controller collides on validation (the ``safety`` section)."""

    tuning: bool = setting(True, "if the kept controller collides on a validation scenario, tune it with CMA-ES "
                           "on the safety suites (--safety-scenarios; never on validation) until they are "
                           "collision-free or the budget is spent", flag="--safety-tuning")  # fmt: skip
    generations: int = setting(150, "CMA-ES generations at most for that tuning (150: without the expert the "
                               "budget below is large; 30 left every run unsafe on validation and 90 stopped 8 of "
                               "21, docs/safety.md)",
                               "generations", minimum=1,
                               flag="--safety-generations", applies=_enabled,
                               applies_text="--safety-tuning")  # fmt: skip
    sigma: float = setting(0.1, "its initial CMA-ES step size (theta units; 0.1: with 0.03 the searches stalled "
                           "and left more collisions on fresh validation draws, docs/safety.md)", "1",
                           exclusive_minimum=0,
                           flag="--safety-sigma", applies=_enabled, applies_text="--safety-tuning")  # fmt: skip
    sample: int = setting(50, "working set beside the collisions: this many closest passes under the clearance "
                          "target and this many other safety scenarios",
                          "scenarios", minimum=0, flag="--safety-sample", applies=_enabled,
                          applies_text="--safety-tuning")  # fmt: skip
    margin: float = setting(0.5, "a pass closer than this to an obstacle is unsafe: on validation it starts the "
                            "safety tuning as a collision does; once the safety suites are collision-free the tuning "
                            "goes on, within its budget, until no pass there is closer (0: collisions only)",
                            "units", minimum=0, flag="--safety-margin", legacy=0.0, applies=_enabled,
                            applies_text="--safety-tuning")  # fmt: skip
    collision: float = setting(20.0, "its cost per unit collision rate (the task cost of --tune, heavier on "
                               "collisions)", "1", minimum=0, flag="--safety-collision-weight", applies=_enabled,
                               applies_text="--safety-tuning")  # fmt: skip
    scenarios: str = setting(f"{SHIPPED}scenarios/train.csv,{SHIPPED}scenarios/cluttered-train.csv,"
                             f"{SHIPPED}scenarios/stress-train-large.csv", "scenario suites (comma-separated) the "
                             "safety tuning drives ('': those of --tune-scenarios)", metavar="PATHS", legacy="",
                             flag="--safety-scenarios", applies=_enabled, applies_text="--safety-tuning")  # fmt: skip
    budget: float = setting(12.0, "and at most this many times the scenario runs the run has simulated so far "
                            "(aggregation, validation, --tune): the run's time target, deterministic (12: "
                            "docs/safety.md, the budget doubled again)", "1",
                            exclusive_minimum=0, flag="--safety-budget", applies=_enabled,
                            applies_text="--safety-tuning")  # fmt: skip
    draws: int = setting(6000, "fresh stress draws (seed 40; and a sixth as many several-disc draws, seed 41) that "
                         "join the safety suites once they are safe, when the budget covers 100 looks at the joined "
                         "suites (without the expert it does; with it, about 169,000 runs, it does not); the tuning "
                         "then goes on until they are safe too (6000: fresh validation collisions 119 -> 40 of 21 x "
                         "8,000 without the expert, docs/safety.md; 0: off, e.g. for --safety-scenarios of another "
                         "world)", "scenarios", minimum=0, flag="--safety-draws", legacy=0, applies=_enabled,
                         applies_text="--safety-tuning")  # fmt: skip
    require_safe: bool = setting(False, "exit with status 3 when the final controller still collides on a "
                                 "validation scenario", flag="--require-safe")  # fmt: skip

    def __post_init__(self) -> None:
        check_fields(self)

    def cost(self, near_miss: float = 0.0) -> TaskCost:
        """The phase's task cost; ``near_miss`` (units): passes closer than this count as collisions."""
        return TaskCost(collision=self.collision, near_miss=near_miss)


def validation_collisions(
    controller: torch.nn.Module | None,
    scenarios: Scenarios,
    robot: RobotConfig,
    result: SimulationResult | None = None,
    margin: float = 0.0,
) -> dict[str, Any]:
    """``{"collisions": k, "scenarios": n, "ids": [...], "near_misses": m, "near_miss_ids": [...]}``: the
    validation scenarios ``controller`` collides in, and those it passes closer than ``margin`` (units) without
    colliding (``result``: its drive through ``scenarios``, when it was already simulated; ``controller`` is then
    unused)."""
    if result is None:
        result = run_controller(controller, scenarios, robot)
    collided = result.outcome.to("cpu") == Outcome.COLLISION
    near = ~collided & (result.min_clearance.to("cpu") < margin)
    hit, close = torch.nonzero(collided).flatten().tolist(), torch.nonzero(near).flatten().tolist()
    return {"collisions": len(hit), "scenarios": len(scenarios), "ids": [scenarios.ids[i] for i in hit],
            "near_misses": len(close), "near_miss_ids": [scenarios.ids[i] for i in close]}  # fmt: skip


def unsafe_line(validation: dict[str, Any]) -> str:
    """The last line of a run whose controller collides on validation ('' when it does not)."""
    k, n = validation["collisions"], validation["scenarios"]
    if not k:
        return ""
    ids = ", ".join(validation["ids"][:5]) + (", ..." if k > 5 else "")
    return (f"WARNING: the controller collides in {k} of {n} validation scenarios ({ids}); it is not safe "
            "(metrics.json: validation.collisions)")  # fmt: skip


class SafetyPhase:
    """CMA-ES on the hard part of the safety suites until they are safe (module docstring).

    Args:
        controller: the kept controller, tuned in place.
        settings: the run's :class:`SafetySettings`.
        scenarios: the safety suites (float64 on the CPU is what the tuner uses).
        robot: the robot and the law.
        seed: the run's seed (CMA-ES and the working set's sample).
        margin: clearance (units) under which a safety scenario counts as hard (the clearance target; the
            safety margin, ``settings.margin``, under which it is unsafe, is smaller).
        parametrisation: θ ↔ controller; default :func:`parametrisation_for`.
    """

    def __init__(
        self,
        controller: torch.nn.Module,
        settings: SafetySettings,
        scenarios: Scenarios,
        robot: RobotConfig,
        seed: int,
        margin: float = 1.0,
        parametrisation: Parametrisation | None = None,
    ) -> None:
        self.controller, self.settings, self.robot, self.seed, self.margin = controller, settings, robot, seed, margin
        self.base = self.scenarios = scenarios.to("cpu", torch.float64)
        self.budget = float("inf")
        self.param = parametrisation if parametrisation is not None else parametrisation_for(controller)
        self._last_drive: tuple[tuple[str, bytes], tuple[torch.Tensor, torch.Tensor]] | None = None

    def _drive_all(self, theta: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Outcome and smallest clearance ``(S,)`` of one θ ``(D,)`` on every safety scenario (float64). The drive
        is deterministic: a θ driven before (the best candidate found collision-free and then kept at the end) is
        not driven again; the budget counts it all the same, so the result does not depend on this."""
        key = (str(theta.dtype), theta.detach().to("cpu").contiguous().numpy().tobytes())
        if self._last_drive is None or self._last_drive[0] != key:  # the last θ is the one that recurs
            result = simulate_population(self.param.population(theta.reshape(1, -1)), 1, self.scenarios,
                                         self.robot, dtype=torch.float64, threads=1)  # fmt: skip
            self._last_drive = (key, (result.outcome[0], result.min_clearance[0]))
        return self._last_drive[1]

    def _counts(
        self, theta: torch.Tensor, margin: float, st: dict[str, Any] | None = None
    ) -> tuple[int, int, int, list[int]]:
        """``(collisions, near misses, unsafe runs, working set)`` of θ on the whole safety suites: near misses
        under the safety margin, unsafe = collisions and passes under ``margin`` (the stage's). With ``st``, θ is
        remembered there when it is the best look yet (:meth:`_remember`)."""
        outcome, clearance = self._drive_all(theta)
        collided = outcome == Outcome.COLLISION
        collisions = int(collided.sum())
        near = int((~collided & (clearance < self.settings.margin)).sum())
        unsafe = int(self._unsafe(outcome, clearance, margin).sum())
        if st is not None:
            self._remember(st, theta, collisions, near)
        return collisions, near, unsafe, self._working_set(outcome, clearance)

    def _remember(self, st: dict[str, Any], theta: torch.Tensor, collisions: int, near: int) -> None:
        """Keep the θ of the fewest collisions (then near misses) among the looks at the whole safety suites as
        they are now (the fresh draws joining starts afresh): a phase that ends on its budget hands back that one
        when its last candidate is worse there (without the expert, far-side s0 ended with 16 collisions of 9,100
        where an earlier look had 10 unsafe passes)."""
        key = [collisions, near]
        best = st.get("best_look")
        if best is None or key < best["key"]:
            st["best_look"] = {"key": key, "theta": theta.clone()}

    def _working_set(self, outcome: torch.Tensor, clearance: torch.Tensor) -> list[int]:
        """Every collision, the ``settings.sample`` closest passes under the clearance target (near misses
        first: they are the closest), and as many of the rest."""
        collided = outcome == Outcome.COLLISION
        close = torch.nonzero(~collided & (clearance < self.margin)).flatten()
        close = close[torch.argsort(clearance[close])[: self.settings.sample]]
        hard = collided.clone()
        hard[close] = True
        easy = torch.nonzero(~hard).flatten()
        g = torch.Generator().manual_seed(self.seed * 1_000_003 + 19)
        sample = easy[torch.randperm(len(easy), generator=g)[: self.settings.sample]]
        return sorted(torch.nonzero(hard).flatten().tolist() + sample.tolist())

    def fresh_draws(self) -> Scenarios:
        """The fresh draws :attr:`SafetySettings.draws` asks for (float64, CPU): stress (seed 40) and a sixth as
        many several-disc scenarios (seed 41). Seeds apart from every shipped suite's (1-3, 11-13, 30-32) and from
        ``bench/bench_fresh_validation.py``'s."""
        n = self.settings.draws
        parts = [solvable_stress(n, seed=DRAWS_STRESS_SEED, prefix="safety-draw-")]
        if n // 6:
            parts.append(generate_cluttered(n // 6, seed=DRAWS_CLUTTERED_SEED, prefix="safety-draw-c"))
        return Scenarios.concat(parts).to("cpu", torch.float64)

    def _extend(self) -> None:
        """The safety suites become the shipped ones followed by the fresh draws (indices of the first stay)."""
        self.scenarios = Scenarios.concat([self.base, self.fresh_draws()])
        self._last_drive = None

    def _can_extend(self, st: dict[str, Any]) -> bool:
        n = self.settings.draws
        joined = len(self.base) + n + n // 6
        return n > 0 and not st.get("extended", False) and self.budget >= DRAWS_LOOKS * joined

    def _tuner(self, working: list[int], start: torch.Tensor, restart: int, margin: float, ipop: int) -> CMAESTuner:
        """The search of restart ``restart`` from ``start`` on the working set; after ``ipop`` stall restarts its
        population is 16 x 2 ** ipop."""
        self.param.load(start)
        s = self.settings
        config = TuneConfig(generations=s.generations, population=16 * 2**ipop, sigma=s.sigma,
                            seed=self.seed + 7919 * restart,
                            scenarios=0, patience=0, dtype="float32", validation_dtype="float64")  # fmt: skip
        subset = self.scenarios.select(working)
        return CMAESTuner(self.param, subset, subset, s.cost(margin), config, self.robot)

    def _stalled(self, st: dict[str, Any], rate: float) -> bool:
        """Whether the search's best unsafe rate on the working set (collisions, and passes under the stage's
        margin) has not fallen in :data:`STALL_GENERATIONS` generations while above 0."""
        if st.get("stall_rate") is None or rate < st["stall_rate"]:
            st.update(stall_rate=rate, stall=0)
            return False
        st["stall"] = st.get("stall", 0) + 1
        return rate > 0 and st["stall"] >= STALL_GENERATIONS

    def _unsafe_outside(self, st: dict[str, Any], theta: torch.Tensor, margin: float) -> list[int]:
        """The safety scenarios where θ collides or passes under ``margin`` that the working set lacks (a look at
        the whole suites, remembered as one). The working set is refreshed only when its search is safe there, so
        a search stuck on one scenario would otherwise never see the others its candidates have made unsafe."""
        self._counts(theta, margin, st)
        unsafe = torch.nonzero(self._unsafe(*self._drive_all(theta), margin)).flatten().tolist()
        return sorted(set(unsafe) - set(st["working"]))

    @staticmethod
    def _unsafe(outcome: torch.Tensor, clearance: torch.Tensor, margin: float) -> torch.Tensor:
        """Bool ``(S,)``: the runs that collide or pass closer than ``margin`` (units)."""
        return (outcome == Outcome.COLLISION) | (clearance < margin)

    @staticmethod
    def _restart_from_best(st: dict[str, Any], ts: TunerState, **changes: Any) -> None:
        """The search ends here and a new one (the next restart's seed) begins from its best candidate; its
        generations count towards the cap. ``changes`` go into the state too (a grown working set, say)."""
        st.update(start=ts.best_theta.clone(), restart=st["restart"] + 1, spent=st["spent"] + ts.generation,
                  tuner=None, **changes)  # fmt: skip

    def _after_stall(self, st: dict[str, Any], tuner: CMAESTuner, margin: float) -> bool:
        """What follows a stall, from the search's best candidate: the unsafe scenarios outside the working set
        join it; else, unless this is a stall restart's search that stalled again (the phase ends), the search
        restarts with twice the population. True when a new search begins."""
        ts = tuner.state
        rate = ts.best_validation["collision_rate"]
        outside = self._unsafe_outside(st, ts.best_theta, margin)
        st["runs"] += len(self.scenarios)
        if outside:
            log.info("safety tuning: the search has stalled; the %d unsafe safety scenarios outside its working set "
                     "join it", len(outside))  # fmt: skip
            self._restart_from_best(st, ts, working=sorted(set(st["working"]) | set(outside)))
            return True
        if self._stalled_again(st, rate):
            self._finish(st, tuner, f"the search stalled again at the same unsafe rate after a restart with "
                                    f"{tuner.config.population} candidates")  # fmt: skip
            return False
        log.info("safety tuning: the working set's unsafe rate has not fallen in %d generations; the search "
                 "restarts from its best with twice the population (IPOP-CMA-ES)", STALL_GENERATIONS)  # fmt: skip
        self._restart_from_best(st, ts, ipop=st.get("ipop", 0) + 1, ipop_at=[rate, len(st["working"])])
        return True

    @staticmethod
    def _stalled_again(st: dict[str, Any], rate: float) -> bool:
        """Whether the search that stalled is a stall restart's that never lowered the unsafe rate it restarted
        at, on the same working set: a larger population found nothing either, and doubling it again would only
        double the cost of each fruitless generation (far-side s0 without the expert spent 15 minutes on
        populations of 64-256 that way)."""
        at = st.get("ipop_at")
        return at is not None and at[1] == len(st["working"]) and rate >= at[0]

    def _margin(self, st: dict[str, Any]) -> float:
        """The margin of the phase's stage: 0 (collisions only) first, then the safety margin."""
        return self.settings.margin if st.get("stage", 0) else 0.0

    def _next_stage(self, st: dict[str, Any], theta: torch.Tensor) -> bool:
        """After the stage's criterion holds on every safety scenario at ``theta``: the collision-free stage goes
        on to the margin when there is one and a pass is under it (True: the search restarts from ``theta``);
        otherwise the phase ends, safe."""
        st["start"] = theta.clone()
        if not st.get("stage", 0) and self.settings.margin > 0:
            outcome, clearance = self._drive_all(theta)
            if bool((clearance < self.settings.margin).any()):
                st.update(stage=1, working=sorted(set(self._working_set(outcome, clearance)) | set(st["working"])),
                          restart=st["restart"] + 1, tuner=None)  # fmt: skip
                log.info("safety tuning: the safety suites are collision-free; on to the margin of %g units",
                         self.settings.margin)  # fmt: skip
                return True
            st["stage"] = 1  # no pass under the margin either
        if self._can_extend(st):
            self._extend()
            st.pop("best_look", None)  # the looks before were at the shipped suites alone
            st["extended"] = True
            _, _, unsafe, working = self._counts(theta, self._margin(st), st)
            st["runs"] += len(self.scenarios)
            log.info("safety tuning: the safety suites are safe; %d fresh draws join them, unsafe in %d",
                     len(self.scenarios) - len(self.base), unsafe)  # fmt: skip
            if unsafe:
                st.update(working=sorted(set(working) | set(st["working"])), restart=st["restart"] + 1,
                          tuner=None)  # fmt: skip
                return True
        st.update(tuner=None, stopped=f"the safety suites are safe ({self._safe_text(st)})")
        return False

    def run(
        self, saved: dict[str, Any] | None, save: Callable[[dict[str, Any]], None], budget_runs: int | None = None
    ) -> dict[str, Any]:
        """Tune (or go on from ``saved``); the best candidate is loaded into the controller.

        ``budget_runs`` bounds the simulated scenario runs (one robot driving one scenario to its end) the
        phase may spend besides ``settings.generations``: a full look at the safety suites costs S, a
        generation (P + 2) x the working set. Returns a summary: ``generations`` spent, ``restarts``,
        ``working_set`` size, ``runs`` spent, ``tuning_collisions_before`` / ``_after`` and
        ``tuning_near_misses_before`` / ``_after`` (on the whole safety suites), ``sigma`` (the initial CMA-ES
        step it used) and ``stopped`` (why)."""
        budget = self.budget = budget_runs if budget_runs is not None else float("inf")
        st = dict(saved) if saved is not None else {}
        if st.get("extended", False):
            self._extend()
        n_all = len(self.scenarios)
        if not st:
            start = self.param.project(self.param.initial().reshape(1, -1))[0]
            st = {"start": start, "working": [], "restart": 0, "spent": 0, "runs": 0, "tuner": None, "before": None,
                  "after": None, "near_before": None, "near_after": None, "stage": 0, "stopped": ""}  # fmt: skip
            if budget < 2 * n_all:
                st["stopped"] = (f"the budget ({budget} scenario runs) does not cover two looks at the {n_all} "
                                 "safety scenarios")  # fmt: skip
            else:
                before, near, _, working = self._counts(start, 0.0, st)
                st.update(before=before, after=before, near_before=near, near_after=near, working=working, runs=n_all)
                if before == 0:
                    self._next_stage(st, start)
        while not st["stopped"]:
            n_all = len(self.scenarios)  # the fresh draws may have joined
            margin = self._margin(st)
            tuner = self._tuner(st["working"], st["start"], st["restart"], margin, st.get("ipop", 0))
            per_generation = (tuner.config.population + 2) * len(st["working"])
            if st["tuner"] is None and st["runs"] + len(st["working"]) + per_generation + n_all > budget:
                # a new search could not score its start, run a generation and take a last look
                self._end(st, st["start"], f"the budget of {budget} scenario runs is spent")
                break
            if st["tuner"] is not None:
                tuner.load_state_dict(st["tuner"])
            else:
                st["runs"] += len(st["working"])  # begin() scores the start on the working set
                st.update(stall=0, stall_rate=None)
            tuner.begin()
            restart = False
            while not st["stopped"]:
                if st["spent"] + tuner.state.generation >= self.settings.generations:
                    self._finish(st, tuner, f"the budget of {self.settings.generations} generations is spent")
                    break
                if st["runs"] + per_generation + n_all > budget:  # room for the generation and a last look
                    self._finish(st, tuner, f"the budget of {budget} scenario runs is spent")
                    break
                tuner.step()
                st["runs"] += per_generation
                ts = tuner.state
                log.info("safety tuning generation %d: working set of %d, best cost %.4f, collisions %.1f%%, %d of "
                         "%s scenario runs spent", st["spent"] + ts.generation, len(st["working"]), ts.best_cost,
                         100 * ts.best_validation["collision_rate"], st["runs"], budget)  # fmt: skip
                best = ts.best_validation
                if self._stalled(st, best["collision_rate"]):
                    restart = self._after_stall(st, tuner, margin)
                    break
                if (ts.best_generation == ts.generation and best["collision_rate"] == 0
                        and best["min_clearance"] >= margin):  # fmt: skip
                    collisions, near, unsafe, working = self._counts(ts.best_theta, margin, st)
                    st["runs"] += n_all
                    if unsafe == 0:
                        st.update(spent=st["spent"] + ts.generation, after=collisions, near_after=near)
                        restart = self._next_stage(st, ts.best_theta)
                        break
                    # unsafe elsewhere: those scenarios join the working set and the search restarts from here
                    self._restart_from_best(st, ts, working=sorted(set(working) | set(st["working"])))
                    restart = True
                    break
                st["tuner"] = tuner.state_dict()
                save(dict(st))
            if restart:
                save(dict(st))
        save(dict(st))
        self.param.load(st["start"])
        return {"generations": st["spent"], "restarts": st["restart"], "working_set": len(st["working"]),
                "runs": st["runs"], "budget_runs": budget if budget_runs is not None else None,
                "tuning_collisions_before": st["before"], "tuning_collisions_after": st["after"],
                "tuning_near_misses_before": st.get("near_before"), "tuning_near_misses_after": st.get("near_after"),
                "safety_margin": self.settings.margin, "sigma": self.settings.sigma,
                "margin_stage": bool(st.get("stage", 0)),
                "draws": len(self.scenarios) - len(self.base),
                "tuning_scenarios": len(self.scenarios), "stopped": st["stopped"]}  # fmt: skip

    def _safe_text(self, st: dict[str, Any]) -> str:
        m = self._margin(st)
        return f"collision-free, no pass closer than {m:g}" if m > 0 else "collision-free"

    def _finish(self, st: dict[str, Any], tuner: CMAESTuner, why: str) -> None:
        """End the phase inside a search: its generations are spent, its best candidate is the controller."""
        st["spent"] += tuner.state.generation
        self._end(st, tuner.state.best_theta, why)

    def _end(self, st: dict[str, Any], theta: torch.Tensor, why: str) -> None:
        """End the phase at ``theta`` for the reason ``why``, after a last look at the whole safety suites."""
        collisions, near, _, _ = self._counts(theta, 0.0)
        best = st.get("best_look")
        if best is not None and best["key"] < [collisions, near]:
            log.info("safety tuning: its last candidate collides in %d and nears in %d of the safety scenarios; an "
                     "earlier one, %d and %d, is kept", collisions, near, *best["key"])  # fmt: skip
            theta, (collisions, near) = best["theta"], best["key"]
        st.update(start=theta.clone(), tuner=None, stopped=why, runs=st["runs"] + len(self.scenarios),
                  after=collisions, near_after=near)  # fmt: skip
