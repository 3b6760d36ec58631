"""neurofuzzy: learn Takagi–Sugeno fuzzy controllers for mobile-robot navigation from expert drives.

The core (layer, equations, controller file) imports nothing from the robot side; see the README for a map.
The training names (``RunConfig``, ``Trainer``, ...) and the estimators are imported on first use, so that
``import neurofuzzy`` stays the fuzzy core (and ``python -m neurofuzzy.world.drives`` and the other module
commands do not find themselves imported before they run).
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


_LAZY = {
    "ANFISRegressor": "neurofuzzy.anfis",
    "ANFISClassifier": "neurofuzzy.anfis",
    "RunConfig": "neurofuzzy.learn.config",
    "TrainConfig": "neurofuzzy.learn.training",
    "Trainer": "neurofuzzy.learn.training",
    "TrainingData": "neurofuzzy.learn.training",
}


def __getattr__(name: str):
    """The estimators (they import scikit-learn when it is installed) and the training names, on first use."""
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'neurofuzzy' has no attribute {name!r}")
