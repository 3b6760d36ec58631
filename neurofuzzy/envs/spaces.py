"""What the one-robot and the vector environment share: the spaces, the checked actions, the rewards and the
outcome names (the spaces' tables are in :mod:`neurofuzzy.envs.environment`)."""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from neurofuzzy.extras import require
from neurofuzzy.world.navigation import RobotConfig
from neurofuzzy.world.scenarios import Scenarios, load_scenarios
from neurofuzzy.world.simulator import Outcome

spaces = require("gymnasium.spaces", "envs", "the Gymnasium environment")

THETA_REP_LIMIT = 135.0  # deg, the output universe
GOAL_REWARD = 10.0
COLLISION_REWARD = -100.0

#: ``info["outcome"]``: each :class:`Outcome`'s name in lower case, indexed by its value ("running", "goal", ...).
OUTCOME_NAMES = tuple(o.name.lower() for o in sorted(Outcome))

#: Bounds of the observation's distances (units): d_obs is at least minus an obstacle's radius, d_goal is
#: clipped to this (the suites' targets are at most ~200 units away).
D_OBS_LOW, D_GOAL_HIGH = -1000.0, 1.0e4


def suite_of(scenarios: Scenarios | str | os.PathLike | None) -> Scenarios | None:
    """A suite as given, or loaded from its CSV (None stays None)."""
    if scenarios is None or isinstance(scenarios, Scenarios):
        return scenarios
    return load_scenarios(scenarios)


def refuse_unsupported(config: RobotConfig, owner: str) -> None:
    """Raise ValueError, naming ``owner`` (the environment's class), for a law the environments cannot follow:
    ``--attractor plan`` needs the plan's state, which only the batched simulator of evaluate.py / train.py
    keeps."""
    if config.attractor != "goal":
        raise ValueError(f"{owner}: attractor {config.attractor!r} is not supported here (only the simulator of "
                         "evaluate.py / train.py follows a plan); use attractor 'goal'")  # fmt: skip


def observation_space(config: RobotConfig) -> spaces.Box:
    """``Box(5,)`` float32 of ``[theta_obs, d_obs, seen, alpha_att, d_goal]``."""
    low = np.array([-180.0, D_OBS_LOW, 0.0, -180.0, 0.0], dtype=np.float32)
    high = np.array([180.0, config.sensor_range, 1.0, 180.0, D_GOAL_HIGH], dtype=np.float32)
    return spaces.Box(low, high, dtype=np.float32)


def action_space(action_type: str, config: RobotConfig) -> spaces.Box:
    """``Box(1,)`` float32: theta_rep in degrees or phi in radians."""
    if action_type == "theta_rep":
        limit = THETA_REP_LIMIT
    elif action_type == "steering":
        limit = config.phi_max
    else:
        raise ValueError(f"action_type must be 'theta_rep' or 'steering', got {action_type!r}")
    return spaces.Box(-limit, limit, shape=(1,), dtype=np.float32)


def checked_actions(action: Any, n: int | None, action_type: str) -> np.ndarray:
    """``action`` as ``(n,)`` float64 (``n`` None: one robot, a scalar or one element); raises ValueError for the
    wrong number of values or a non-finite one, which would make the observation and reward NaN for ever."""
    try:
        a = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"action must be numbers ({action_type}), got {action!r}") from None
    want = 1 if n is None else n
    if a.size != want or (n is not None and a.ndim not in (1, 2)) or (a.ndim == 2 and a.shape[1] != 1):
        what = "one value, shape (1,)" if n is None else f"{n} actions, shape ({n}, 1), one per robot"
        raise ValueError(f"action: expected {what}; got shape {a.shape}")
    a = a.reshape(want)
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        where = "" if n is None else f" of robot {int(bad[0])}"
        raise ValueError(f"action{where} is {a[bad[0]]} ({action_type}): actions must be finite")
    return a


def checked_index(value: Any, n: int) -> int:
    """``options["index"]`` checked against a suite of ``n`` scenarios."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ValueError(f"options['index'] must be a whole number, got {value!r}")
    if not 0 <= value < n:
        raise ValueError(f"options['index'] = {value} is outside the suite of {n} scenario(s) (0..{n - 1})")
    return int(value)
