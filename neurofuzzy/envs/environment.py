"""A Gymnasium environment of the paper's robot among circular obstacles, one robot and a batched vector form.

``import neurofuzzy.envs`` registers it as ``neurofuzzy/ObstacleAvoidance-v0`` (``gymnasium.make``); the
classes are :class:`ObstacleAvoidanceEnv` (one robot, stepped on plain Python floats so that a step costs
microseconds) and :class:`ObstacleAvoidanceVectorEnv` (N robots on the batched simulator's tensors). The
physics are those of :mod:`neurofuzzy.world.simulator`: eq. 1 integrated exactly over ``dt`` by the one
definition both share (:func:`neurofuzzy.world.kinematics.integrate`, on floats here, on tensors there) and the same
termination, whose outcome is the simulator's :class:`~neurofuzzy.world.simulator.Outcome`; the perception and the
law are those of :mod:`neurofuzzy.world.navigation`.

**Observation** ``Box(5,)`` float32

===  =============  =====  ===================================================================================
idx  name           unit   meaning
===  =============  =====  ===================================================================================
0    ``theta_obs``  deg    bearing of the nearest obstacle surface in view, fuzzy convention (negative =
                           left); 0 when none is in view
1    ``d_obs``      units  distance to that surface (negative inside it, >= -1000); ``sensor_range`` when
                           none in view
2    ``seen``       1      1.0 when an obstacle is in view (range and field of view of ``RobotConfig``), else 0
3    ``alpha_att``  deg    direction of the target relative to the heading, wrap(theta_att - theta),
                           counter-clockwise (left) positive, in [-180, 180)
4    ``d_goal``     units  distance to the target (clipped to 1e4)
===  =============  =====  ===================================================================================

The first two are the fuzzy controller's inputs, so a repulsive controller is a policy
``action = controller(obs[:2])``.

**Action** ``Box(1,)`` float32, by ``action_type``

===============  =====  =============  ==========================================================================
action_type      unit   range          meaning
===============  =====  =============  ==========================================================================
``"theta_rep"``  deg    [-135, 135]    the repulsive angle (positive = turn clockwise), composed with the
  (default)                            attraction by the paper's law (docs/design.md §3); ignored (0) when no
                                       obstacle is in view, exactly as in the simulator
``"steering"``   rad    +-phi_max      the steering angle phi itself (positive = left), clipped
===============  =====  =============  ==========================================================================

**Reward** per step: the progress towards the target, ``d_goal(before) - d_goal(after)`` (units, at most
``v dt`` = 0.1), plus ``goal_reward`` (+10) on reaching the target and ``collision_reward`` (-100) on a
collision.

**Termination**: ``terminated`` on reaching the target (distance <= ``goal_tolerance``) or on a collision
(``d_obs < robot_radius`` for any obstacle), checked in that order after moving, as in the simulator;
``truncated`` after ``max_steps`` (3000) steps. ``info`` holds ``outcome`` (the :class:`Outcome` name in
lower case: "running", "goal", "collision", "timeout"), ``steps``, ``path_length`` and ``min_clearance`` (units),
and the ``scenario`` id.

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

from neurofuzzy.extras import require
from neurofuzzy.world.kinematics import integrate, wrap_float
from neurofuzzy.world.navigation import (
    DEFAULT_CONFIG,
    RobotConfig,
    attraction_angle,
    compose,
    perceive_scene,
    steer,
    wrap_angle,
)
from neurofuzzy.world.obstacles import Obstacles
from neurofuzzy.world.scenarios import Scenarios, generate_cluttered, load_scenarios
from neurofuzzy.world.scene import Scene
from neurofuzzy.world.simulator import Outcome

gym = require("gymnasium", "envs", "the Gymnasium environment")
spaces = require("gymnasium.spaces", "envs", "the Gymnasium environment")

THETA_REP_LIMIT = 135.0  # deg, the output universe
#: Without a suite, scenarios are generated this many at a time (one seed from ``np_random`` per batch).
GENERATED_BATCH = 256
GOAL_REWARD = 10.0
COLLISION_REWARD = -100.0


#: ``info["outcome"]``: each :class:`Outcome`'s name in lower case, indexed by its value ("running", "goal", ...).
OUTCOME_NAMES = tuple(o.name.lower() for o in sorted(Outcome))
# The members as module names: the one-robot step compares them every step, and an enum attribute costs more.
RUNNING, GOAL, COLLISION, TIMEOUT = Outcome.RUNNING, Outcome.GOAL, Outcome.COLLISION, Outcome.TIMEOUT


def _suite(scenarios: Scenarios | str | os.PathLike | None) -> Scenarios | None:
    if scenarios is None or isinstance(scenarios, Scenarios):
        return scenarios
    return load_scenarios(scenarios)


#: Bounds of the observation's distances (units): d_obs is at least minus an obstacle's radius, d_goal is
#: clipped to this (the suites' targets are at most ~200 units away).
D_OBS_LOW, D_GOAL_HIGH = -1000.0, 1.0e4


def _observation_space(config: RobotConfig) -> spaces.Box:
    low = np.array([-180.0, D_OBS_LOW, 0.0, -180.0, 0.0], dtype=np.float32)
    high = np.array([180.0, config.sensor_range, 1.0, 180.0, D_GOAL_HIGH], dtype=np.float32)
    return spaces.Box(low, high, dtype=np.float32)


def _action_space(action_type: str, config: RobotConfig) -> spaces.Box:
    if action_type == "theta_rep":
        limit = THETA_REP_LIMIT
    elif action_type == "steering":
        limit = config.phi_max
    else:
        raise ValueError(f"action_type must be 'theta_rep' or 'steering', got {action_type!r}")
    return spaces.Box(-limit, limit, shape=(1,), dtype=np.float32)


def _actions(action: Any, n: int | None, action_type: str) -> np.ndarray:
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


class ObstacleAvoidanceEnv(gym.Env):
    """One robot among circular obstacles (see the module docstring for the spaces, reward and termination).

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
        self.suite = _suite(scenarios)
        self.action_type = action_type
        self.config = config
        self.render_mode = render_mode
        self.observation_space = _observation_space(config)
        self.action_space = _action_space(action_type, config)
        self._table = None if self.suite is None else _scenario_table(self.suite)
        self.obstacles: list[tuple[float, float, float]] = []
        self.path: list[tuple[float, float]] = []
        self._generated: list = []  # scenarios generated ahead when there is no suite

    # --- physics on floats ---------------------------------------------------------------------------------

    def _perceive(self) -> tuple[float, float, bool, float]:
        """(theta_obs deg, d_obs units, seen, clearance to the nearest surface) at the current pose."""
        c = self.config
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
        if c.perception == "scan" or c.d_obs_from == "body":  # the simulated range sensor, or d_obs from the
            # body (the vector env gets both from perceive_scene)
            best_t, best_d, seen_any = _scan_view(self.obstacles, self.x, self.y, self.theta, c)
        return best_t, best_d, seen_any, clearance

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

    def _check(self) -> None:
        """Termination at the current pose: collision, then goal, then timeout (as the simulator)."""
        c = self.config
        clearance = self._clearance - c.robot_radius
        self.min_clearance = min(self.min_clearance, clearance)
        if clearance < 0:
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
            i = _index(options["index"], len(self._table)) if "index" in options else None
            row = self._table[i if i is not None else int(self.np_random.integers(len(self._table)))]
        else:
            if seed is not None or not self._generated:
                batch = generate_cluttered(GENERATED_BATCH, seed=int(self.np_random.integers(2**31 - 1)),
                                           prefix="generated-")  # fmt: skip
                self._generated = _scenario_table(batch)[::-1]
            row = self._generated.pop()
        self.scenario_id, (self.x, self.y, self.theta), self.goal, self.obstacles = row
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
        a = float(_actions(action, None, self.action_type)[0])
        if self.action_type == "theta_rep":
            theta_rep = min(max(a, -THETA_REP_LIMIT), THETA_REP_LIMIT) if self._seen else 0.0
            theta_or = wrap_float(self._theta_att - math.radians(theta_rep))
            phi = c.k_phi * wrap_float(theta_or - self.theta)
        else:
            phi = a
        phi = min(max(phi, -c.phi_max), c.phi_max)
        self.x, self.y, self.theta = integrate(self.x, self.y, self.theta, phi, c)
        self.steps += 1
        before = self._d_goal
        obs = self._observe()
        self._check()
        self.path.append((self.x, self.y))
        reward = before - self._d_goal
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

        return rasterise(self.obstacles, (self.x, self.y, self.theta), self.goal, self.path)


def _index(value: Any, n: int) -> int:
    """``options["index"]`` checked against a suite of ``n`` scenarios."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ValueError(f"options['index'] must be a whole number, got {value!r}")
    if not 0 <= value < n:
        raise ValueError(f"options['index'] = {value} is outside the suite of {n} scenario(s) (0..{n - 1})")
    return int(value)


def _scenario_table(s: Scenarios) -> list[tuple[str, tuple[float, float, float], tuple[float, float], list]]:
    """Every scenario as plain floats: (id, start pose, goal, [(x, y, r), ...])."""
    world = s.obstacles()
    obs, mask = world.discs.to("cpu", torch.float64).tolist(), world.disc_mask.to("cpu").tolist()
    cols = [getattr(s, c).to("cpu", torch.float64).tolist() for c in ("start_x", "start_y", "start_theta",
                                                                       "goal_x", "goal_y")]  # fmt: skip
    return [
        (ident, (cols[0][i], cols[1][i], cols[2][i]), (cols[3][i], cols[4][i]),
         [tuple(o) for o, m in zip(obs[i], mask[i], strict=True) if m])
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


class ObstacleAvoidanceVectorEnv(gym.vector.VectorEnv):
    """N robots at once on the batched simulator's tensors (float64, CPU), with same-step autoreset.

    Spaces, reward and termination are those of :class:`ObstacleAvoidanceEnv`, batched: observations
    ``(N, 5)``, actions ``(N, 1)``. When a robot's episode ends, the observation returned for it is already the
    first of its next episode (the last one is in ``infos["final_obs"]``, with ``infos["final_info"]``).

    Args:
        num_envs: N.
        scenarios: the suite to draw from (a CSV path or a Scenarios); None: the cluttered training suite.
        action_type, config: as for :class:`ObstacleAvoidanceEnv`.
    """

    metadata = {"autoreset_mode": gym.vector.AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int,
        scenarios: Scenarios | str | os.PathLike | None = None,
        action_type: str = "theta_rep",
        config: RobotConfig = DEFAULT_CONFIG,
    ) -> None:
        from neurofuzzy.world.scenarios import CLUTTERED_TRAIN_PATH

        if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer) or num_envs < 1:
            raise ValueError(f"num_envs must be a whole number >= 1, got {num_envs!r}")
        self.num_envs = int(num_envs)
        self.suite = _suite(scenarios if scenarios is not None else CLUTTERED_TRAIN_PATH).to("cpu", torch.float64)
        self.action_type = action_type
        self.config = config
        self.single_observation_space = _observation_space(config)
        self.single_action_space = _action_space(action_type, config)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, self.num_envs)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, self.num_envs)
        world = self.suite.obstacles()  # the discs (this env's worlds; shapes are the one-robot env's)
        self._world = Obstacles.from_discs(world.discs, world.disc_mask).columnar()  # (S, K, 3), (S, K)

    def _draw(self, which: torch.Tensor) -> None:
        """New scenarios for the robots in ``which`` (bool ``(N,)``)."""
        n = int(which.sum())
        if n == 0:
            return
        pick = torch.from_numpy(self.np_random.integers(len(self.suite), size=n)).long()
        s = self.suite
        self.index[which] = pick
        self.x[which], self.y[which] = s.start_x[pick], s.start_y[pick]
        self.theta[which] = wrap_angle(s.start_theta[pick])
        self.steps[which] = 0
        self.min_clearance[which] = math.inf

    def _scene(self) -> Scene:
        s, i = self.suite, self.index
        return Scene(self.x, self.y, self.theta, s.goal_x[i], s.goal_y[i], self._world.select(i))

    def _observe(self, scene: Scene) -> tuple[np.ndarray, Any]:
        p = perceive_scene(scene, self.config)
        att = attraction_angle(self.x, self.y, scene.goal_x, scene.goal_y)
        d_goal = torch.hypot(scene.goal_x - self.x, scene.goal_y - self.y)
        obs = torch.stack([
            torch.where(p.seen, p.theta_obs, 0.0),
            torch.where(p.seen, p.d_obs.clamp_min(D_OBS_LOW), self.config.sensor_range),
            p.seen.double(), torch.rad2deg(wrap_angle(att - self.theta)), d_goal.clamp_max(D_GOAL_HIGH),
        ], dim=-1)  # fmt: skip
        return obs.float().numpy(), (p, att, d_goal)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        n = self.num_envs
        self.index = torch.zeros(n, dtype=torch.long)
        self.x, self.y, self.theta = (torch.zeros(n, dtype=torch.float64) for _ in range(3))
        self.steps = torch.zeros(n, dtype=torch.long)
        self.min_clearance = torch.full((n,), math.inf, dtype=torch.float64)
        self._draw(torch.ones(n, dtype=torch.bool))
        obs, self._last = self._observe(self._scene())
        return obs, {}

    def step(self, actions):
        if not hasattr(self, "_last"):
            raise RuntimeError("step() before reset(): call reset() to start the episodes")
        c = self.config
        a = torch.from_numpy(_actions(actions, self.num_envs, self.action_type))
        p, att, d_before = self._last
        if self.action_type == "theta_rep":
            theta_rep = torch.where(p.seen, a.clamp(-THETA_REP_LIMIT, THETA_REP_LIMIT), 0.0)
            phi = steer(compose(att, theta_rep), self.theta, c)
        else:
            phi = a.clamp(-c.phi_max, c.phi_max)
        self.x, self.y, self.theta = integrate(self.x, self.y, self.theta, phi, c)
        self.steps += 1
        scene = self._scene()
        clearance = scene.clearance() - c.robot_radius
        self.min_clearance = torch.minimum(self.min_clearance, clearance)
        d_goal = torch.hypot(scene.goal_x - self.x, scene.goal_y - self.y)
        collision = clearance < 0
        goal = ~collision & (d_goal <= c.goal_tolerance)
        timeout = ~collision & ~goal & (self.steps >= c.max_steps)
        reward = (d_before - d_goal) + GOAL_REWARD * goal + COLLISION_REWARD * collision
        terminated, truncated = collision | goal, timeout
        done = terminated | truncated
        obs, last = self._observe(scene)
        infos: dict[str, Any] = {}
        if bool(done.any()):
            outcome = torch.where(collision, Outcome.COLLISION, torch.where(goal, Outcome.GOAL, Outcome.TIMEOUT))
            infos["final_obs"] = obs.copy()
            infos["final_info"] = {
                "outcome": np.array([OUTCOME_NAMES[int(o)] for o in outcome]),
                "steps": self.steps.numpy().copy(),
                "min_clearance": self.min_clearance.numpy().copy(),
            }
            infos["_final_obs"] = done.numpy()
            self._draw(done)
            obs, last = self._observe(self._scene())
        self._last = last
        return obs, reward.numpy(), terminated.numpy(), truncated.numpy(), infos


def _scan_view(obstacles: list, x: float, y: float, theta: float, config: RobotConfig) -> tuple[float, float, bool]:
    """(theta_obs deg, d_obs units, seen) of one robot among its discs through :func:`perceive_scene` (the
    simulated range sensor, or d_obs from the body)."""
    discs = torch.tensor([list(o) for o in obstacles], dtype=torch.float64).reshape(1, -1, 3)
    one = torch.tensor([x], dtype=torch.float64), torch.tensor([y], dtype=torch.float64)
    pose = (*one, torch.tensor([theta], dtype=torch.float64))
    p = perceive_scene(Scene(*pose, *one, Obstacles.from_discs(discs)), config)
    return float(p.theta_obs[0]), float(p.d_obs[0]), bool(p.seen[0])
