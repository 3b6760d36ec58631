"""Reading everything a training run needs before it starts (:func:`load_inputs`); writes nothing."""

from __future__ import annotations

import contextlib
from pathlib import Path

import torch

from neurofuzzy.fuzzy.refine import AddedTermError
from neurofuzzy.fuzzy.shared_layer import FuzzyLayer
from neurofuzzy.fuzzy.universes import sensor_controller, sensor_reach
from neurofuzzy.learn.aggregation import near_obstacle_weights
from neurofuzzy.learn.config import RunConfig
from neurofuzzy.learn.run_state import NoLearnableDataError, RunInputs
from neurofuzzy.learn.training import TrainingData, TrainingDataError
from neurofuzzy.settings import (
    find_setting,
)
from neurofuzzy.shipped import resolve_path
from neurofuzzy.world.drives import DemonstrationSet, LoadSummary, Split, load_demonstrations, split_by_drive
from neurofuzzy.world.scenarios import Scenarios, load_suites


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
    names = {"data.demos": cfg.data.demos, "aggregation.scenarios": cfg.suites("aggregation"),
             "validation.scenarios": cfg.suites("validation"), "tune.scenarios": cfg.suites("tune"),
             "safety.scenarios": cfg.suites("safety")}  # fmt: skip
    found = {}
    for path, value in names.items():
        with contextlib.suppress(OSError):  # a shipped name that does not exist is reported when it is read
            found[find_setting(RunConfig, path=path).flag] = _paths(value)
    return found


def _start_controller(cfg: RunConfig, dtype: torch.dtype, device: torch.device) -> FuzzyLayer:
    """The untrained Table 1 in the run's layout, with its added terms (``--add-terms``), its terms anchored
    where they start (``--term-anchors``) and its coverage floor (``--min-crossing``)."""
    try:
        layer = sensor_controller(cfg.controller.terms, cfg.controller.constraints, sensor_reach(cfg.robot),
                                  dtype=dtype, device=device, added_terms=cfg.controller.add_terms)  # fmt: skip
    except AddedTermError as e:
        raise ValueError(f"--add-terms {cfg.controller.add_terms}: {e}") from None
    if layer.shares_terms and layer.constrained:
        if cfg.controller.term_anchors:
            layer.anchor_terms_()
        if cfg.controller.min_crossing:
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
    aggregation = Scenarios.concat([split.train.scenarios(), load_suites(_paths(cfg.suites("aggregation")))])
    tuning = load_suites(_paths(cfg.suites("tune"))).to(device=device) if cfg.tune.method != "none" else None
    safety = load_suites(_paths(cfg.suites("safety"))).to(device=device) if cfg.safety.tuning else None
    return RunInputs(
        data_summary=data.summary,
        split=split,
        train_demos=_training_data(split.train, cfg),
        val_demos=_training_data(split.validation, cfg),
        aggregation_scenarios=aggregation.to(device=device, dtype=dtype),
        validation_scenarios=load_suites(_paths(cfg.suites("validation"))).to(device=device, dtype=dtype),
        start=_start_controller(cfg, dtype, device),
        tuning_scenarios=tuning,
        safety_scenarios=safety,
    )  # fmt: skip
