"""What a training run saves and reads: its state (the checkpoint's position), its inputs and its errors."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import torch

from neurofuzzy.fuzzy.shared_layer import FuzzyLayer
from neurofuzzy.learn.training import TrainingData
from neurofuzzy.world.drives import LoadSummary, Split
from neurofuzzy.world.scenarios import Scenarios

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
    driven: dict[str, Any] | None = None  # the controller the last aggregation drove: parameters and stats
    step: dict[str, Any] = field(default_factory=dict)  # this round's trust-region step (0: none taken)
    demo_weight: float = 1.0  # the demonstrations' weight factor, lowered by --demo-decay when no step is taken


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
    tuning_scenarios: Scenarios | None = None  # the suites --tune cmaes candidates drive
    safety_scenarios: Scenarios | None = None  # the suites the safety tuning's candidates drive
