"""neurofuzzy: learn Takagi–Sugeno fuzzy controllers for mobile-robot navigation from expert drives.

The core (layer, equations, controller file) imports nothing from the robot side; see the README for a map.
"""

from neurofuzzy.fuzzy.controller_file import (
    ControllerFileError,
    RuleBase,
    build_controller,
    load_controller,
    paper_controller,
    save_controller,
)
from neurofuzzy.fuzzy.equations import LearningRates, manual_gradients
from neurofuzzy.fuzzy.layer import WIDTH_FLOOR, TSFuzzyLayer
from neurofuzzy.fuzzy.shared_layer import SharedTermLayer
from neurofuzzy.learn.config import RunConfig
from neurofuzzy.learn.training import TrainConfig, Trainer, TrainingData

__all__ = [
    "WIDTH_FLOOR",
    "ANFISClassifier",
    "ANFISRegressor",
    "ControllerFileError",
    "LearningRates",
    "RuleBase",
    "RunConfig",
    "SharedTermLayer",
    "TSFuzzyLayer",
    "TrainConfig",
    "Trainer",
    "TrainingData",
    "build_controller",
    "load_controller",
    "manual_gradients",
    "paper_controller",
    "save_controller",
]


def __getattr__(name: str):
    """``neurofuzzy.ANFISRegressor`` and ``ANFISClassifier`` are imported on first use (they import scikit-learn
    when that is installed)."""
    if name in ("ANFISRegressor", "ANFISClassifier"):
        import neurofuzzy.anfis

        return getattr(neurofuzzy.anfis, name)
    raise AttributeError(f"module 'neurofuzzy' has no attribute {name!r}")
