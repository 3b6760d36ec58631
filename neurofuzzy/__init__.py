"""neurofuzzy: learn Takagi–Sugeno fuzzy controllers for mobile-robot navigation from expert drives."""

from neurofuzzy.controller_file import (
    ControllerFileError,
    RuleBase,
    load_controller,
    paper_controller,
    save_controller,
)
from neurofuzzy.equations import manual_gradients
from neurofuzzy.layer import WIDTH_FLOOR, TSFuzzyLayer

__all__ = [
    "WIDTH_FLOOR",
    "ControllerFileError",
    "RuleBase",
    "TSFuzzyLayer",
    "load_controller",
    "manual_gradients",
    "paper_controller",
    "save_controller",
]
