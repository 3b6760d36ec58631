"""The closed-loop phases of a training run (see :mod:`neurofuzzy.learn.pipeline` for the state machine)."""

from __future__ import annotations

import logging
import math
from typing import Any

from neurofuzzy.fuzzy.interpretability import interpretability_report
from neurofuzzy.learn.aggregation import demo_share_weights, near_obstacle_weights
from neurofuzzy.learn.floor_projection import project_onto_crossing_floor_
from neurofuzzy.learn.round_step import backtrack
from neurofuzzy.learn.run_report import _is_number, _non_finite_entries, _round_key
from neurofuzzy.learn.run_state import TrainingStoppedError
from neurofuzzy.learn.safety_phase import SafetyPhase, validation_collisions
from neurofuzzy.learn.training import TrainingData
from neurofuzzy.learn.tuning_phase import TuningPhase

log = logging.getLogger("neurofuzzy.train")


class ClosedLoopPhases:
    """The phases after the fit of :class:`~neurofuzzy.learn.pipeline.TrainingRun`: evaluating a round on the
    validation suites, aggregating expert labels, closed-loop tuning and the safety phase. A mixin: it reads and
    writes the run's state, settings and inputs (``self.state``, ``self.cfg``, ``self.inputs``, ``self.layer``)."""

    def current_data(self) -> TrainingData:
        """Demonstrations plus every aggregated round. Sample weights are scaled to mean 1, so weighting shifts
        the emphasis between samples without changing the step size of eq. 14–16 (manual, hybrid).

        DAgger's mixture (``--demo-share``): in round r the demonstrations carry at most ``demo_share ** r`` of
        the total sample weight (:func:`~neurofuzzy.learn.aggregation.demo_share_weights`)."""
        parts = [TrainingData(a["inputs"], a["targets"], a.get("weights")) for a in self.state.aggregated]
        demos = self.inputs.train_demos
        if self.state.demo_weight != 1.0:
            w = demos.weights if demos.weights is not None else demos.inputs.new_ones(len(demos))
            demos = TrainingData(demos.inputs, demos.targets, w * self.state.demo_weight)
        if parts and self.cfg.aggregation.demo_share < 1:
            demos = demo_share_weights(demos, parts, self.cfg.aggregation.demo_share ** len(parts))
        data = TrainingData.concat([demos, *parts])
        if data.weights is None:
            return data
        return TrainingData(data.inputs, data.targets, data.weights / data.weights.mean())

    def _rank_untrained(self) -> None:
        """``--keep-untrained``: the untrained controller (in the layer now) is round -1, kept unless a round
        collides on validation no more often than it plus ``--round-tolerance`` (ties go to the rounds)."""
        st = self.state
        collisions = st.before["closed_loop"]["collision_rate"] + self.cfg.aggregation.tolerance
        st.best_key = [-collisions, -math.inf, -math.inf, -math.inf]
        st.best_parameters = self._parameters()

    def kept_round(self) -> dict[str, Any]:
        """The kept round's validation metrics; round -1 (``--keep-untrained``): the untrained controller's."""
        st = self.state
        if st.best_round < 0:
            return {**st.before["closed_loop"], "imitation_rmse_deg": st.before["imitation_rmse_deg"]}
        return st.rounds[st.best_round]

    def _step(self) -> None:
        """The trust region on a round's refit (:func:`~neurofuzzy.learn.round_step.backtrack`), judged on the
        aggregation suites against the controller the last aggregation drove."""
        st, cfg = self.state, self.cfg
        st.phase = "evaluate"
        st.step = {"step": 1.0}
        if st.driven is None or cfg.aggregation.backtracks == 0:
            return
        step, tries = backtrack(self.layer, st.driven["parameters"], st.driven["stats"],
                                lambda: self.aggregation_rollout()[1], cfg.aggregation.backtracks,
                                cfg.aggregation.tolerance)  # fmt: skip
        st.step = {"step": step, "tries": tries}
        ref = st.driven["stats"]
        said = " ".join(f"{t['step']:g}: {100 * t['success_rate']:.1f}% / {100 * t['collision_rate']:.1f}%"
                        for t in tries)  # fmt: skip
        goes_on = "refit with the demonstrations' weight lowered" if self._refits_after_refusal() else "stop"
        refused = f"no step taken: the controller stays and the aggregation rounds {goes_on}"
        verdict = f"step {step:g} taken" if step else refused
        log.info("round %d: the refit on the aggregation suites (success / collision; before %.1f%% / %.1f%%): %s; "
                 "%s", st.round, 100 * ref["success_rate"], 100 * ref["collision_rate"], said, verdict)  # fmt: skip

    def _evaluate(self) -> None:
        st, cfg = self.state, self.cfg
        metrics = self._measured()
        metrics["step"] = st.step.get("step", 1.0)
        metrics["samples"] = len(self.inputs.train_demos) + sum(len(a["targets"]) for a in st.aggregated)
        metrics["best_epoch"] = self.trainer.state.best_epoch
        st.rounds.append(metrics)
        key = _round_key(metrics, cfg.validation.clearance_target)
        if not st.best_key or key > st.best_key:
            st.best_round, st.best_key = st.round, key
            st.best_parameters = self._parameters()
        log.info(
            "round %d on the validation suite: success %.1f%%, collision %.1f%%, SPL %.3f, imitation RMSE %.2f deg",
            st.round, 100 * metrics["success_rate"], 100 * metrics["collision_rate"], metrics["spl"],
            metrics["imitation_rmse_deg"],
        )  # fmt: skip
        scalars = {f"closed_loop/{k}": float(v) for k, v in metrics.items() if _is_number(v)}
        self._after_checkpoint.append(("on_round_end", st.round, self.layer, scalars))
        if st.round < cfg.aggregation.rounds and metrics["step"] > 0:
            st.phase = "aggregate"
        elif self._refits_after_refusal():
            self._lower_demo_weight()
        else:
            st.phase = "tune" if cfg.tune.method != "none" else "safety"
            if st.best_round < 0:
                before = st.before["closed_loop"]
                log.warning("no round drives the validation suite better than the untrained controller (success "
                            "%.1f%%, collision %.1f%%): it is the one kept (--keep-untrained)",
                            100 * before["success_rate"], 100 * before["collision_rate"])  # fmt: skip

    def _refits_after_refusal(self) -> bool:
        """Whether a round whose refit took no step is followed by a refit with the demonstrations' weight
        lowered (rounds left and ``--demo-decay`` > 0) rather than the end of the rounds."""
        return self.state.round < self.cfg.aggregation.rounds and self.cfg.aggregation.demo_decay > 0

    def _lower_demo_weight(self) -> None:
        """No step of this round's refit was taken: its drive is labelled already, so instead of stopping the
        rounds, the next round refits the same data with the demonstrations' weight times ``--demo-decay`` and
        its epoch chosen on the training loss, not on the demonstrator's held-out drives (which would keep the
        fit at the demonstrator the expert disagrees with). A run whose refits are taken is unchanged."""
        st, cfg = self.state, self.cfg
        st.demo_weight *= cfg.aggregation.demo_decay
        log.info("round %d: the demonstrations' weight is now %g (--demo-decay %g); the round refits the same data",
                 st.round + 1, st.demo_weight, cfg.aggregation.demo_decay)  # fmt: skip
        st.round += 1
        st.phase = "fit"
        self.trainer.new_fit()

    def _aggregate(self) -> None:
        st, cfg = self.state, self.cfg
        scenarios = self.inputs.aggregation_scenarios
        samples, stats = self.aggregation_rollout()
        st.driven = {"parameters": self._parameters(), "stats": stats}
        weights = near_obstacle_weights(samples.inputs[:, 1], cfg.data.near_weight, cfg.data.near_distance)
        entry = {"inputs": samples.inputs, "targets": samples.targets}
        if weights is not None:
            entry["weights"] = weights
        st.aggregated.append(entry)
        log.info(
            "round %d: aggregated %d expert labels from %d scenarios (success %.1f%%, collision %.1f%%)",
            st.round + 1, len(samples), len(scenarios), 100 * stats["success_rate"], 100 * stats["collision_rate"],
        )  # fmt: skip
        st.round += 1
        st.phase = "fit"
        self.trainer.new_fit()

    def _tune(self) -> None:
        """Closed-loop tuning from the best round's controller; the tuned one becomes the result."""
        st, cfg = self.state, self.cfg
        self.layer.load_state_dict(st.best_parameters)
        settings = cfg.tune.resolved(after_aggregation=cfg.aggregation.rounds > 0)
        phase = TuningPhase(self.layer, settings, self.inputs.tuning_scenarios, self.inputs.validation_scenarios,
                            cfg.robot, cfg.seed, callbacks=self.tuning_callbacks)  # fmt: skip

        def save(tuner_state: dict[str, Any]) -> None:
            st.tuner = tuner_state
            self.save_checkpoint()

        result = phase.run(st.tuner, save)
        if bad := _non_finite_entries(self.layer.state_dict()):
            raise TrainingStoppedError(f"tuning: the best candidate (generation {result.generation}) has non-finite "
                                       f"{', '.join(bad)}; nothing was written (the checkpoint in {self.out} is "
                                       "kept)")  # fmt: skip
        metrics = self._measured()
        st.tuned = {**metrics, "generation": result.generation, "generations": result.generations,
                    "stopped": result.stopped, "validation_cost": result.validation["cost"],
                    "sigma": settings.sigma, "parameters": phase.param.dim}  # fmt: skip
        st.best_parameters = self._parameters()
        st.phase = "safety"
        log.info(
            "tuned %d parameters (%s, best generation %d of %d) on the validation suite: success %.1f%%, "
            "collision %.1f%%, SPL %.3f", phase.param.dim, result.stopped, result.generation, result.generations,
            100 * metrics["success_rate"], 100 * metrics["collision_rate"], metrics["spl"],
        )  # fmt: skip

    def _simulated_runs(self) -> int:
        """Scenario runs (one robot, one scenario, to its end) a run of the configured rounds simulates: the
        validation suite per round, the aggregation scenarios per aggregation, the tuning candidates and their
        validation. Rounds that stopped early (no step taken) count as done: the safety budget follows the run's
        time target, and such a run, whose rounds went wrong, is the one that needs it (the keyboard drives of
        seed 1 stopped after 4 rounds and left the safety phase 2 generations)."""
        st, cfg = self.state, self.cfg
        rounds = max(len(st.rounds), cfg.aggregation.rounds + 1)  # round 0 (the first fit) and the aggregations
        runs = len(self.inputs.validation_scenarios) * (rounds + 1)  # + the start, measured "before"
        runs += len(self.inputs.aggregation_scenarios) * (rounds - 1)
        if st.tuned:
            n_tune = len(self.inputs.tuning_scenarios)
            per_generation = cfg.tune.population * (min(cfg.tune.subset, n_tune) or n_tune)
            runs += st.tuned["generations"] * (per_generation + 2 * len(self.inputs.validation_scenarios))
        return runs

    def _project_onto_final_floor(self) -> bool:
        """``--final-min-crossing``: the kept controller projected onto that floor of every neighbouring pair's
        crossing (its coverage), its consequents re-solved to keep its outputs on the training states
        (:func:`~neurofuzzy.learn.floor_projection.project_onto_crossing_floor_`); True when it was. Deterministic,
        and a controller already on the floor is left as it is, so a resumed safety phase projects the same."""
        floor = self.cfg.controller.final_min_crossing
        layer = self.layer
        if not floor or not (layer.shares_terms and layer.constrained):
            return False
        before = interpretability_report(layer)["inputs"]
        data = self.current_data()
        change = project_onto_crossing_floor_(layer, floor, data.inputs, data.weights)
        after = interpretability_report(layer)["inputs"]
        said = ", ".join(f"{k} {before[k]['coverage']:.3f} -> {after[k]['coverage']:.3f}" for k in after)
        if change is not None:
            said += (f"; the consequents re-solved to its outputs before on the {len(data)} training states: "
                     f"weighted rms change {change['projected_rms']:.2f} -> {change['resolved_rms']:.2f} "
                     "deg")  # fmt: skip
        log.info("the kept controller projected onto a crossing floor of %g: coverage %s", floor, said)
        return True

    def _safety(self) -> None:
        """No silent unsafe controller: if the kept controller collides on validation or passes closer than the
        safety margin, tune it on the safety suites (:mod:`neurofuzzy.learn.safety_phase`), then drive validation
        again."""
        st, cfg = self.state, self.cfg
        self.layer.load_state_dict(st.best_parameters)
        kept = st.tuned or self.kept_round()
        val = self.inputs.validation_scenarios
        projected = self._project_onto_final_floor()
        if projected:
            kept = self._measured()
            st.safe = dict(kept)
            st.best_parameters = self._parameters()
        margin = cfg.safety.margin
        if kept["collision_rate"] == 0 and kept["min_clearance"] >= margin:
            st.validation = {"collisions": 0, "scenarios": len(val), "ids": [], "near_misses": 0, "near_miss_ids": []}
        else:
            st.validation = validation_collisions(self.layer, val, cfg.robot, self.validation_result(), margin)
        st.validation["collisions_kept"] = st.validation["collisions"]
        st.validation["near_misses_kept"] = st.validation["near_misses"]
        if (st.validation["collisions"] or st.validation["near_misses"]) and cfg.safety.tuning:
            log.info("the kept controller collides in %d of %d validation scenarios and passes closer than %g in %d "
                     "more: safety tuning on the safety suites (%d scenarios)", st.validation["collisions"], len(val),
                     margin, st.validation["near_misses"], len(self.inputs.safety_scenarios))  # fmt: skip
            phase = SafetyPhase(self.layer, cfg.safety, self.inputs.safety_scenarios, cfg.robot, cfg.seed,
                                margin=cfg.validation.clearance_target)  # fmt: skip

            def save(state: dict[str, Any]) -> None:
                st.safety = state
                self.save_checkpoint()

            summary = phase.run(st.safety, save, budget_runs=int(cfg.safety.budget * self._simulated_runs()))
            metrics = self._measured()
            st.safe = {**metrics, **summary}
            st.best_parameters = self._parameters()
            after = validation_collisions(self.layer, val, cfg.robot, self.validation_result(), margin)
            st.validation.update(after, safety_tuning=summary)
            log.info(
                "safety tuning (%s; %d generations, safety-suite collisions %d -> %d, near misses %d -> %d): "
                "validation success %.1f%%, collisions %d of %d, near misses %d, SPL %.3f", summary["stopped"],
                summary["generations"], summary["tuning_collisions_before"], summary["tuning_collisions_after"],
                summary["tuning_near_misses_before"], summary["tuning_near_misses_after"],
                100 * metrics["success_rate"], after["collisions"], len(val), after["near_misses"], metrics["spl"],
            )  # fmt: skip
        st.phase = "done"
