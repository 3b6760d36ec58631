"""The batched Gymnasium environment: N robots at once, each in its own world, on the simulator's tensors.

:class:`ObstacleAvoidanceVectorEnv` has the spaces, reward and termination of the one-robot
:class:`~neurofuzzy.envs.environment.ObstacleAvoidanceEnv` (tables there), batched: observations ``(N, 5)``,
actions ``(N, 1)``, rewards and flags ``(N,)``. Each robot's world is its scenario's whole
:class:`~neurofuzzy.world.obstacles.Obstacles` (discs, and the walls and polygon edges of the scenario CSV's WKT
``obstacles`` column), gathered for a robot when its scenario is drawn; every step works on all N robots at
once, with no Python loop over them. Perception is
:func:`~neurofuzzy.world.navigation.perceive_scene` (exact geometry, or the simulated range sensor with
``config.perception == "scan"``, from the reference point or the body with ``config.d_obs_from``), collision and
clearance those of the simulator (:mod:`neurofuzzy.envs.physics`: the rectangle of ``config.length`` / ``width`` /
``rear_overhang`` or the disc of ``robot_radius``; swept, so no wall is crossed between two steps). A noisy scan
draws from a torch generator seeded from ``np_random`` at each reset, so ``reset(seed=...)`` reproduces the
episodes.
"""

from __future__ import annotations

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
    observation_space,
    refuse_unsupported,
    suite_of,
)
from neurofuzzy.extras import require
from neurofuzzy.world.kinematics import integrate
from neurofuzzy.world.navigation import (
    DEFAULT_CONFIG,
    Perception,
    RobotConfig,
    attraction_angle,
    compose,
    perceive_scene,
    repelling,
    steer,
    wrap_angle,
)
from neurofuzzy.world.scenarios import Scenarios
from neurofuzzy.world.scene import Scene
from neurofuzzy.world.simulator import Outcome

gym = require("gymnasium", "envs", "the Gymnasium environment")

_NAMES = np.array(OUTCOME_NAMES)


class ObstacleAvoidanceVectorEnv(gym.vector.VectorEnv):
    """N robots at once on the batched simulator's tensors (float64, CPU), with same-step autoreset.

    Spaces, reward and termination are those of :class:`~neurofuzzy.envs.environment.ObstacleAvoidanceEnv`,
    batched: observations ``(N, 5)``, actions ``(N, 1)``. When a robot's episode ends, the observation returned for
    it is already the first of its next episode (the last one is in ``infos["final_obs"]``, with
    ``infos["final_info"]``). ``index`` ``(N,)`` holds each robot's row of the suite.

    Args:
        num_envs: N.
        scenarios: the suite to draw from (a CSV path or a Scenarios; discs and shapes); None: the cluttered
            training suite.
        action_type, config: as for :class:`~neurofuzzy.envs.environment.ObstacleAvoidanceEnv`.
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
        self.suite = suite_of(scenarios if scenarios is not None else CLUTTERED_TRAIN_PATH).to("cpu", torch.float64)
        self.action_type = action_type
        refuse_unsupported(config, type(self).__name__)
        self.config = config
        self.single_observation_space = observation_space(config)
        self.single_action_space = action_space(action_type, config)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, self.num_envs)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, self.num_envs)
        # Every scenario's obstacles (S, ...): discs stored column by column, and the shapes' segments if any.
        self._world = self.suite.obstacles().columnar()
        self._generator: torch.Generator | None = None

    def _draw(self, which: torch.Tensor) -> None:
        """New scenarios for the robots in ``which`` (bool ``(N,)``): their starts, targets and worlds."""
        n = int(which.sum())
        if n == 0:
            return
        pick = torch.from_numpy(self.np_random.integers(len(self.suite), size=n)).long()
        s = self.suite
        self.index[which] = pick
        self.x[which], self.y[which] = s.start_x[pick], s.start_y[pick]
        self.theta[which] = wrap_angle(s.start_theta[pick])
        self.goal_x[which], self.goal_y[which] = s.goal_x[pick], s.goal_y[pick]
        self.steps[which] = 0
        for mine, every in zip(self._robot_world, self._world, strict=True):  # (gathered once, not every step)
            mine[which] = every[pick]

    def _scene(self, rows: torch.Tensor | None = None) -> Scene:
        """The scene of every robot, or of the robots ``rows`` (int64)."""
        if rows is None:
            return Scene(self.x, self.y, self.theta, self.goal_x, self.goal_y, self._robot_world)
        return Scene(self.x[rows], self.y[rows], self.theta[rows], self.goal_x[rows], self.goal_y[rows],
                     self._robot_world.select(rows))  # fmt: skip

    def _observe(self, scene: Scene) -> tuple[np.ndarray, tuple[Perception, torch.Tensor, torch.Tensor]]:
        p = perceive_scene(scene, self.config, self._generator)
        att = attraction_angle(scene.x, scene.y, scene.goal_x, scene.goal_y)
        d_goal = torch.hypot(scene.goal_x - scene.x, scene.goal_y - scene.y)
        obs = torch.stack([
            torch.where(p.seen, p.theta_obs, 0.0),
            torch.where(p.seen, p.d_obs.clamp_min(D_OBS_LOW), self.config.sensor_range),
            p.seen.double(), torch.rad2deg(wrap_angle(att - scene.theta)), d_goal.clamp_max(D_GOAL_HIGH),
        ], dim=-1)  # fmt: skip
        return obs.float().numpy(), (p, att, d_goal)

    def _start(self, rows: torch.Tensor, obs: np.ndarray | None = None) -> np.ndarray:
        """Observe the robots ``rows`` (int64) at their (new) starts, into ``obs`` (None: every robot's, new);
        their clearance there starts the swept check and the minimum."""
        scene = self._scene(None if obs is None else rows)
        new, last = self._observe(scene)
        start = clearance_at(scene.obstacles, scene.x, scene.y, scene.theta, self.config)
        if obs is None:
            self._last, self._clearance, self.min_clearance = last, start, start.clone()
            return new
        (p, att, d_goal), (q, att_q, d_goal_q) = self._last, last
        p = Perception(*(t.index_copy(0, rows, u) for t, u in zip(p, q, strict=True)))
        self._last = (p, att.index_copy(0, rows, att_q), d_goal.index_copy(0, rows, d_goal_q))
        self._clearance[rows], self.min_clearance[rows] = start, start
        obs[rows.numpy()] = new
        return obs

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        n = self.num_envs
        self.index = torch.zeros(n, dtype=torch.long)
        self.x, self.y, self.theta, self.goal_x, self.goal_y = (torch.zeros(n, dtype=torch.float64) for _ in range(5))
        self.steps = torch.zeros(n, dtype=torch.long)
        self._robot_world = self._world.select(self.index).columnar()  # every robot's world, (N, ...)
        self._draw(torch.ones(n, dtype=torch.bool))
        self._generator = scan_generator(self.np_random, self.config)
        return self._start(torch.arange(n)), {}

    def step(self, actions):
        if not hasattr(self, "_last"):
            raise RuntimeError("step() before reset(): call reset() to start the episodes")
        c = self.config
        a = torch.from_numpy(checked_actions(actions, self.num_envs, self.action_type))
        p, att, d_before = self._last
        if self.action_type == "theta_rep":
            repels = repelling(p.seen, p.d_obs, d_before, c)  # d_before: the goal distance it was observed at
            theta_rep = torch.where(repels, a.clamp(-THETA_REP_LIMIT, THETA_REP_LIMIT), 0.0)
            phi = steer(compose(att, theta_rep), self.theta, c)
        else:
            phi = a.clamp(-c.phi_max, c.phi_max)
        before = (self.x, self.y)
        self.x, self.y, self.theta = integrate(self.x, self.y, self.theta, phi, c)
        self.steps += 1
        scene = self._scene()
        clearance = clearance_at(scene.obstacles, self.x, self.y, self.theta, c)
        self.min_clearance = torch.minimum(self.min_clearance, clearance)
        d_goal = torch.hypot(scene.goal_x - self.x, scene.goal_y - self.y)
        swept = swept_hits(scene.obstacles, before, self.x, self.y, self.theta, c, clearance, self._clearance)
        collision = (clearance < 0) | swept
        goal = ~collision & (d_goal <= c.goal_tolerance)
        timeout = ~collision & ~goal & (self.steps >= c.max_steps)
        reward = (d_before - d_goal) + GOAL_REWARD * goal + COLLISION_REWARD * collision
        terminated, truncated = collision | goal, timeout
        done = terminated | truncated
        obs, self._last = self._observe(scene)
        self._clearance = clearance
        infos: dict[str, Any] = {}
        if bool(done.any()):
            outcome = torch.where(collision, Outcome.COLLISION, torch.where(goal, Outcome.GOAL, Outcome.TIMEOUT))
            infos["final_obs"] = obs.copy()
            infos["final_info"] = {
                "outcome": _NAMES[outcome.numpy()],  # (iterating over the tensor cost ~2 ms at N = 1000)
                "steps": self.steps.numpy().copy(),
                "min_clearance": self.min_clearance.numpy().copy(),
            }
            infos["_final_obs"] = done.numpy()
            self._draw(done)
            obs = self._start(torch.nonzero(done).flatten(), obs)
        return obs, reward.numpy(), terminated.numpy(), truncated.numpy(), infos
