"""The untrained controller's universes follow the sensor: a sensor that reaches R units (:func:`sensor_reach`:
``--robot-sensor-range``, and ``--scan-range`` with ``--perception scan``) gives ``d_obs`` the universe ``[0, R]``,
the paper's three distance terms S, M, L stretched with it (centres 0, R/2, R, widths 6.37 R / 30), so "large"
still means "at the edge of what the robot can see". The bearing ``theta_obs`` keeps the paper's ±90° universe
(its terms name directions, LL = far left, whatever the field of view).

At the paper's 30 units :func:`sensor_controller` is :func:`~neurofuzzy.fuzzy.controller_file.build_controller`
itself, bit for bit.
"""

from __future__ import annotations

import dataclasses

import torch

from neurofuzzy.fuzzy.controller_file import RuleBase, build_controller, paper_controller, paper_like, shared_layer
from neurofuzzy.fuzzy.refine import parse_added_terms, refine
from neurofuzzy.fuzzy.shared_layer import FuzzyLayer

#: The input whose universe is the sensor's reach.
RANGE_INPUT = "d_obs"


def sensor_reach(robot: object) -> float:
    """How far the robot perceives, units: ``sensor_range``, and with a simulated scan (``perception == "scan"``)
    no farther than the scan's ``scan_range``. ``robot`` is a :class:`~neurofuzzy.world.navigation.RobotConfig`
    (read by attribute, so the fuzzy core imports nothing of the world; a config without scan settings has none)."""
    reach = float(robot.sensor_range)  # type: ignore[attr-defined]
    if getattr(robot, "perception", "geometry") == "scan":
        reach = min(reach, float(robot.scan_range))  # type: ignore[attr-defined]
    return reach


def rescale_input(base: RuleBase, name: str, hi: float) -> RuleBase:
    """``base`` with input ``name``'s universe ``[lo, hi0]`` mapped linearly onto ``[lo, hi]``: every term's
    centre ``c -> lo + (c - lo) k`` and width ``w -> w k``, ``k = (hi - lo) / (hi0 - lo)``."""
    inputs = []
    for v in base.inputs:
        if v.name == name:
            lo, hi0 = v.universe
            if not hi > lo:
                raise ValueError(f"{name}: the universe's upper end must exceed {lo}, got {hi}")
            k = (hi - lo) / (hi0 - lo)
            terms = tuple(dataclasses.replace(t, centre=lo + (t.centre - lo) * k, width=t.width * k) for t in v.terms)
            v = dataclasses.replace(v, universe=(lo, hi), terms=terms)
        inputs.append(v)
    if all(v.name != name for v in base.inputs):
        raise ValueError(f"the rule base has no input {name!r}")
    return dataclasses.replace(base, inputs=tuple(inputs))


def sensor_controller(
    terms: str = "shared",
    constraints: bool = True,
    sensor_range: float = 30.0,
    dtype: torch.dtype | None = None,
    device: torch.device | str | None = None,
    added_terms: str = "",
) -> FuzzyLayer:
    """The untrained Table 1 controller (as :func:`~neurofuzzy.fuzzy.controller_file.build_controller`) with the
    ``d_obs`` universe ``[0, sensor_range]`` (units), and the terms ``added_terms`` names
    (:func:`~neurofuzzy.fuzzy.refine.parse_added_terms`) inserted after the rescaling.

    Raises:
        AddedTermError: an ``added_terms`` entry that names no input or term of Table 1, or a taken name.
    """
    base = paper_controller(dtype=torch.float64).rulebase
    if next(v for v in base.inputs if v.name == RANGE_INPUT).universe[1] == sensor_range and not added_terms:
        return build_controller(terms, constraints, dtype=dtype, device=device)
    scaled = refine(rescale_input(base, RANGE_INPUT, sensor_range), parse_added_terms(added_terms))
    if terms == "per-rule":
        return paper_like(scaled).to(dtype=dtype, device=device)
    if terms != "shared":
        raise ValueError(f"terms must be 'shared' or 'per-rule', got {terms!r}")
    return shared_layer(scaled, constrained=constraints, dtype=dtype, device=device)
