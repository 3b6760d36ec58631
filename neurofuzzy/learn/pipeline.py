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

import contextlib
import copy
import json
import logging
import math
import time
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import torch

from neurofuzzy.atomic import atomic_path, write_text_atomic
from neurofuzzy.fuzzy.controller_file import save_controller
from neurofuzzy.fuzzy.interpretability import interpretability_report
from neurofuzzy.fuzzy.shared_layer import FuzzyLayer
from neurofuzzy.fuzzy.universes import sensor_controller, sensor_reach
from neurofuzzy.learn.aggregation import aggregate, demo_share_weights, near_obstacle_weights
from neurofuzzy.learn.config import RunConfig
from neurofuzzy.learn.run_folder import (
    RunFolderLock,
    check_folder_path,
    refuse_busy,
    refuse_inputs_among_outputs,
    refuse_other_outputs,
    remove_stale_temporaries,
)
from neurofuzzy.learn.safety_phase import SafetyPhase, validation_collisions
from neurofuzzy.learn.training import NumericalError, Trainer, TrainingData, TrainingDataError, evaluate_loss
from neurofuzzy.learn.tuning_phase import TuningPhase
from neurofuzzy.settings import (
    ConfigError,
    find_setting,
    format_value,
    from_dict,
    from_flat,
    replace_settings,
    to_dict,
    unused_settings,
)
from neurofuzzy.shipped import resolve_path
from neurofuzzy.world.drives import DemonstrationSet, LoadSummary, Split, load_demonstrations, split_by_drive
from neurofuzzy.world.evaluation import evaluate_controller, format_table
from neurofuzzy.world.expert import ScriptedExpert
from neurofuzzy.world.metrics import METRIC_KEYS
from neurofuzzy.world.scenarios import Scenarios, load_suites

log = logging.getLogger("neurofuzzy.train")

CHECKPOINT = "checkpoint.pt"


class OptionError(ValueError):
    """An option that cannot be honoured: given with ``--resume`` where it would change the result, or given
    where the other settings leave it unused; the message names it."""


class CheckpointError(ValueError):
    """A checkpoint that cannot be resumed from (empty, truncated, not a torch file, not a run's)."""


class NoLearnableDataError(ValueError):
    """Data that gives the fit nothing to learn from, or no drive to validate on; the message names the data."""


class TrainingStoppedError(RuntimeError):
    """The run stopped on a non-finite loss, gradient or parameter; the message (one line) says where, why and how
    to resume. The checkpoint of the last good epoch is kept and records the stop (:attr:`RunState.numerical_stop`),
    so ``--resume`` may then change the ``train`` settings."""


@dataclass
class RunState:
    """Where a run is; saved in the checkpoint (tensors, numbers, strings, lists and dicts only)."""

    phase: str = "fit"
    round: int = 0
    aggregated: list[dict[str, torch.Tensor]] = field(default_factory=list)
    rounds: list[dict[str, Any]] = field(default_factory=list)
    best_round: int = -1
    best_key: list[float] = field(default_factory=list)
    best_parameters: dict[str, torch.Tensor] | None = None
    before: dict[str, Any] = field(default_factory=dict)
    elapsed_s: float = 0.0
    changes: list[str] = field(default_factory=list)  # settings changed on resume, with when
    tuner: dict[str, Any] | None = None  # the tuning phase's state (CMA-ES included), after every generation
    tuned: dict[str, Any] = field(default_factory=dict)  # the tuned controller's validation metrics
    numerical_stop: dict[str, Any] | None = None  # where and why the run stopped on a non-finite number
    safety: dict[str, Any] | None = None  # the safety phase's state, after every generation
    validation: dict[str, Any] = field(default_factory=dict)  # the final controller's validation collisions
    safe: dict[str, Any] = field(default_factory=dict)  # the safety-tuned controller's validation metrics


@dataclass
class RunInputs:
    """Everything a run reads before it starts (:func:`load_inputs`), on the run's device and in its dtype."""

    data_summary: LoadSummary
    split: Split
    train_demos: TrainingData  # (S, 2) inputs, (S, 1) targets, (S,) weights of the training drives
    val_demos: TrainingData  # ... of the validation drives
    aggregation_scenarios: Scenarios  # the training drives' own scenarios, then the aggregation suite
    validation_scenarios: Scenarios
    start: FuzzyLayer  # the untrained controller (Table 1, in the layout of cfg.controller)
    tuning_scenarios: Scenarios | None = None  # the suites tuning candidates drive (--tune cmaes, safety tuning)


def _training_data(demos: DemonstrationSet, cfg: RunConfig) -> TrainingData:
    inputs, targets = demos.inputs, demos.targets
    weights = near_obstacle_weights(inputs[:, 1], cfg.data.near_weight, cfg.data.near_distance)
    try:
        return TrainingData(inputs, targets, weights)
    except TrainingDataError as e:  # name the drive file and row of the bad sample
        if e.sample is None:
            raise
        i = e.sample
        path, row = demos.paths[int(demos.drive_index[i])], int(demos.row_index[i])
        values = ", ".join(f"{v:g}" for v in [*inputs[i].tolist(), *targets[i].tolist()])
        raise TrainingDataError(f"{path}: row {row}: the sample (theta_obs, d_obs, theta_rep) = ({values}) is not "
                                "finite") from None  # fmt: skip


def _learnable(summary: LoadSummary, cfg: RunConfig, split: Split) -> None:
    """Refuse data with no sample to fit, or no validation sample (unless ``--allow-no-validation``)."""
    if summary.samples == 0 or len(split.train) == 0:
        part = summary if summary.samples == 0 else split.train.summary
        which = "" if summary.samples == 0 else "training "
        why = (f"the obstacle is never in view in their {part.rows} rows" if part.seen == 0
               else f"every row where the obstacle is seen was left out ({part})")  # fmt: skip
        raise NoLearnableDataError(f"{cfg.data.demos}: no learnable sample in the {part.drives} {which}drives: "
                                   f"{why}")  # fmt: skip
    if len(split.validation) == 0 and not cfg.data.allow_no_validation:
        n = split.validation.n_drives
        drives = "validation drive holds" if n == 1 else f"{n} validation drives hold"
        raise NoLearnableDataError(
            f"{cfg.data.demos}: the {drives} no learnable sample "
            f"({split.validation.summary}); add drives, change --seed, or pass --allow-no-validation"
        )


def _paths(value: str) -> list[Path]:
    """A comma-separated list of path settings (``shipped:NAME`` allowed) as paths on disk."""
    return [resolve_path(part.strip()) for part in value.split(",") if part.strip()]


def input_paths(cfg: RunConfig) -> dict[str, list[Path]]:
    """Every file or folder the run reads, by option (for :func:`refuse_inputs_among_outputs`)."""
    names = {"data.demos": cfg.data.demos, "aggregation.scenarios": cfg.aggregation.scenarios,
             "validation.scenarios": cfg.validation.scenarios, "tune.scenarios": cfg.tune.scenarios}  # fmt: skip
    found = {}
    for path, value in names.items():
        with contextlib.suppress(OSError):  # a shipped name that does not exist is reported when it is read
            found[find_setting(RunConfig, path=path).flag] = _paths(value)
    return found


def _start_controller(cfg: RunConfig, dtype: torch.dtype, device: torch.device) -> FuzzyLayer:
    """The untrained Table 1 in the run's layout, with its coverage floor (``--min-crossing``)."""
    layer = sensor_controller(cfg.controller.terms, cfg.controller.constraints, sensor_reach(cfg.robot), dtype=dtype,
                              device=device)  # fmt: skip
    if cfg.controller.min_crossing and layer.shares_terms and layer.constrained:
        layer.set_min_crossing(cfg.controller.min_crossing)
        layer.constrain_()
    return layer


def load_inputs(cfg: RunConfig) -> RunInputs:
    """Read the drives, split them, read the scenario suites and the start controller; writes nothing.

    Raises:
        DriveFileError, ScenarioFileError, ControllerFileError, FileNotFoundError: a bad or missing input.
    """
    dtype, device = cfg.torch_dtype, torch.device(cfg.device)
    data = load_demonstrations(resolve_path(cfg.data.demos), cfg.robot, dtype=dtype, device=device)
    try:
        split = split_by_drive(data, cfg.validation.fraction, cfg.seed,
                               allow_no_validation=cfg.data.allow_no_validation)  # fmt: skip
    except ValueError as e:
        raise NoLearnableDataError(f"{cfg.data.demos}: {e}") from None
    _learnable(data.summary, cfg, split)
    aggregation = Scenarios.concat([split.train.scenarios(), load_suites(_paths(cfg.aggregation.scenarios))])
    return RunInputs(
        data_summary=data.summary,
        split=split,
        train_demos=_training_data(split.train, cfg),
        val_demos=_training_data(split.validation, cfg),
        aggregation_scenarios=aggregation.to(device=device, dtype=dtype),
        validation_scenarios=load_suites(_paths(cfg.validation.scenarios)).to(device=device, dtype=dtype),
        start=_start_controller(cfg, dtype, device),
        tuning_scenarios=load_suites(_paths(cfg.tune.scenarios)).to(device=device)
        if cfg.tune.method != "none" or cfg.safety.tuning else None,
    )  # fmt: skip


# --- resuming ------------------------------------------------------------------------------------------------


def read_checkpoint(out: str | Path) -> dict[str, Any]:
    """The checkpoint of the run in ``out`` (``torch.load(weights_only=True)``).

    Raises:
        FileNotFoundError: there is none.
        CheckpointError: it is empty, truncated, not a torch file or not the checkpoint of a run.
    """
    path = Path(out) / CHECKPOINT
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no checkpoint to resume from")
    if path.stat().st_size == 0:
        raise CheckpointError(f"{path}: the checkpoint is empty; it cannot be resumed (start a new run)")
    try:
        doc = torch.load(path, weights_only=True)
    except Exception:  # torch raises RuntimeError, EOFError, pickle and zip errors for a damaged file
        raise CheckpointError(f"{path}: cannot be read as a checkpoint (truncated, or not a torch file); it cannot "
                              "be resumed (start a new run)") from None  # fmt: skip
    missing = [k for k in ("run_config", "trainer", "run") if not isinstance(doc, dict) or k not in doc]
    if missing:
        raise CheckpointError(f"{path}: not the checkpoint of a training run (no {', '.join(missing)})")
    return doc


def saved_config(checkpoint: Mapping[str, Any]) -> RunConfig:
    """The configuration a checkpoint was written with (nested; flat in checkpoints of older versions)."""
    doc = checkpoint["run_config"]
    if any(isinstance(v, Mapping) for v in doc.values()):
        return from_dict(RunConfig, doc, "checkpoint run_config")
    return from_flat(RunConfig, doc, saved=True)


def repaired_config(checkpoint: Mapping[str, Any], given: Mapping[str, Any]) -> tuple[RunConfig, list[str]]:
    """:func:`saved_config`, where each saved value that is no longer valid (``lr: inf``, saved by a version that
    took it) is replaced by the value given again (``given``: dotted path -> value); returns it and one line per
    replacement. Raises :class:`ConfigError` for an invalid saved value not given again."""
    doc = copy.deepcopy(dict(checkpoint["run_config"]))
    replaced: list[str] = []
    while True:
        try:
            return saved_config({"run_config": doc}), replaced
        except ConfigError as e:
            path = e.name.removeprefix("checkpoint run_config.")
            *sections, name = path.split(".")
            owner = doc
            for part in sections:
                owner = owner.get(part) if isinstance(owner, dict) else None
            if path not in given or not isinstance(owner, dict) or owner.get(name) == given[path]:
                raise
            flag = find_setting(RunConfig, path=path).flag
            replaced.append(f"{flag} {format_value(given[path])} (the saved {format_value(owner[name])} is no longer "
                            f"valid: {e.problem})")  # fmt: skip
            owner[name] = given[path]


def refuse_unused(cfg: RunConfig, given: Iterable[str]) -> None:
    """Refuse a setting given explicitly (dotted paths) that ``cfg``'s other values leave unused (``--lr`` with
    ``--method manual``): silently ignoring it would mislead."""
    for s, when in unused_settings(cfg, set(given)):
        raise OptionError(f"{s.flag} is used only with {when}; it would be ignored here")


def resume_config(saved: RunConfig, given: Mapping[str, Any], state: RunState) -> tuple[RunConfig, list[str]]:
    """The configuration a resumed run continues with: the saved one, with the options given again applied
    where that is sound; returns it and one line per change (for the log).

    ``given`` maps dotted paths to values (the options given on the command line). A setting whose
    ``on_resume`` is ``apply`` (output folder, threads, TensorBoard) takes the given value; ``extend``
    (``--epochs``, ``--aggregate``) may grow, while the run is not finished; any other given value that differs
    from the saved one raises :class:`OptionError` naming its option.
    """
    values: dict[str, Any] = {}
    changes: list[str] = []
    where = f"round {state.round}, phase {state.phase}"
    for path, value in given.items():
        s = find_setting(RunConfig, path=path)
        old = _get(saved, path)
        if value == old:
            continue
        policy = s.meta["on_resume"]
        if state.numerical_stop and path.startswith("train.") and policy == "refuse":
            policy = "apply"  # the run cannot go on as it was: its train settings may change
        was = f"{s.flag} {format_value(value)}: the run was started with {format_value(old)}"
        if policy == "refuse":
            raise OptionError(f"{was}; --resume continues a run with its own settings (start a new run to change "
                              "it; the train settings may change after a numerical stop)")
        if policy == "extend":
            if state.phase == "done":
                raise OptionError(f"{was} and has finished; start a new run to train longer")
            if value < old:
                raise OptionError(f"{was}; --resume can extend it, not shorten it")
        values[path] = value
        if path != "out":
            changes.append(f"{s.flag} {format_value(value)} (was {format_value(old)}) from {where} on")
    cfg = replace_settings(saved, values)
    refuse_unused(cfg, given)
    return cfg, changes


def _flag_of(path: str) -> str:
    try:
        return find_setting(RunConfig, path=path).flag
    except KeyError:
        return "the option"


def _get(cfg: Any, path: str) -> Any:
    for part in path.split("."):
        cfg = getattr(cfg, part)
    return cfg


# --- the run -------------------------------------------------------------------------------------------------


def _round_key(metrics: dict[str, Any], clearance_target: float) -> list[float]:
    """Ordering of rounds on the validation suite: fewer collisions, then more successes, then the smallest
    clearance over the suite up to ``clearance_target`` (units), then higher SPL."""
    clearance = metrics["min_clearance"] if metrics["min_clearance"] is not None else -math.inf
    return [-metrics["collision_rate"], metrics["success_rate"], min(clearance, clearance_target), metrics["spl"]]


class _EpochRelay:
    """The trainer's one callback: hands each epoch to the run's callbacks, then checkpoints."""

    def __init__(self, run: TrainingRun) -> None:
        self.run = run

    def on_epoch_end(self, epoch: int, layer: FuzzyLayer, scalars: dict[str, float]) -> None:
        self.run.notify("on_epoch_end", epoch, layer, scalars)
        self.run.save_checkpoint()


class TrainingRun:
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

    def current_data(self) -> TrainingData:
        """Demonstrations plus every aggregated round. Sample weights are scaled to mean 1, so weighting shifts
        the emphasis between samples without changing the step size of eq. 14–16 (manual, hybrid).

        DAgger's mixture (``--demo-share``): in round r the demonstrations carry at most ``demo_share ** r`` of
        the total sample weight (:func:`~neurofuzzy.learn.aggregation.demo_share_weights`)."""
        parts = [TrainingData(a["inputs"], a["targets"], a.get("weights")) for a in self.state.aggregated]
        demos = self.inputs.train_demos
        if parts and self.cfg.aggregation.demo_share < 1:
            demos = demo_share_weights(demos, parts, self.cfg.aggregation.demo_share ** len(parts))
        data = TrainingData.concat([demos, *parts])
        if data.weights is None:
            return data
        return TrainingData(data.inputs, data.targets, data.weights / data.weights.mean())

    def closed_loop(self) -> dict[str, Any]:
        return evaluate_controller(self.layer, self.inputs.validation_scenarios, self.cfg.robot)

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
        phases = {"fit": self._fit, "evaluate": self._evaluate, "aggregate": self._aggregate, "tune": self._tune,
                  "safety": self._safety}  # fmt: skip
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
            trainer.fit(data, self.inputs.val_demos)
        except NumericalError as e:
            raise self._record_numerical_stop(e) from None
        self.notify("on_fit_end", st.round)
        ts = trainer.state
        best = next((h for h in ts.history if h["epoch"] == ts.best_epoch), None)
        why = "early stop" if ts.stopped_early else "epoch limit"
        on = "validation" if len(self.inputs.val_demos) else "training"  # no validation drive: --allow-no-validation
        rmse = f", {on} RMSE {best['rmse_deg/val']:.2f} deg" if best else ""
        kept = ts.best_epoch - (ts.global_epoch - ts.epoch)  # counted within this fit
        log.info("round %d: fit ended after %d epochs (%s); kept its epoch %d%s", st.round, ts.epoch, why, kept,
                 rmse)  # fmt: skip
        st.phase = "evaluate"

    def _evaluate(self) -> None:
        st, cfg = self.state, self.cfg
        metrics = self._measured()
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
        if st.round < cfg.aggregation.rounds:
            st.phase = "aggregate"
        else:
            st.phase = "tune" if cfg.tune.method != "none" else "safety"

    def _aggregate(self) -> None:
        st, cfg = self.state, self.cfg
        scenarios = self.inputs.aggregation_scenarios
        samples, stats = aggregate(self.layer, scenarios, self.expert, cfg.robot, cfg.aggregation.stride)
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
                                  f"{', '.join(bad)}; nothing was written (the checkpoint in {self.out} is kept)")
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
        """Scenario runs (one robot, one scenario, to its end) the run has simulated: the validation suite per
        round, the aggregation scenarios per aggregation, the tuning candidates and their validation."""
        st, cfg = self.state, self.cfg
        runs = len(self.inputs.validation_scenarios) * (len(st.rounds) + 1)  # + the start, measured "before"
        runs += len(self.inputs.aggregation_scenarios) * (len(st.rounds) - 1)
        if st.tuned:
            n_tune = len(self.inputs.tuning_scenarios)
            per_generation = cfg.tune.population * (min(cfg.tune.subset, n_tune) or n_tune)
            runs += st.tuned["generations"] * (per_generation + 2 * len(self.inputs.validation_scenarios))
        return runs

    def _safety(self) -> None:
        """No silent unsafe controller: if the kept controller collides on validation, tune it on the tuning
        suites (:mod:`neurofuzzy.learn.safety_phase`), then drive validation again."""
        st, cfg = self.state, self.cfg
        self.layer.load_state_dict(st.best_parameters)
        kept = st.tuned or st.rounds[st.best_round]
        val = self.inputs.validation_scenarios
        if kept["collision_rate"] == 0:
            st.validation = {"collisions": 0, "scenarios": len(val), "ids": []}
        else:
            st.validation = validation_collisions(self.layer, val, cfg.robot)
        st.validation["collisions_kept"] = st.validation["collisions"]
        if st.validation["collisions"] and cfg.safety.tuning:
            log.info("the kept controller collides in %d of %d validation scenarios: safety tuning on the tuning "
                     "suites (%d scenarios)", st.validation["collisions"], len(val),
                     len(self.inputs.tuning_scenarios))  # fmt: skip
            phase = SafetyPhase(self.layer, cfg.safety, self.inputs.tuning_scenarios, cfg.robot, cfg.seed,
                                margin=cfg.validation.clearance_target)  # fmt: skip

            def save(state: dict[str, Any]) -> None:
                st.safety = state
                self.save_checkpoint()

            summary = phase.run(st.safety, save, budget_runs=int(cfg.safety.budget * self._simulated_runs()))
            metrics = self._measured()
            st.safe = {**metrics, **summary}
            st.best_parameters = self._parameters()
            after = validation_collisions(self.layer, val, cfg.robot)
            st.validation.update(collisions=after["collisions"], ids=after["ids"], safety_tuning=summary)
            log.info(
                "safety tuning (%s; %d generations, tuning-suite collisions %d -> %d): validation success %.1f%%, "
                "collisions %d of %d, SPL %.3f", summary["stopped"], summary["generations"],
                summary["tuning_collisions_before"], summary["tuning_collisions_after"],
                100 * metrics["success_rate"], after["collisions"], len(val), metrics["spl"],
            )  # fmt: skip
        st.phase = "done"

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
        best = st.safe or st.tuned or st.rounds[st.best_round]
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
        kept_epoch = float(st.rounds[st.best_round]["best_epoch"])
        final = {**_final_scalars(metrics), "kept/round": float(st.best_round), "kept/epoch": kept_epoch}
        self.notify("on_train_end", self.layer, to_dict(self.cfg), final)
        return metrics

    def export(self) -> list[str]:
        from neurofuzzy.export import export_all

        return [str(p.name) for p in export_all(self.layer, self.out).values()]


def _non_finite_entries(parameters: Mapping[str, torch.Tensor]) -> list[str]:
    """The names of the parameters holding a non-finite value."""
    return [k for k, v in parameters.items() if not bool(torch.isfinite(v).all())]


def _smaller(value: float, default: float) -> str:
    """An example of a smaller step size: the default where the value is far above it, else a tenth."""
    if not value > 0:
        return "X"
    return f"{default:g}" if 0 < default < value / 10 else f"{value / 10:g}"


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _final_scalars(metrics: dict[str, Any]) -> dict[str, float]:
    out = {}
    for when in ("before", "after"):
        out[f"{when}/imitation_rmse_deg"] = metrics[when]["imitation_rmse_deg"]
        for k, v in metrics[when]["closed_loop"].items():
            if _is_number(v):
                out[f"{when}/{k}"] = float(v)
    return out


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def summary_table(metrics: dict[str, Any]) -> str:
    """The end-of-run table: imitation RMSE and the closed-loop metrics, before and after training."""
    rows = []
    for when in ("before", "after"):
        row = dict(metrics[when]["closed_loop"])
        row["controller"] = f"{when} (RMSE {metrics[when]['imitation_rmse_deg']:.2f} deg)"
        rows.append(row)
    return format_table(rows)


__all__ = [
    "CHECKPOINT", "CheckpointError", "NoLearnableDataError", "OptionError", "RunConfig", "RunInputs", "RunState",
    "TrainingRun", "TrainingStoppedError", "load_inputs", "read_checkpoint", "refuse_unused", "resume_config",
    "saved_config", "summary_table",
]  # fmt: skip
