"""Drive an IR-SIM robot with one of our controllers, one world file at a time.

Each step (row t of :class:`IrsimRun`'s record, the same order as our simulator's):

1. the law's point ``(x, y, theta)`` from IR-SIM's rear-axle state (:func:`~neurofuzzy.irsim.conventions.law_pose`);
2. the controller's inputs: ``sensing="lidar"`` from the robot's LiDAR (nearest valid return in view,
   :func:`~neurofuzzy.irsim.conventions.scan_perception`), or ``sensing="exact"`` from the world's circles with our
   own :func:`~neurofuzzy.world.navigation.perceive_scene` (disc worlds; for parity);
3. the policy's steering command phi_t (clipped to +-phi_max): the navigation law around a repulsive controller
   (:class:`LawPolicy`), or the scripted expert (:class:`ExpertPolicy`, static disc worlds);
4. ``lag="native"``: IR-SIM turns the heading with the previous command (recorded as the applied angle);
   ``lag="compensate"``: the command is written into the steering state first, so it acts in this step as in eq. 1;
5. ``env.step`` moves every object, then the sensors, then IR-SIM's collision check;
6. the outcome at pose t+1: **collision** when IR-SIM's body intersects an obstacle, else **goal** when the law's
   point is within ``goal_tolerance`` of the goal, else **timeout** after ``max_steps`` steps.

The start is checked the same way before the first step. Conventions: :mod:`neurofuzzy.irsim.conventions`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import torch

from neurofuzzy.irsim import require_irsim
from neurofuzzy.irsim.conventions import (
    LAG_MODES,
    action,
    applied_steering,
    body_box_of,
    compensate_lag,
    law_pose,
    lidar_mount,
    robot_problems,
    scan_from_message,
)
from neurofuzzy.world.expert import ScriptedExpert
from neurofuzzy.world.laser_scan import LaserScan, perceive_scan
from neurofuzzy.world.navigation import (
    DEFAULT_CONFIG,
    Perception,
    RepulsiveController,
    RobotConfig,
    attraction_angle,
    compose,
    perceive_scene,
    repelling,
    steer,
)
from neurofuzzy.world.obstacles import Obstacles
from neurofuzzy.world.scene import Scene

DTYPE = torch.float64


class Observation(NamedTuple):
    """What a policy sees at one step of N worlds driven together, each ``(N,)`` (float64, units and rad): the law's
    point, the goal, the perception, and the worlds' static circles ``discs`` ``(N, K, 3)`` ``[x, y, r]`` with
    ``disc_mask`` ``(N, K)`` (None when a world has other obstacles)."""

    x: torch.Tensor
    y: torch.Tensor
    theta: torch.Tensor
    goal_x: torch.Tensor
    goal_y: torch.Tensor
    perception: Perception
    discs: torch.Tensor | None
    disc_mask: torch.Tensor | None


#: A policy: Observation -> (phi (N,) rad, theta_rep (N,) deg; NaN where it has no repulsive angle).
Policy = Callable[[Observation], tuple[torch.Tensor, torch.Tensor]]


@dataclass
class LawPolicy:
    """The paper's navigation law around a repulsive controller ``(B, 2) -> (B, 1)`` (theta_rep deg)."""

    controller: RepulsiveController
    config: RobotConfig = DEFAULT_CONFIG

    def __call__(self, obs: Observation) -> tuple[torch.Tensor, torch.Tensor]:
        p = obs.perception
        with torch.no_grad():
            raw = self.controller(torch.stack([p.theta_obs, p.d_obs], dim=-1)).reshape(-1).to(DTYPE)
        d_goal = torch.hypot(obs.goal_x - obs.x, obs.goal_y - obs.y)
        active = repelling(p.seen, p.d_obs, d_goal, self.config)
        theta_rep = torch.where(active, raw, torch.zeros_like(raw))
        theta_or = compose(attraction_angle(obs.x, obs.y, obs.goal_x, obs.goal_y), theta_rep)
        return steer(theta_or, obs.theta, self.config), theta_rep


@dataclass
class ExpertPolicy:
    """The scripted expert, in worlds of static circles (it plans on their tangent graph)."""

    expert: ScriptedExpert

    def __call__(self, obs: Observation) -> tuple[torch.Tensor, torch.Tensor]:
        if obs.discs is None:
            raise ValueError("the scripted expert plans among static circles only; a world has other obstacles")
        scene = Scene(obs.x, obs.y, obs.theta, obs.goal_x, obs.goal_y, Obstacles.from_discs(obs.discs, obs.disc_mask))
        return self.expert.steering(scene), torch.full_like(obs.x, math.nan)


OUTCOMES = ("goal", "collision", "timeout")
#: The per-step record of :class:`IrsimRun`.
RECORD_KEYS = ("x", "y", "theta", "rear_x", "rear_y", "phi_command", "phi", "theta_obs", "d_obs", "seen",
               "theta_rep", "clearance", "moving", "body")  # fmt: skip


@dataclass
class IrsimRun:
    """One world driven to its end. Lengths in units, effort in deg (mean abs applied steering angle).

    ``record`` (when asked for) holds per-step lists, row t = the state before step t, plus the final pose:
    ``x, y, theta`` (the law's point), ``rear_x, rear_y`` (IR-SIM's pose), ``phi_command`` (what the policy
    commanded, rad), ``phi`` (the angle that turned the heading in that step, rad), ``theta_obs`` (deg),
    ``d_obs``, ``seen``, ``theta_rep`` (deg), ``clearance`` (body to the nearest obstacle), ``moving`` and
    ``body`` (shapely geometries of the moving obstacles and of the robot); ``static`` holds the static
    obstacles' geometries. ``hit`` (a collision only): what the body touched and where, ``KIND/PART`` (see
    :func:`collision_kind`).
    """

    world: str
    outcome: str
    steps: int
    path_length: float
    straight: float
    min_clearance: float
    steering_effort: float
    start: tuple[float, float, float]
    goal: tuple[float, float]
    discs: torch.Tensor | None
    problems: list[str]
    record: dict[str, list] | None = None
    static: list | None = None
    hit: str | None = None


#: Where on the body a collision happened: ``front`` within this far of the nose, ``rear`` behind the rear axle.
FRONT_BAND = 0.5


def collision_kind(obstacle: Any, moving: bool) -> str:
    """The kind of IR-SIM obstacle a body touched: ``pedestrian`` (it moves), ``wall`` (a ``linestring``),
    ``circle``, ``polygon`` or IR-SIM's shape name."""
    if moving:
        return "pedestrian"
    return {"linestring": "wall"}.get(obstacle.shape, obstacle.shape)


def body_part(contact_x: float, length: float, rear_overhang: float) -> str:
    """``front`` / ``side`` / ``rear``: where along the body (``contact_x`` units ahead of the rear axle) it
    touched; ``front`` is the last :data:`FRONT_BAND` units before the nose."""
    if contact_x >= length - rear_overhang - FRONT_BAND:
        return "front"
    return "rear" if contact_x < 0 else "side"


def _circle(obj: Any) -> tuple[float, float, float] | None:
    if obj.shape != "circle":
        return None
    c = obj.geometry.centroid
    return (c.x, c.y, float(obj.radius))


class _World:
    """One IR-SIM environment being driven, and its running totals."""

    def __init__(self, env: Any, name: str, config: RobotConfig, law_offset: float, sensing: str, record: bool,
                 fast: bool = True):  # fmt: skip
        import shapely

        from neurofuzzy.irsim.fast import Caster, StaticStepper, lidar_problem, static_problem, uninstall

        self.shapely, self.env, self.name, self.config, self.law_offset = shapely, env, name, config, law_offset
        self.robot = robot = env.robot_list[0]
        self.problems = robot_problems(robot, config)
        self.obstacles = list(env.obstacle_list)
        self.moving = [o for o in self.obstacles if o.beh_config and not o.static]  # only a behavior moves one
        self.static = np.array([o.geometry for o in self.obstacles if o not in self.moving], dtype=object)
        circles = [_circle(o) for o in self.obstacles]
        self.all_circles = bool(circles) and all(c is not None for c in circles)
        self.discs = torch.tensor(circles, dtype=DTYPE) if self.all_circles and not self.moving else None
        uninstall(env)  # a reused environment's LiDAR is IR-SIM's own again
        self.stepper = StaticStepper(env) if fast and static_problem(env) is None else None
        if fast and self.stepper is None and robot.lidar is not None and lidar_problem(env) is None:
            Caster(env).install()  # env.step as it is, the LiDAR cast with IR-SIM's kernel, static edges once
        self._geometries = None if self.moving else self.static
        if sensing == "exact" and not self.all_circles:
            raise ValueError(f"{name}: exact sensing needs a world of circles")
        self.mount = lidar_mount(robot, law_offset) if sensing == "lidar" else None
        self.box = body_box_of(robot, law_offset) if config.d_obs_from == "body" else None
        self.goal = tuple(float(v) for v in np.asarray(robot.goal, dtype=float).reshape(-1)[:2])
        self.rows: dict[str, list] | None = {k: [] for k in RECORD_KEYS} if record else None
        self.x, self.y, self.theta = law_pose(robot.state, law_offset)
        self.start = (self.x, self.y, self.theta)
        self.straight = math.hypot(self.goal[0] - self.x, self.goal[1] - self.y)
        self.clear = self.min_clear = self.clearance()
        self.steps, self.length, self.effort = 0, 0.0, 0.0
        self.hit: str | None = None
        collided = len(self.geometries()) and bool(shapely.intersects(robot.geometry, self.geometries()).any())
        self.outcome = "collision" if collided else "goal" if self.straight <= config.goal_tolerance else None
        if collided:
            self.hit = self.what_hit()

    def geometries(self) -> np.ndarray:
        if self._geometries is not None:
            return self._geometries
        return np.concatenate([self.static, np.array([o.geometry for o in self.moving], dtype=object)])

    def clearance(self) -> float:
        g = self.geometries()
        return float(self.shapely.distance(self.robot.geometry, g).min()) if len(g) else math.inf

    def scan_message(self) -> dict[str, Any]:
        """The LiDAR's scan now, as ``env.get_lidar_scan()`` gives it."""
        return self.stepper.message() if self.stepper is not None else self.env.get_lidar_scan()

    def circles(self) -> torch.Tensor:
        return torch.tensor([_circle(o) for o in self.obstacles], dtype=DTYPE)  # (K, 3)

    def keep(self, phi_cmd: float, phi: float, p: tuple, theta_rep: float) -> None:
        if self.rows is None:
            return
        r = self.robot
        values = (self.x, self.y, self.theta, float(r.state[0, 0]), float(r.state[1, 0]), phi_cmd, phi, *p,
                  theta_rep, self.clear, [o.geometry for o in self.moving], r.geometry)  # fmt: skip
        for k, v in zip(RECORD_KEYS, values, strict=True):
            self.rows[k].append(v)

    def step(self, phi_cmd: float, lag: str, p: tuple, theta_rep: float) -> None:
        c, robot = self.config, self.robot
        if lag == "compensate":
            compensate_lag(robot, phi_cmd)
        phi = applied_steering(robot)
        self.keep(phi_cmd, phi, p, theta_rep)
        if self.stepper is not None:
            self.stepper.step(action(phi_cmd, c))
        else:
            self.env.step(action(phi_cmd, c))
        x, y, self.theta = law_pose(robot.state, self.law_offset)
        self.length += math.hypot(x - self.x, y - self.y)
        self.x, self.y = x, y
        self.steps += 1
        self.effort += abs(phi)
        self.clear = self.clearance()
        self.min_clear = min(self.min_clear, self.clear)
        if self.stepper.collision if self.stepper is not None else robot.collision:
            self.outcome = "collision"
            self.hit = self.what_hit()
        elif math.hypot(self.goal[0] - x, self.goal[1] - y) <= c.goal_tolerance:
            self.outcome = "goal"
        elif self.steps >= c.max_steps:
            self.outcome = "timeout"

    def what_hit(self) -> str | None:
        """``KIND/PART`` of the first obstacle the body intersects now (None: none does)."""
        sh, robot = self.shapely, self.robot
        objs = [o for o in self.obstacles if o not in self.moving] + self.moving
        touching = np.flatnonzero(sh.intersects(robot.geometry, self.geometries()))
        if not len(touching):
            return None
        o = objs[touching[0]]
        contact = sh.intersection(robot.geometry, o.geometry).centroid
        xr, yr, th = (float(v) for v in robot.state[:3, 0])
        ahead = (contact.x - xr) * math.cos(th) + (contact.y - yr) * math.sin(th)
        xs = sh.get_coordinates(robot.geometry)
        rel = (xs[:, 0] - xr) * math.cos(th) + (xs[:, 1] - yr) * math.sin(th)
        length, back = float(rel.max() - rel.min()), float(-rel.min())
        return f"{collision_kind(o, o in self.moving)}/{body_part(ahead, length, back)}"

    def result(self) -> IrsimRun:
        effort = math.degrees(self.effort / self.steps) if self.steps else 0.0
        return IrsimRun(self.name, self.outcome, self.steps, self.length, self.straight, self.min_clear, effort,
                        self.start, self.goal, self.discs, self.problems, self.rows,
                        list(self.static) if self.rows is not None else None, self.hit)  # fmt: skip


def _perceive(worlds: list[_World], config: RobotConfig) -> Perception:
    """The perception of each of ``worlds``, ``(N,)`` each (``config.d_obs_from == "body"``: d_obs from each
    world's robot body, :func:`~neurofuzzy.irsim.conventions.body_box_of`)."""
    box = worlds[0].box
    if any(w.box != box for w in worlds):  # robots of different bodies: one world at a time
        parts = [_perceive([w], config) for w in worlds]
        return Perception(*(torch.cat([getattr(p, f) for p in parts]) for f in Perception._fields))
    if worlds[0].mount is None:  # exact: our geometry perception of the current circles
        tables = [w.circles() for w in worlds]
        k = max(len(t) for t in tables)
        obs = torch.zeros(len(worlds), k, 3, dtype=DTYPE)
        mask = torch.zeros(len(worlds), k, dtype=torch.bool)
        for i, t in enumerate(tables):
            obs[i, : len(t)], mask[i, : len(t)] = t, True
        x, y, th = (torch.tensor([getattr(w, a) for w in worlds], dtype=DTYPE) for a in ("x", "y", "theta"))
        gx, gy = (torch.tensor([w.goal[i] for w in worlds], dtype=DTYPE) for i in (0, 1))
        world = Obstacles.from_discs(obs, mask)
        if box is not None:
            from neurofuzzy.world.body_view import perceive_from_body

            return perceive_from_body(x, y, th, world, config, box)
        return perceive_scene(Scene(x, y, th, gx, gy, world), config)
    if all(w.stepper is not None for w in worlds):  # the static stepper's arrays, no message round trip
        first = worlds[0].stepper.lidar
        same = all(w.stepper.lidar.number == first.number and w.mount == worlds[0].mount for w in worlds)
        if same:
            ranges = np.stack([np.where(w.stepper.valid, w.stepper.ranges, np.inf) for w in worlds])
            batch = LaserScan(torch.from_numpy(ranges), float(first.angle_min), float(first.angle_inc),
                              float(first.range_min), float(first.range_max))  # fmt: skip
            return perceive_scan(batch, config.field_of_view_deg, config.sensor_range, *worlds[0].mount, box)
    scans = [scan_from_message(w.scan_message()) for w in worlds]
    first = scans[0]
    geometry = lambda sc: (sc.n_beams, sc.angle_min, sc.angle_increment, sc.range_min, sc.range_max)  # noqa: E731
    if all(geometry(sc) == geometry(first) and w.mount == worlds[0].mount for sc, w in zip(scans, worlds, strict=True)):
        batch = LaserScan(torch.stack([sc.ranges for sc in scans]), *geometry(first)[1:])  # (N, B): one call
        return perceive_scan(batch, config.field_of_view_deg, config.sensor_range, *worlds[0].mount, box)
    parts = [perceive_scan(sc, config.field_of_view_deg, config.sensor_range, *w.mount, box) for sc, w in
             zip(scans, worlds, strict=True)]  # fmt: skip
    return Perception(*(torch.stack([getattr(p, f) for p in parts]) for f in Perception._fields))


def open_worlds(worlds: Sequence[str | os.PathLike], seed: int | None = 0) -> list[Any]:
    """IR-SIM environments of the world files (headless), to drive several policies in with ``drive_many(...,
    envs=...)``; the caller ends them (``env.end(0)``)."""
    irsim = require_irsim()
    return [irsim.make(str(path), display=False, log_level="ERROR", seed=seed) for path in worlds]


def drive_many(
    worlds: Sequence[str | os.PathLike],
    policy: Policy,
    *,
    config: RobotConfig = DEFAULT_CONFIG,
    law_offset: float | None = None,
    sensing: str = "lidar",
    lag: str = "native",
    record: bool = False,
    seed: int | None = 0,
    fast: bool = True,
    envs: Sequence[Any] | None = None,
) -> list[IrsimRun]:
    """Drive the first robot of each IR-SIM world file with ``policy`` to its end, the worlds in lockstep (one
    batched policy call per step for the worlds still running; each world is its own IR-SIM environment).

    Args:
        worlds: IR-SIM world YAML files.
        policy: :class:`LawPolicy`, :class:`ExpertPolicy` or any ``Observation -> (phi, theta_rep)``.
        config: the robot and the law's constants (speed, steering gain and limit, goal tolerance, max_steps,
            field of view, sensor range); dt is the world's ``step_time``.
        law_offset: the law's point ahead of the rear axle, units (None: each world's ``custom.neurofuzzy``,
            else 0).
        sensing: ``"lidar"`` (the robot's LiDAR) or ``"exact"`` (the world's circles, our geometry perception).
        lag: ``"native"`` (IR-SIM's one-step steering lag) or ``"compensate"``.
        record: keep the per-step record (and geometries, for rendering).
        seed: IR-SIM's random seed of each environment (rvo, noise); None leaves it.
        fast: step worlds whose obstacles never move with :class:`~neurofuzzy.irsim.fast.StaticStepper` (IR-SIM's
            own robot step and ray casting without the per-step rebuild); False: ``env.step`` everywhere.
        envs: environments of ``worlds`` from :func:`open_worlds`, reset here and left open (None: made and
            ended here).
    """
    if sensing not in ("lidar", "exact"):
        raise ValueError(f"sensing must be 'lidar' or 'exact', got {sensing!r}")
    if lag not in LAG_MODES:
        raise ValueError(f"lag must be one of {LAG_MODES}, got {lag!r}")
    if envs is not None and len(envs) != len(worlds):
        raise ValueError(f"got {len(envs)} environments for {len(worlds)} worlds")
    from neurofuzzy.irsim.worlds import read_world

    irsim = require_irsim()
    made: list[Any] = []
    try:
        every: list[_World] = []
        for i, path in enumerate(worlds):
            doc = read_world(path)
            offset = law_offset
            if offset is None:
                offset = float(((doc.get("custom") or {}).get("neurofuzzy") or {}).get("law_offset", 0.0))
            if envs is None:
                env = irsim.make(str(path), display=False, log_level="ERROR", seed=seed)
                made.append(env)
            else:
                env = envs[i]
                env.reset()
            every.append(_World(env, Path(path).stem, config, offset, sensing, record, fast))
        discs, mask = _disc_table(every)
        goal_x, goal_y = (torch.tensor([w.goal[i] for w in every], dtype=DTYPE) for i in (0, 1))
        while running := [i for i, w in enumerate(every) if w.outcome is None]:
            now = [every[i] for i in running]
            idx = torch.tensor(running)
            p = _perceive(now, config)
            x, y, th = (torch.tensor([getattr(w, a) for w in now], dtype=DTYPE) for a in ("x", "y", "theta"))
            sub = (discs[idx], mask[idx]) if discs is not None else (None, None)
            phi, theta_rep = policy(Observation(x, y, th, goal_x[idx], goal_y[idx], p, *sub))
            phi = phi.to(DTYPE).reshape(-1).clamp(-config.phi_max, config.phi_max).tolist()
            theta_rep = theta_rep.to(DTYPE).reshape(-1).tolist()
            seen = p.theta_obs.tolist(), p.d_obs.tolist(), p.seen.tolist()
            for j, w in enumerate(now):
                w.step(phi[j], lag, (seen[0][j], seen[1][j], seen[2][j]), theta_rep[j])
        if record:
            p = _perceive(every, config)
            for i, w in enumerate(every):
                w.keep(math.nan, applied_steering(w.robot), (float(p.theta_obs[i]), float(p.d_obs[i]),
                                                             bool(p.seen[i])), math.nan)  # fmt: skip
        return [w.result() for w in every]
    finally:
        for env in made:
            env.end(0)


def _disc_table(worlds: list[_World]) -> tuple[torch.Tensor | None, torch.Tensor | None]:
    """The worlds' static circles padded to ``(N, K, 3)`` with a mask, or None when a world has others."""
    if any(w.discs is None for w in worlds):
        return None, None
    k = max(len(w.discs) for w in worlds)
    discs = torch.zeros(len(worlds), k, 3, dtype=DTYPE)
    mask = torch.zeros(len(worlds), k, dtype=torch.bool)
    for i, w in enumerate(worlds):
        discs[i, : len(w.discs)], mask[i, : len(w.discs)] = w.discs, True
    return discs, mask


def drive(world: str | os.PathLike, policy: Policy, **options: Any) -> IrsimRun:
    """One world: :func:`drive_many` of ``[world]`` (same options)."""
    return drive_many([world], policy, **options)[0]


def load_policy(spec: str, config: RobotConfig = DEFAULT_CONFIG) -> Policy:
    """A policy from a command-line name: ``expert`` (the scripted expert), ``paper`` (the untrained Table 1), or a
    controller file (``controller.json`` or a ``.fis`` with 2 inputs and 1 output; ``shipped:NAME`` allowed)."""
    if spec == "expert":
        return ExpertPolicy(ScriptedExpert(config))
    from neurofuzzy.evaluate import load_robot_controller
    from neurofuzzy.fuzzy.controller_file import paper_controller
    from neurofuzzy.shipped import resolve_path

    layer = paper_controller(dtype=DTYPE) if spec == "paper" else load_robot_controller(resolve_path(spec))
    return LawPolicy(layer.infer if hasattr(layer, "infer") else layer, config)
