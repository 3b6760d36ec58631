"""A Gymnasium environment of the paper's robot among obstacles of any shape, one robot and a batched vector form.

``import neurofuzzy.envs`` registers it as ``neurofuzzy/ObstacleAvoidance-v0`` (``gymnasium.make``); the
classes are :class:`ObstacleAvoidanceEnv` (one robot) and
:class:`~neurofuzzy.envs.vector_environment.ObstacleAvoidanceVectorEnv` (N robots on the batched simulator's
tensors, in its own module and importable from here too). The physics are those of
:mod:`neurofuzzy.world.simulator`: eq. 1 integrated exactly over ``dt`` by the one definition both share
(:func:`neurofuzzy.world.kinematics.integrate`, on floats here, on tensors there), the simulator's collision and
clearance (:mod:`neurofuzzy.envs.physics`) and the same termination, whose outcome is the simulator's
:class:`~neurofuzzy.world.simulator.Outcome`; the perception and the law are those of
:mod:`neurofuzzy.world.navigation`.

**Worlds**: a scenario's discs and its shapes (walls, polylines and polygons of the scenario CSV's WKT
``obstacles`` column, :meth:`~neurofuzzy.world.scenarios.Scenarios.obstacles`). The one robot steps on plain
Python floats (microseconds a step) among discs with the default robot (exact geometry, a point or the disc of
``robot_radius``); among shapes, with a rectangular body (``RobotConfig.length`` > 0), ``perception="scan"`` or
``d_obs_from="body"`` it steps on one-robot tensors through the simulator's functions (about 1.5 ms a step among
rooms, 3 ms with the scan, 7 ms with the body; docs/environment.md).

**Observation** ``Box(5,)`` float32

===  =============  =====  ===================================================================================
idx  name           unit   meaning
===  =============  =====  ===================================================================================
0    ``theta_obs``  deg    bearing of the nearest obstacle surface in view, fuzzy convention (negative =
                           left); 0 when none is in view
1    ``d_obs``      units  distance to that surface (negative inside it, >= -1000; from the body with
                           ``d_obs_from="body"``); ``sensor_range`` when none in view
2    ``seen``       1      1.0 when an obstacle is in view (range and field of view of ``RobotConfig``), else 0
3    ``alpha_att``  deg    direction of the target relative to the heading, wrap(theta_att - theta),
                           counter-clockwise (left) positive, in [-180, 180)
4    ``d_goal``     units  distance to the target (clipped to 1e4)
===  =============  =====  ===================================================================================

The first two are the fuzzy controller's inputs, so a repulsive controller is a policy
``action = controller(obs[:2])``. With ``perception="scan"`` they come from the simulated range sensor
(:mod:`neurofuzzy.world.range_sensor`); its noise and dropouts are drawn from a torch generator seeded from
``np_random`` at each reset, so ``reset(seed=...)`` reproduces an episode.

**Action** ``Box(1,)`` float32, by ``action_type``

===============  =====  =============  ==========================================================================
action_type      unit   range          meaning
===============  =====  =============  ==========================================================================
``"theta_rep"``  deg    [-135, 135]    the repulsive angle (positive = turn clockwise), composed with the
  (default)                            attraction by the paper's law (docs/design.md §3); ignored (0) when no
                                       obstacle is in view (or, with ``beyond_goal="ignore"``, what is seen
                                       lies beyond the target), exactly as in the simulator
``"steering"``   rad    +-phi_max      the steering angle phi itself (positive = left), clipped
===============  =====  =============  ==========================================================================

**Reward** per step: the progress towards the target, ``d_goal(before) - d_goal(after)`` (units, at most
``v dt`` = 0.1), plus ``goal_reward`` (+10) on reaching the target and ``collision_reward`` (-100) on a
collision.

**Termination**: ``terminated`` on reaching the target (distance <= ``goal_tolerance``) or on a collision
(the robot's clearance below 0 — the point's or the disc's of ``robot_radius``, or the rectangle's — at the new
pose or on the way there: swept, as in the simulator), checked in that order after moving; ``truncated`` after
``max_steps`` (3000) steps. ``info`` holds ``outcome`` (the :class:`Outcome` name in lower case: "running",
"goal", "collision", "timeout"), ``steps``, ``path_length`` and ``min_clearance`` (units), and the ``scenario`` id.

**Reset**: ``reset(seed=...)`` draws a scenario uniformly from ``scenarios`` (a suite, or a CSV path), or when
``scenarios`` is None the next fresh one from :func:`neurofuzzy.world.scenarios.generate_cluttered` (2–6 discs;
generated 256 at a time from a seed drawn from ``np_random``, so episodes are reproducible from ``reset(seed=)``);
``options={"index": i}`` picks row i of the suite.

**Errors** (``ValueError``, one line): an action that is not finite (NaN or inf would make the observation and
reward NaN for ever, poisoning a replay buffer) or of the wrong shape (one value for one robot, ``(N, 1)`` or
``(N,)`` for N robots); ``options["index"]`` outside the suite (the message names the index and the suite's
size) or without a suite; ``num_envs`` below 1. ``step()`` before ``reset()`` is a ``RuntimeError`` saying so.

Rendering (``render_mode="rgb_array"``) rasterises the scene with numpy in :mod:`neurofuzzy.envs.rendering`;
this module draws nothing.
"""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np
import torch

from neurofuzzy.envs.physics import clearance_at, scan_generator, swept_hits
from neurofuzzy.envs.spaces import (
    COLLISION_REWARD,
    D_GOAL_HIGH,
    D_OBS_LOW,
    GOAL_REWARD,
    OUTCOME_NAMES,
    THETA_REP_LIMIT,
    action_space,
    checked_actions,
    checked_index,
    observation_space,
    refuse_unsupported,
    suite_of,
)
from neurofuzzy.envs.vector_environment import ObstacleAvoidanceVectorEnv
from neurofuzzy.extras import require
from neurofuzzy.world.kinematics import integrate, wrap_float
from neurofuzzy.world.navigation import DEFAULT_CONFIG, RobotConfig, perceive_scene, repelling
from neurofuzzy.world.obstacles import Obstacles
from neurofuzzy.world.scenarios import Scenarios, generate_cluttered
from neurofuzzy.world.scene import Scene
from neurofuzzy.world.simulator import Outcome

gym = require("gymnasium", "envs", "the Gymnasium environment")

__all__ = [
    "COLLISION_REWARD",
    "GENERATED_BATCH",
    "GOAL_REWARD",
    "OUTCOME_NAMES",
    "THETA_REP_LIMIT",
    "ObstacleAvoidanceEnv",
    "ObstacleAvoidanceVectorEnv",
    "numpy_controller",
]

#: Without a suite, scenarios are generated this many at a time (one seed from ``np_random`` per batch).
GENERATED_BATCH = 256

# The members as module names: the one-robot step compares them every step, and an enum attribute costs more.
RUNNING, GOAL, COLLISION, TIMEOUT = Outcome.RUNNING, Outcome.GOAL, Outcome.COLLISION, Outcome.TIMEOUT


def _on_tensors(config: RobotConfig) -> bool:
    """The robot or its perception needs the tensor path (a rectangle, the scan, d_obs from the body)."""
    return config.has_body or config.perception == "scan" or config.d_obs_from == "body"


def _one(*values: float) -> list[torch.Tensor]:
    return [torch.tensor([v], dtype=torch.float64) for v in values]


class ObstacleAvoidanceEnv(gym.Env):
    """One robot among obstacles of any shape (see the module docstring for the spaces, reward and termination).

    Args:
        scenarios: a :class:`~neurofuzzy.world.scenarios.Scenarios` suite or a scenario CSV to draw from;
            None: a fresh cluttered scenario at every reset.
        action_type: ``"theta_rep"`` (deg, through the paper's law) or ``"steering"`` (phi, rad).
        config: the robot and the law's constants.
        render_mode: None or ``"rgb_array"``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        scenarios: Scenarios | str | os.PathLike | None = None,
        action_type: str = "theta_rep",
        config: RobotConfig = DEFAULT_CONFIG,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.suite = suite_of(scenarios)
        self.action_type = action_type
        refuse_unsupported(config, type(self).__name__)
        self.config = config
        self.render_mode = render_mode
        self.observation_space = observation_space(config)
        self.action_space = action_space(action_type, config)
        self._table = None if self.suite is None else _scenario_table(self.suite)
        self.obstacles: list[tuple[float, float, float]] = []  # the discs (x, y, r)
        self.segments: list[tuple[float, float, float, float]] = []  # the walls' and polygons' edges
        self.path: list[tuple[float, float]] = []
        self._generated: list = []  # scenarios generated ahead when there is no suite
        self._world: Obstacles | None = None  # the scenario's obstacles as one-robot tensors (the tensor path)
        self._generator: torch.Generator | None = None

    # --- physics ---------------------------------------------------------------------------------------------

    def _perceive(self) -> tuple[float, float, bool, float]:
        """(theta_obs deg, d_obs units, seen, clearance minus robot_radius) at the current pose."""
        c = self.config
        if self._world is not None:
            x, y, theta = _one(self.x, self.y, self.theta)
            clearance = float(clearance_at(self._world, x, y, theta, c)[0])
            return (*_perceive_one(self._world, self.x, self.y, self.theta, c, self._generator), clearance)
        best_d, best_t, seen_any, clearance = math.inf, 0.0, False, math.inf
        near_d, near_t = math.inf, 0.0
        for ox, oy, r in self.obstacles:
            dx, dy = ox - self.x, oy - self.y
            d = math.hypot(dx, dy) - r
            t = -math.degrees(wrap_float(math.atan2(dy, dx) - self.theta))
            clearance = min(clearance, d)
            if d < near_d:
                near_d, near_t = d, t
            if d <= c.sensor_range and abs(t) <= c.field_of_view_deg and d < best_d:
                best_d, best_t, seen_any = d, t, True
        if not seen_any:
            best_d, best_t = near_d, near_t
        return best_t, best_d, seen_any, clearance - c.robot_radius

    def _swept(self, before: tuple[float, float], previous: float) -> bool:
        """Whether the robot touched an obstacle on its way from ``before`` (as the simulator checks it)."""
        c = self.config
        world = self._world
        if world is None:  # discs on floats: only a robot within half a step of one at either end can
            if min(previous, self._clearance) > 0.5 * c.speed * c.dt:
                return False
            world = Obstacles.from_discs(torch.tensor(self.obstacles, dtype=torch.float64).reshape(1, -1, 3))
        bx, by, x, y, theta, now, prev = _one(*before, self.x, self.y, self.theta, self._clearance, previous)
        return bool(swept_hits(world, (bx, by), x, y, theta, c, now, prev)[0])

    def _observe(self) -> np.ndarray:
        theta_obs, d_obs, seen, self._clearance = self._perceive()
        self._seen, self._theta_obs, self._d_obs = seen, theta_obs, d_obs
        att = math.atan2(self.goal[1] - self.y, self.goal[0] - self.x)
        self._theta_att = att
        d_goal = math.hypot(self.goal[0] - self.x, self.goal[1] - self.y)
        self._d_goal = d_goal
        return np.array(
            [theta_obs if seen else 0.0, max(d_obs, D_OBS_LOW) if seen else self.config.sensor_range,
             1.0 if seen else 0.0, math.degrees(wrap_float(att - self.theta)), min(d_goal, D_GOAL_HIGH)],
            dtype=np.float32,
        )  # fmt: skip

    def _info(self) -> dict[str, Any]:
        c = self.config
        return {
            "outcome": OUTCOME_NAMES[self.outcome],
            "steps": self.steps,
            "path_length": self.steps * c.speed * c.dt,
            "min_clearance": self.min_clearance,
            "scenario": self.scenario_id,
        }

    def _check(self, before: tuple[float, float] | None = None, previous: float = math.inf) -> None:
        """Termination at the current pose (and on the way from ``before``, the previous position, whose
        clearance was ``previous``): collision, then goal, then timeout (as the simulator)."""
        c = self.config
        clearance = self._clearance
        self.min_clearance = min(self.min_clearance, clearance)
        if clearance < 0 or (before is not None and self._swept(before, previous)):
            self.outcome = COLLISION
        elif self._d_goal <= c.goal_tolerance:
            self.outcome = GOAL
        elif self.steps >= c.max_steps:
            self.outcome = TIMEOUT

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = options or {}
        if "index" in options and self._table is None:
            raise ValueError("options['index'] picks a row of a scenario suite; this environment has none")
        if self._table is not None:
            i = checked_index(options["index"], len(self._table)) if "index" in options else None
            row = self._table[i if i is not None else int(self.np_random.integers(len(self._table)))]
        else:
            if seed is not None or not self._generated:
                batch = generate_cluttered(GENERATED_BATCH, seed=int(self.np_random.integers(2**31 - 1)),
                                           prefix="generated-")  # fmt: skip
                self._generated = _scenario_table(batch)[::-1]
            row = self._generated.pop()
        self.scenario_id, (self.x, self.y, self.theta), self.goal, self.obstacles, (world, k) = row
        self._world = None
        if world.has_segments or _on_tensors(self.config):
            self._world = world.select(torch.tensor([k]))
        self.segments = [] if not world.has_segments else [
            tuple(s) for s, m in zip(self._world.segments[0].tolist(), self._world.segment_mask[0].tolist(),
                                     strict=True) if m
        ]  # fmt: skip
        self._generator = scan_generator(self.np_random, self.config)
        self.theta = wrap_float(self.theta)
        self.steps, self.outcome, self.min_clearance = 0, RUNNING, math.inf
        self.path = [(self.x, self.y)]
        obs = self._observe()
        self._check()
        return obs, self._info()

    def step(self, action):
        if not hasattr(self, "outcome"):
            raise RuntimeError("step() before reset(): call reset() to start an episode")
        if self.outcome != RUNNING:
            raise RuntimeError("step() after the episode ended: call reset()")
        c = self.config
        a = float(checked_actions(action, None, self.action_type)[0])
        if self.action_type == "theta_rep":
            repels = repelling(self._seen, self._d_obs, self._d_goal, c)
            theta_rep = min(max(a, -THETA_REP_LIMIT), THETA_REP_LIMIT) if repels else 0.0
            theta_or = wrap_float(self._theta_att - math.radians(theta_rep))
            phi = c.k_phi * wrap_float(theta_or - self.theta)
        else:
            phi = a
        phi = min(max(phi, -c.phi_max), c.phi_max)
        before, previous = (self.x, self.y), self._clearance
        self.x, self.y, self.theta = integrate(self.x, self.y, self.theta, phi, c)
        self.steps += 1
        d_before = self._d_goal
        obs = self._observe()
        self._check(before, previous)
        self.path.append((self.x, self.y))
        reward = d_before - self._d_goal
        if self.outcome == GOAL:
            reward += GOAL_REWARD
        elif self.outcome == COLLISION:
            reward += COLLISION_REWARD
        terminated = self.outcome in (GOAL, COLLISION)
        truncated = self.outcome == TIMEOUT
        return obs, float(reward), terminated, truncated, self._info()

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from neurofuzzy.envs.rendering import rasterise  # numpy only

        return rasterise(self.obstacles, (self.x, self.y, self.theta), self.goal, self.path, segments=self.segments)


def _scenario_table(s: Scenarios) -> list[tuple]:
    """Every scenario as plain floats: (id, start pose, goal, [(x, y, r), ...], (the suite's obstacles, row))."""
    world = s.obstacles()
    obs, mask = world.discs.to("cpu", torch.float64).tolist(), world.disc_mask.to("cpu").tolist()
    world = world.to("cpu", torch.float64)
    cols = [getattr(s, c).to("cpu", torch.float64).tolist() for c in ("start_x", "start_y", "start_theta",
                                                                       "goal_x", "goal_y")]  # fmt: skip
    return [
        (ident, (cols[0][i], cols[1][i], cols[2][i]), (cols[3][i], cols[4][i]),
         [tuple(o) for o, m in zip(obs[i], mask[i], strict=True) if m], (world, i))
        for i, ident in enumerate(s.ids)
    ]  # fmt: skip


def numpy_controller(layer: torch.nn.Module):
    """A repulsive controller as a cheap numpy function ``(theta_obs, d_obs) -> theta_rep`` (deg), from a
    per-rule TS layer's ``centres (N, M)``, ``widths (N, M)`` and ``singletons (N, 1)``: the height method
    normalised in the log domain, as the layer does. For driving :class:`ObstacleAvoidanceEnv` fast."""
    a = layer.centres.detach().cpu().double().numpy()
    b = layer.widths.detach().cpu().double().numpy()
    c = layer.singletons.detach().cpu().double().numpy()[:, 0]
    inv = 1.0 / (2.0 * b * b)

    def controller(theta_obs: float, d_obs: float) -> float:
        z = -(((theta_obs - a[:, 0]) ** 2) * inv[:, 0] + ((d_obs - a[:, 1]) ** 2) * inv[:, 1])
        w = np.exp(z - z.max())
        return float(w @ c / w.sum())

    return controller


def _perceive_one(world: Obstacles, x: float, y: float, theta: float, config: RobotConfig,
                  generator: torch.Generator | None = None) -> tuple[float, float, bool]:  # fmt: skip
    """(theta_obs deg, d_obs units, seen) of one robot in its world ``(1, ...)`` through :func:`perceive_scene`."""
    px, py, pt = _one(x, y, theta)
    p = perceive_scene(Scene(px, py, pt, px, py, world), config, generator)
    return float(p.theta_obs[0]), float(p.d_obs[0]), bool(p.seen[0])


def _scan_view(obstacles: list, x: float, y: float, theta: float, config: RobotConfig) -> tuple[float, float, bool]:
    """(theta_obs deg, d_obs units, seen) of one robot among its discs ``[(x, y, r), ...]`` through
    :func:`perceive_scene` (the simulated range sensor, or d_obs from the body)."""
    discs = torch.tensor([list(o) for o in obstacles], dtype=torch.float64).reshape(1, -1, 3)
    return _perceive_one(Obstacles.from_discs(discs), x, y, theta, config)
