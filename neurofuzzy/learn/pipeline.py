"""The whole training run behind ``train.py``: demonstrations -> fit -> closed-loop aggregation rounds -> exports.

Loading and running are separate: :func:`load_inputs` reads every file a run needs (and fails before anything
is written), :class:`TrainingRun` runs. :meth:`TrainingRun.from_config` starts a run, :meth:`TrainingRun.resume`
continues one from its checkpoint with the settings it was started with (:func:`resume_config` says which
options may be given again).

A run is a small state machine whose position is saved in ``checkpoint.pt`` after every epoch and every phase,
so an interrupted run resumes to the same result as one that was not interrupted:

============  ===================================================================================
phase         what happens
============  ===================================================================================
``fit``       the trainer fits the current data (demonstrations + aggregated samples); checkpoint
              after every epoch
``step``      from round 1, the trust region (:mod:`~neurofuzzy.learn.round_step`): the refit drives the
              aggregation suites and is taken whole, halved, or not at all (the rounds then stop)
``evaluate``  the round's controller drives the validation suite; the round with the best
              closed-loop result is remembered: fewest collisions, then most successes, then the
              worst clearance over the suite (counted up to ``clearance_target``), then SPL
``aggregate`` it drives the aggregation scenarios; the expert labels the visited states
``done``      the best round's controller is written with its exports and metrics
============  ===================================================================================

Randomness is seeded per epoch (shuffling) and per split, never drawn from a global generator, which is what
makes resuming exact.

A run owns its folder: :meth:`TrainingRun.from_config` and :meth:`TrainingRun.resume` take its exclusive lock
(:class:`~neurofuzzy.learn.run_folder.RunFolderLock`; a second run on the same folder is refused, naming the
process) and remove the temporaries a killed write left; a new run refuses a folder holding another run's outputs.
Data with no sample to fit, or with no validation drive (unless ``data.allow_no_validation``), is refused before
anything is written.

A non-finite loss, gradient or parameter stops the fit (:class:`~neurofuzzy.learn.training.NumericalError`): the
checkpoint of the last completed epoch is kept and records the stop (``RunState.numerical_stop``), the run raises
:class:`TrainingStoppedError` (one line: where, why, which option to lower), and a ``--resume`` may then change the
``train`` settings, which are otherwise fixed; the optimiser then starts afresh at them. No controller.json of
non-finite numbers is ever written.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Iterable, Mapping
from dataclasses import asdict
from pathlib import Path
from typing import Any

import torch

from neurofuzzy.atomic import atomic_path, write_text_atomic
from neurofuzzy.fuzzy.controller_file import save_controller
from neurofuzzy.fuzzy.interpretability import interpretability_report
from neurofuzzy.fuzzy.shared_layer import FuzzyLayer
from neurofuzzy.learn.aggregation import aggregate
from neurofuzzy.learn.config import RunConfig
from neurofuzzy.learn.resume import (  # noqa: F401 - re-exported: train.py and the tests import them from here
    _flag_of,
    _get,
    read_checkpoint,
    refuse_unused,
    repaired_config,
    resume_config,
    saved_config,
)
from neurofuzzy.learn.run_folder import (
    RunFolderLock,
    check_folder_path,
    refuse_busy,
    refuse_inputs_among_outputs,
    refuse_other_outputs,
    remove_stale_temporaries,
)
from neurofuzzy.learn.run_inputs import _paths, _training_data, input_paths, load_inputs  # noqa: F401
from neurofuzzy.learn.run_phases import ClosedLoopPhases
from neurofuzzy.learn.run_report import _final_scalars, _jsonable, _non_finite_entries, _smaller, summary_table
from neurofuzzy.learn.run_state import (  # noqa: F401
    CHECKPOINT,
    CheckpointError,
    NoLearnableDataError,
    OptionError,
    RunInputs,
    RunState,
    TrainingStoppedError,
)
from neurofuzzy.learn.training import NumericalError, Trainer, TrainingData, evaluate_loss
from neurofuzzy.settings import (
    ConfigError,
    find_setting,
    format_value,
    to_dict,
)
from neurofuzzy.world.evaluation import run_controller
from neurofuzzy.world.expert import ScriptedExpert
from neurofuzzy.world.metrics import METRIC_KEYS, suite_metrics
from neurofuzzy.world.simulator import SimulationResult

log = logging.getLogger("neurofuzzy.train")


def _parameter_key(layer: torch.nn.Module) -> bytes:
    """The exact values (and dtypes, shapes) of a controller's state: equal keys drive alike."""
    parts = []
    for name, t in layer.state_dict().items():
        t = t.detach().to("cpu").contiguous()
        parts += [name.encode(), str(t.dtype).encode(), str(tuple(t.shape)).encode(), t.numpy().tobytes()]
    return b"\0".join(parts)


# --- the run -------------------------------------------------------------------------------------------------


class _EpochRelay:
    """The trainer's one callback: hands each epoch to the run's callbacks, then checkpoints."""

    def __init__(self, run: TrainingRun) -> None:
        self.run = run

    def on_epoch_end(self, epoch: int, layer: FuzzyLayer, scalars: dict[str, float]) -> None:
        self.run.notify("on_epoch_end", epoch, layer, scalars)
        self.run.save_checkpoint()


class TrainingRun(ClosedLoopPhases):
    """One ``train.py`` run in ``cfg.out``; :meth:`run` does it all (or the rest of it, after a resume).

    Args:
        cfg: the run's configuration.
        inputs: what :func:`load_inputs` read for it.
        callbacks: observers (:class:`neurofuzzy.learn.callbacks.TrainingCallback`, or any object with some
            of its methods).
        checkpoint: a checkpoint to continue from (:meth:`resume` reads it).
        changes: settings changed on resume (logged when the run continues).
        lock: the held lock of ``cfg.out`` (:meth:`from_config` and :meth:`resume` take it); released when the
            run ends (:meth:`run`) or by :meth:`close`.
    """

    def __init__(
        self,
        cfg: RunConfig,
        inputs: RunInputs,
        callbacks: Iterable[Any] = (),
        checkpoint: Mapping[str, Any] | None = None,
        changes: Iterable[str] = (),
        lock: RunFolderLock | None = None,
    ) -> None:
        self.cfg, self.inputs = cfg, inputs
        self.out = Path(cfg.out)
        self.lock = lock
        self.removed_temporaries: list[Path] = []  # left by a killed write, removed when the lock was taken
        self.taken_over: list[str] = []  # start files of a run stopped before its first checkpoint
        self.callbacks = list(callbacks)
        self.expert = ScriptedExpert(cfg.robot, margin=cfg.aggregation.expert_margin)
        self.layer = inputs.start
        self.trainer = Trainer(self.layer, cfg.train, [_EpochRelay(self)], seed=cfg.seed)
        self.state = RunState()
        if checkpoint is not None:
            self.state = RunState(**checkpoint["run"])
            # After a numerical stop with new train settings the saved optimiser state (its rates, Adam's moments
            # of the diverging steps) is not carried over: the optimiser starts afresh at the new settings.
            try:
                saved_train = saved_config(checkpoint).train
            except ConfigError:  # a saved value no longer valid, replaced on resume: no optimiser state of it
                saved_train = None
            fresh = saved_train is None or (self.state.numerical_stop is not None and saved_train != cfg.train)
            self.trainer.load_state_dict(checkpoint["trainer"], optimizer=not fresh)
        self.new_changes = list(changes)
        self.tuning_callbacks: list[Any] = []  # generation callbacks of the tuning phase (on_generation)
        self._after_checkpoint: list[tuple[Any, ...]] = []  # events told once the phase is checkpointed
        self._clock = time.perf_counter()
        self._validated: dict[bytes, SimulationResult] = {}  # validation drives by parameter values
        self._rollouts: dict[bytes, tuple[TrainingData, dict[str, float]]] = {}  # aggregation drives, likewise

    @classmethod
    def from_config(cls, cfg: RunConfig, callbacks: Iterable[Any] = ()) -> TrainingRun:
        """A new run: refuses a folder in use by another process or holding a run's outputs, reads the inputs,
        then takes the folder's lock (creating the folder); writes nothing else yet.

        Raises:
            RunFolderError: ``cfg.out`` is not a usable folder, is in use or holds another run's outputs.
            FileExistsError: it holds a run's checkpoint (resume it).
        """
        if not cfg.out:
            raise ValueError("the run needs an output folder (RunConfig.out)")
        out = Path(cfg.out)
        check_folder_path(out)
        refuse_inputs_among_outputs(out, input_paths(cfg))
        refuse_busy(out)
        refuse_other_outputs(out)
        inputs = load_inputs(cfg)  # reads everything before the folder is touched
        lock = RunFolderLock(out).acquire()
        try:
            taken_over = refuse_other_outputs(out)  # again, now that no other run can write there
            removed = remove_stale_temporaries(out)
            run = cls(cfg, inputs, callbacks, lock=lock)
        except BaseException:
            lock.release(remove_if_unused=True)
            raise
        run.removed_temporaries, run.taken_over = removed, taken_over
        return run

    @classmethod
    def resume(
        cls, out: str | Path, given: Mapping[str, Any] | None = None, callbacks: Iterable[Any] = ()
    ) -> TrainingRun:
        """Continue the run in ``out`` with its saved settings; ``given`` are options given again (dotted path ->
        value, see :func:`resume_config`, which raises :class:`OptionError` for a conflicting one).

        Raises:
            FileNotFoundError: no checkpoint in ``out``.
            RunFolderError: another process is using ``out``, or it cannot be written.
            CheckpointError: the checkpoint cannot be read.
        """
        check_folder_path(out)
        if not (Path(out) / CHECKPOINT).is_file():
            raise FileNotFoundError(f"{Path(out) / CHECKPOINT}: no checkpoint to resume from")
        lock = RunFolderLock(out).acquire()
        try:
            checkpoint = read_checkpoint(out)
            state = RunState(**checkpoint["run"])
            try:
                saved, repaired = repaired_config(checkpoint, given or {})
            except ConfigError as e:  # a value refused since (e.g. --lr inf by a version that took it)
                flag = _flag_of(e.name.removeprefix("checkpoint run_config."))
                raise CheckpointError(f"{Path(out) / CHECKPOINT}: its saved settings are not valid ({e}); it "
                                      f"cannot be resumed as it is: give {flag} again with a valid value, or start "
                                      "a new run") from None  # fmt: skip
            cfg, changes = resume_config(saved, {**(given or {}), "out": str(out)}, state)
            changes = repaired + changes
            refuse_inputs_among_outputs(out, input_paths(cfg))
            removed = remove_stale_temporaries(out)
            run = cls(cfg, load_inputs(cfg), callbacks, checkpoint, changes, lock=lock)
        except BaseException:
            lock.release()
            raise
        run.removed_temporaries = removed
        return run

    def close(self) -> None:
        """Release the run folder's lock (:meth:`run` does when it returns or raises)."""
        if self.lock is not None:
            self.lock.release()
            self.lock = None

    @property
    def resumed_step(self) -> int | None:
        """For a resumed run, the first TensorBoard step it may log again (events at this step and later in the
        folder's earlier event files are to be dropped: they were logged after the checkpoint was written); 0 for a
        new run in a folder it took over (every earlier event is superseded), None for any other new run. Epochs
        are steps; in the tuning phase, generations are too."""
        if not self.state.before:
            return 0 if self.taken_over else None  # a taken-over folder's events are all superseded
        step = self.trainer.state.global_epoch
        if self.state.phase == "tune" and self.state.tuner is not None:
            step = max(step, int(self.state.tuner.get("state", {}).get("generation", 0)))
        return step + 1

    def add_callback(self, callback: Any) -> None:
        """Add an observer (see :class:`neurofuzzy.learn.callbacks.TrainingCallback`)."""
        self.callbacks.append(callback)

    def notify(self, event: str, *args: Any) -> None:
        """Call ``event`` on every callback that has it."""
        for cb in self.callbacks:
            method = getattr(cb, event, None)
            if method is not None:
                method(*args)

    # --- checkpoints -------------------------------------------------------------------------------------

    def save_checkpoint(self) -> None:
        """Write the checkpoint atomically (``torch.load(path, weights_only=True)`` reads it)."""
        self.state.elapsed_s += time.perf_counter() - self._clock
        self._clock = time.perf_counter()
        doc = {"run_config": to_dict(self.cfg), "trainer": self.trainer.state_dict(), "run": asdict(self.state)}
        with atomic_path(self.out / CHECKPOINT) as tmp:
            torch.save(doc, tmp)

    def _record_numerical_stop(self, error: NumericalError) -> TrainingStoppedError:
        """Mark the checkpoint on disk (the last completed epoch or phase; what is in memory is mid-epoch and is
        not saved) with the stop, and return the one-line error that says how to go on."""
        st, cfg = self.state, self.cfg
        stop = {"round": st.round, "epoch": error.epoch, "global_epoch": error.global_epoch, "cause": error.cause}
        doc = read_checkpoint(self.out)
        doc["run"]["numerical_stop"] = stop
        with atomic_path(self.out / CHECKPOINT) as tmp:
            torch.save(doc, tmp)
        flags = [find_setting(RunConfig, path=f"train.{name}") for name in error.settings]
        raised = [s for s in flags if _get(cfg, s.path) > s.default]  # the likeliest suspects: rates set higher
        flags = raised or flags
        blamed = ", ".join(f"{s.flag} {format_value(_get(cfg, s.path))}" for s in flags)
        retry = " ".join(f"{s.flag} {_smaller(_get(cfg, s.path), s.default)}" for s in flags)
        kept = doc["trainer"]["trainer"]["global_epoch"]
        message = (f"epoch {error.epoch} of round {st.round}: {error.cause} ({blamed} too large?); the last good "
                   f"checkpoint (after {kept} epochs) in {self.out} is kept: resume with --resume --out {self.out} "
                   f"{retry}")  # fmt: skip
        return TrainingStoppedError(message)

    # --- pieces ------------------------------------------------------------------------------------------

    def validation_result(self) -> SimulationResult:
        """The current controller driven through the validation suites. The drive is deterministic, so it is
        kept per parameter values: a controller driven before (the kept round, when the safety phase looks at
        its collisions; the tuned one, measured and then checked for collisions) is not driven again."""
        key = _parameter_key(self.layer)
        result = self._validated.get(key)
        if result is None:
            result = run_controller(self.layer, self.inputs.validation_scenarios, self.cfg.robot)
            self._validated[key] = result
        return result

    def aggregation_rollout(self) -> tuple[TrainingData, dict[str, float]]:
        """The current controller driven through the aggregation suites: the expert's labels at the visited
        states and the drive's stats (:func:`~neurofuzzy.learn.aggregation.aggregate`). Kept per parameter
        values, like :meth:`validation_result`: the trust-region step drives a refit, the aggregation that
        follows labels the same drive. Only the last drive is kept (its labels are large)."""
        key = _parameter_key(self.layer)
        if key not in self._rollouts:
            cfg = self.cfg
            self._rollouts = {key: aggregate(self.layer, self.inputs.aggregation_scenarios, self.expert, cfg.robot,
                                             cfg.aggregation.stride)}  # fmt: skip
        return self._rollouts[key]

    def closed_loop(self) -> dict[str, Any]:
        return suite_metrics(self.validation_result(), self.inputs.validation_scenarios, self.cfg.robot)

    def imitation_rmse(self) -> float:
        return evaluate_loss(self.layer, self.inputs.val_demos)[1]

    def _measured(self) -> dict[str, Any]:
        """The controller's closed-loop figures on the validation suite plus its imitation RMSE (deg)."""
        metrics = self.closed_loop()
        metrics["imitation_rmse_deg"] = self.imitation_rmse()
        return metrics

    def _parameters(self) -> dict[str, torch.Tensor]:
        """A detached copy of the controller's state dict."""
        return {k: v.detach().clone() for k, v in self.layer.state_dict().items()}

    def _write_config(self) -> None:
        text = json.dumps(to_dict(self.cfg), indent=2, allow_nan=False)  # strict JSON: the settings are finite
        write_text_atomic(self.out / "config.json", text + "\n")

    # --- phases ------------------------------------------------------------------------------------------

    def run(self) -> dict[str, Any]:
        """Run (or finish) the whole pipeline; returns the metrics written to ``metrics.json``.

        Sets torch's CPU thread count first when ``cfg.threads`` is not 0."""
        try:
            return self._run()
        finally:
            self.close()

    def _run(self) -> dict[str, Any]:
        if self.cfg.threads:
            torch.set_num_threads(self.cfg.threads)
        if self.lock is None:  # a run made with the constructor: take the folder now
            self.lock = RunFolderLock(self.out).acquire()
            self.removed_temporaries = remove_stale_temporaries(self.out)
        if self.removed_temporaries:
            log.info("removed %d temporary files left by an interrupted write: %s", len(self.removed_temporaries),
                     ", ".join(p.name for p in self.removed_temporaries))  # fmt: skip
        if self.taken_over:
            log.info("taking over %s: a run stopped before its first checkpoint left %s; its train.log is continued, "
                     "its TensorBoard events are superseded", self.out, ", ".join(self.taken_over))  # fmt: skip
        if self.state.before:
            self._log_resume()
        else:
            self._start()
        phases = {"fit": self._fit, "step": self._step, "evaluate": self._evaluate, "aggregate": self._aggregate,
                  "tune": self._tune, "safety": self._safety}  # fmt: skip
        while self.state.phase != "done":
            phases[self.state.phase]()
            self.save_checkpoint()
            # A round is logged after its checkpoint: a resumed run never logs it again (its steps are rounds,
            # which the event stream's purge at the resumed epoch cannot drop).
            for event in self._after_checkpoint:
                self.notify(*event)
            self._after_checkpoint = []
        return self.finish()

    def _start(self) -> None:
        st, inputs = self.state, self.inputs
        st.before = {"imitation_rmse_deg": self.imitation_rmse(), "closed_loop": self.closed_loop()}
        self._write_config()
        log.info("data: %s", inputs.data_summary)
        for level, line in inputs.data_summary.notes():  # drives beyond the steering limit, sensor drives
            log.log(level, line)
        log.info(
            "split: %d training drives (%d samples), %d validation drives (%d samples)",
            inputs.split.train.n_drives, len(inputs.train_demos), inputs.split.validation.n_drives,
            len(inputs.val_demos),
        )  # fmt: skip
        if self.cfg.aggregation.rounds and self.cfg.aggregation.keep_untrained:
            self._rank_untrained()
        self.notify("on_train_start", self.layer, to_dict(self.cfg))
        self.save_checkpoint()

    def _log_resume(self) -> None:
        st = self.state
        log.info("resuming %s: round %d, phase %s, epoch %d", self.out, st.round, st.phase, self.trainer.state.epoch)
        if st.numerical_stop:
            stop = st.numerical_stop
            self.new_changes.insert(0, f"stopped at epoch {stop['epoch']} of round {stop['round']}: {stop['cause']}")
            st.numerical_stop = None
        for change in self.new_changes:
            log.info("resume: %s", change)
        if self.new_changes:
            st.changes.extend(self.new_changes)
            self._write_config()
            self.new_changes = []

    def _fit(self) -> None:
        st, cfg, trainer = self.state, self.cfg, self.trainer
        data = self.current_data()
        log.info("round %d: fitting %d samples (%s)", st.round, len(data), cfg.train.method)
        self.notify("on_fit_start", st.round, trainer.state.epoch, cfg.train.epochs)
        try:
            # after a refused refit (--demo-decay) the epoch is chosen on the training loss, not on the
            # demonstrator's held-out drives, which would hold the fit at the demonstrator the expert disagrees with
            val = self.inputs.val_demos if st.demo_weight == 1.0 else None
            trainer.fit(data, val)
        except NumericalError as e:
            raise self._record_numerical_stop(e) from None
        self.notify("on_fit_end", st.round)
        ts = trainer.state
        best = next((h for h in ts.history if h["epoch"] == ts.best_epoch), None)
        why = "early stop" if ts.stopped_early else "epoch limit"
        on = "validation" if val is not None and len(val) else "training"  # none: --allow-no-validation, or above
        rmse = f", {on} RMSE {best['rmse_deg/val']:.2f} deg" if best else ""
        kept = ts.best_epoch - (ts.global_epoch - ts.epoch)  # counted within this fit
        log.info("round %d: fit ended after %d epochs (%s); kept its epoch %d%s", st.round, ts.epoch, why, kept,
                 rmse)  # fmt: skip
        st.phase = "step"

    def finish(self) -> dict[str, Any]:
        """Restore the best round, write controller.json, the exports and metrics.json; return the metrics.

        The "after" figures are the best round's own, measured when it was evaluated (same parameters), or the
        tuned controller's after ``--tune cmaes``."""
        st = self.state
        # the fit never keeps such an epoch; a last guard so that no controller.json of NaN is written
        if bad := _non_finite_entries(st.best_parameters):
            raise TrainingStoppedError(f"the kept controller's {', '.join(bad)} are not finite; nothing was written "
                                  f"(the checkpoint in {self.out} is kept)")  # fmt: skip
        self.layer.load_state_dict(st.best_parameters)
        best = st.safe or st.tuned or self.kept_round()
        after = {"imitation_rmse_deg": best["imitation_rmse_deg"], "closed_loop": {k: best[k] for k in METRIC_KEYS}}
        save_controller(self.layer, self.out / "controller.json")
        exports = self.export()
        metrics = {
            "before": st.before,
            "after": after,
            "best_round": st.best_round,
            "rounds": st.rounds,
            "data": asdict(self.inputs.data_summary),
            "training_drives": self.inputs.split.train.n_drives,
            "validation_drives": self.inputs.split.validation.n_drives,
            "elapsed_s": st.elapsed_s + time.perf_counter() - self._clock,
            "expert_labels": sum(len(a["targets"]) for a in st.aggregated),
            "tuning": st.tuned or None,
            "validation": st.validation or None,
            "exports": sorted(exports),
            "interpretability": interpretability_report(self.layer),
        }
        if st.changes:
            metrics["changed_on_resume"] = st.changes
        write_text_atomic(self.out / "metrics.json", json.dumps(_jsonable(metrics), indent=2) + "\n")
        kept_epoch = float(self.kept_round().get("best_epoch", 0))
        final = {**_final_scalars(metrics), "kept/round": float(st.best_round), "kept/epoch": kept_epoch}
        self.notify("on_train_end", self.layer, to_dict(self.cfg), final)
        return metrics

    def export(self) -> list[str]:
        from neurofuzzy.export import export_all

        return [str(p.name) for p in export_all(self.layer, self.out).values()]


__all__ = [
    "CHECKPOINT", "CheckpointError", "NoLearnableDataError", "OptionError", "RunConfig", "RunInputs", "RunState",
    "TrainingRun", "TrainingStoppedError", "load_inputs", "read_checkpoint", "refuse_unused", "resume_config",
    "saved_config", "summary_table",
]  # fmt: skip
