"""The configuration of a training run: one frozen tree of sections, each setting with one default, a unit and a
help text (:func:`neurofuzzy.settings.setting`).

===============  ==================================================  ============================================
section          class                                               what it sets
===============  ==================================================  ============================================
(run)            :class:`RunConfig`                                  output folder, seed, device, dtype, threads
``controller``   :class:`ControllerConfig`                           layout of the controller trained
``data``         :class:`DataConfig`                                 the demonstrations and their sample weights
``train``        :class:`~neurofuzzy.learn.training.TrainConfig`     one fit: method, optimiser, early stopping
``aggregation``  :class:`AggregationConfig`                          closed-loop data aggregation rounds
``validation``   :class:`ValidationConfig`                           held-out drives, validation suite, ranking
``robot``        :class:`~neurofuzzy.world.navigation.RobotConfig`   the robot and its navigation law
``tune``         :class:`~neurofuzzy.learn.tuning_phase.TuningSettings`  closed-loop tuning (CMA-ES), no expert
``safety``       :class:`~neurofuzzy.learn.safety_phase.SafetySettings`  safety tuning of an unsafe kept controller
===============  ==================================================  ============================================

``train.py``'s options are made from this tree (``--lr`` is ``train.lr``, ``--robot-speed`` is ``robot.speed``),
``config.json`` is :func:`neurofuzzy.settings.to_dict` of it, and the README's option table is
:func:`neurofuzzy.settings.markdown_tables` of it (``python -m neurofuzzy.learn.config`` prints it).
Adding a section: docs/configuration.md.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Literal

import torch

from neurofuzzy.devices import device_problem
from neurofuzzy.fuzzy.refine import parse_added_terms
from neurofuzzy.learn.safety_phase import SafetySettings
from neurofuzzy.learn.training import TrainConfig
from neurofuzzy.learn.tuning_phase import TuningSettings
from neurofuzzy.settings import check_fields, markdown_tables, section, setting
from neurofuzzy.shipped import SHIPPED
from neurofuzzy.world.navigation import RobotConfig


def _device_problem(name: str) -> str | None:
    """Refuse a name that is not a torch device, or a device this machine does not have."""
    problem = device_problem(name)
    return None if problem is None else problem.replace("; use cpu", "; use --device cpu")


@dataclass(frozen=True)
class DataConfig:
    """The demonstrations and how their samples are weighted."""

    demos: str = setting(f"{SHIPPED}demos", "a drive file or a folder of drive files (CSV); shipped:NAME is the "
                         "shipped data: shipped:demos (= data/demos, one obstacle), shipped:demos-cluttered "
                         "(several)", flag="--data", metavar="PATH")
    near_weight: float = setting(4.0, "extra sample weight near the obstacle: 1 + near_weight * "
                                 "exp(-d_obs / near_distance)", "1", minimum=0)  # fmt: skip
    near_distance: float = setting(5.0, "decay distance of that extra weight", "units", exclusive_minimum=0)
    allow_no_validation: bool = setting(False, "train even when no drive (or no sample) is left for validation, "
                                        "e.g. with a single drive; the epoch kept is then the one with the lowest "
                                        "training loss and the imitation RMSE is not measured")  # fmt: skip

    def __post_init__(self) -> None:
        check_fields(self)


def _shared(cfg: ControllerConfig) -> bool:
    return cfg.terms == "shared"


def _constrained(cfg: ControllerConfig) -> bool:
    return cfg.terms == "shared" and cfg.constraints


def _added_terms_problem(text: str) -> str | None:
    try:
        parse_added_terms(text)
    except ValueError as e:
        return str(e)
    return None


@dataclass(frozen=True)
class ControllerConfig:
    """The controller trained: Table 1 in one of its two layouts (docs/interpretability.md)."""

    terms: Literal["shared", "per-rule"] = setting(
        "shared", "shared: 7 + 3 terms shared by the 21 rules (41 parameters, the table stays linguistic); "
        "per-rule: every rule its own Gaussians (the paper's 105)", legacy="per-rule")  # fmt: skip
    constraints: bool = setting(True, "keep shared terms a strong partition after every update (end terms at the "
                                "universe edges, ordered, neighbours crossing)", applies=_shared,
                                applies_text="--terms shared", legacy=False)  # fmt: skip
    term_anchors: bool = setting(True, "keep every shared term between the centres its neighbours started from "
                                 "(Table 1's): SL stays left of 0 deg, SR right of it, so each term keeps its "
                                 "name and side (docs/interpretability.md)", applies=_constrained,
                                 applies_text="--terms shared --constraints", legacy=False)  # fmt: skip
    min_crossing: float = setting(0.0, "floor of every neighbouring pair's crossing, hence of each input's coverage "
                                  "(0: the 0.0625 the width bounds give; 0.25 cost safety on the validation "
                                  "suites, docs/interpretability.md)", "1", minimum=0, exclusive_maximum=1,
                                  applies=_constrained, applies_text="--terms shared --constraints")  # fmt: skip
    final_min_crossing: float = setting(0.25, "after the rounds (and --tune) the kept controller is projected "
                                        "onto this crossing floor on every input (its coverage), its consequents "
                                        "re-solved to keep its outputs on the training states, and the safety "
                                        "phase repairs what is left on the safety suites (0: off; docs/safety.md)",
                                        "1", minimum=0, exclusive_maximum=1, applies=_constrained,
                                        applies_text="--terms shared --constraints", legacy=0.0)  # fmt: skip

    add_terms: str = setting("", "more named terms before training, comma-separated INPUT:AFTER:NAME: e.g. "
                             "d_obs:S:MS puts a fourth d_obs term MS midway between S and M, its table row "
                             "starting from theirs (docs/interpretability.md)", metavar="INPUT:AFTER:NAME",
                             check=_added_terms_problem)  # fmt: skip

    def __post_init__(self) -> None:
        check_fields(self)


def _aggregating(cfg: AggregationConfig) -> bool:
    return cfg.rounds > 0


@dataclass(frozen=True)
class AggregationConfig:
    """Closed-loop data aggregation (DAgger): drive the controller, let the scripted expert label what it visits."""

    rounds: int = setting(10, "aggregation rounds after the first fit (0: imitation only)", "rounds",
                          flag="--aggregate", minimum=0, on_resume="extend")  # fmt: skip
    stride: int = setting(8, "label every k-th visited step", "steps", flag="--aggregation-stride", minimum=1,
                          applies=_aggregating, applies_text="--aggregate > 0")  # fmt: skip
    scenarios: str = setting(f"{SHIPPED}scenarios/train.csv", "scenario suites (comma-separated, e.g. "
                             "adding shipped:scenarios/cluttered-train.csv) driven besides the training drives' "
                             "own scenarios", flag="--aggregation-scenarios", metavar="PATHS",
                             applies=_aggregating, applies_text="--aggregate > 0")  # fmt: skip
    demo_share: float = setting(1.0, "DAgger's mixture: in round r the demonstrations carry at most demo_share^r "
                                "of the sample weight (1: no cap)", "1", minimum=0, maximum=1,
                                applies=_aggregating, applies_text="--aggregate > 0")  # fmt: skip
    expert_margin: float = setting(2.0, "clearance the labelling expert keeps", "units", minimum=0,
                                   applies=_aggregating, applies_text="--aggregate > 0")  # fmt: skip
    backtracks: int = setting(3, "a round's refit is halved up to this many times until it drives the "
                              "aggregation suites no worse than the controller driven before it; none "
                              "accepted: see --demo-decay (0: every refit taken whole)", "1",
                              flag="--round-backtracks", minimum=0, legacy=0, applies=_aggregating,
                              applies_text="--aggregate > 0")  # fmt: skip
    demo_decay: float = setting(0.5, "when no step of a round's refit is taken, the demonstrations' weight is "
                                "multiplied by this and the next round refits without a new drive, its epoch "
                                "chosen on the training loss (0: the rounds stop there)", "1", minimum=0,
                                exclusive_maximum=1, legacy=0.0, applies=_aggregating,
                                applies_text="--aggregate > 0")  # fmt: skip
    keep_untrained: bool = setting(True, "the untrained controller is ranked with the rounds: a run all of whose "
                                   "rounds collide on validation more often than it by over --round-tolerance "
                                   "keeps it (and says so)", legacy=False, applies=_aggregating,
                                   applies_text="--aggregate > 0")  # fmt: skip
    tolerance: float = setting(0.005, "the rise in the aggregation suites' collision and failure rates a "
                               "round's refit may bring and still be taken", "1", flag="--round-tolerance",
                               minimum=0, maximum=1, applies=_aggregating,
                               applies_text="--aggregate > 0")  # fmt: skip

    def __post_init__(self) -> None:
        check_fields(self)


@dataclass(frozen=True)
class ValidationConfig:
    """What the run is judged on: held-out drives (best epoch) and a scenario suite (best round)."""

    fraction: float = setting(0.2, "share of the drives held out for validation (whole drives)", "1",
                              flag="--validation-fraction", exclusive_minimum=0, exclusive_maximum=1)  # fmt: skip
    scenarios: str = setting(f"{SHIPPED}scenarios/validation.csv,{SHIPPED}scenarios/cluttered-validation.csv,"
                             f"{SHIPPED}scenarios/stress-validation.csv",
                             "closed-loop validation suites (comma-separated: one obstacle, cluttered, stress); "
                             "the round kept is the one that does best on them", flag="--validation-scenarios",
                             metavar="PATHS")
    clearance_target: float = setting(1.0, "rounds are ranked by fewest collisions, most successes, then the "
                                      "worst clearance up to this, then SPL", "units")  # fmt: skip

    def __post_init__(self) -> None:
        check_fields(self)


@dataclass(frozen=True)
class RunConfig:
    """Every setting of a training run (train.py's options); saved as config.json and in the checkpoint."""

    out: str = setting("", "run directory (empty: runs/YYYYmmdd-HHMMSS in the current directory)", metavar="DIR",
                       on_resume="apply")  # fmt: skip
    seed: int = setting(0, "seeds every random draw: the drive split and each epoch's shuffling")
    device: str = setting("cpu", "torch device of every tensor (cpu, cuda, cuda:1, ...)", check=_device_problem)
    dtype: Literal["float32", "float64"] = setting("float64", "floating-point type of the controller and data")
    threads: int = setting(0, "torch CPU threads (0: torch's default); the rounding, hence the result bits, "
                           "depends on it", minimum=0, on_resume="apply")  # fmt: skip
    tensorboard: bool = setting(True, "write TensorBoard event files into OUT/tensorboard", on_resume="apply")
    rooms: bool = setting(False, "also the shipped rooms-and-corridors suites (walls, polygons; docs/planning.md): "
                          "rooms-train in aggregation, tuning and safety, rooms-validation in validation",
                          flag="--rooms")  # fmt: skip
    controller: ControllerConfig = section(ControllerConfig, "the controller trained")
    data: DataConfig = section(DataConfig, "the demonstrations")
    train: TrainConfig = section(TrainConfig, "one fit (per aggregation round)")
    aggregation: AggregationConfig = section(AggregationConfig, "closed-loop data aggregation")
    validation: ValidationConfig = section(ValidationConfig, "validation and the choice of the round kept")
    robot: RobotConfig = section(RobotConfig, "the robot and its navigation law", flag_prefix="robot-")
    tune: TuningSettings = section(TuningSettings, "closed-loop tuning after the fit and aggregation (docs/tuning.md)",
                                   flag_prefix="tune-")  # fmt: skip
    safety: SafetySettings = section(SafetySettings, "no silent unsafe controller: safety tuning when the kept "
                                     "controller collides on validation (docs/tuning.md)")  # fmt: skip

    def __post_init__(self) -> None:
        check_fields(self)

    def suites(self, name: str) -> str:
        """The comma-separated suites of ``name`` (``aggregation``, ``validation``, ``tune``, ``safety``: an
        empty ``--safety-scenarios`` is ``--tune-scenarios``), with the rooms suites added under ``--rooms``."""
        value = getattr(self, name).scenarios
        if name == "safety" and not value.strip():
            value = self.tune.scenarios
        if not self.rooms:
            return value
        extra = f"{SHIPPED}scenarios/rooms-{'validation' if name == 'validation' else 'train'}.csv"
        return f"{value},{extra}" if value.strip() else extra

    @property
    def torch_dtype(self) -> torch.dtype:
        return getattr(torch, self.dtype)


if __name__ == "__main__":  # python -m neurofuzzy.learn.config: the README's option table
    sys.stdout.write(markdown_tables(RunConfig))
