"""A cheaper IR-SIM step for worlds whose obstacles never move: IR-SIM's own pieces, without the per-step rebuild.

``env.step`` in IR-SIM 2.12 spends most of its time rebuilding what a static world does not change: the
geometry tree of every object, the LiDAR's broad phase and the boundary segments of every obstacle it sees, the
drawn beam geometry, and a status pass over every object. :class:`StaticStepper` does one step as ``env.step``
does it, in the same order, with IR-SIM's own functions:

1. the robot's own ``step(action, sensor_step=False)`` (IR-SIM's velocity limits and ``acker`` kinematics);
2. the LiDAR: IR-SIM's ray-casting kernel (``cast_ray_segments``) against the obstacles' boundary segments,
   gathered once at the start with IR-SIM's ``boundary_segments``; the beams leave the mount as
   ``Lidar2D.step`` casts them; a beam is valid when it hits within ``[range_min, range_max]``;
3. collision: the robot's geometry intersects an obstacle (IR-SIM's test, on prepared geometries).

It applies only where that is the whole of a step (:func:`static_problem` says why not otherwise): one robot, no
obstacle with a behaviour or kinematics that moves it, no ``map`` or unobstructed obstacle, a ``lidar2d`` without
noise, ``collision_mode: stop``. The test drives worlds of each static kind both ways and finds the same outcomes
and poses (tests/test_irsim_fast.py); the benchmark measures the gain (bench/bench_irsim.py prints it).

In a world with moving obstacles IR-SIM's ``env.step`` runs as it is (every behaviour, the status pass that
stops or loops a pedestrian), only the LiDAR's own step is replaced by :class:`Caster`: the same kernel, the
static segments gathered once and the moving obstacles' each step.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def lidar_problem(env: Any) -> str | None:
    """Why ``env``'s robot LiDAR cannot be cast by :class:`Caster` (None: it can, or there is none)."""
    if len(env.robot_list) != 1:
        return f"{len(env.robot_list)} robots"
    for o in env.obstacle_list:
        if o.shape == "map" or o.unobstructed:
            return f"obstacle {o.name} is a map or unobstructed"
    lidar = env.robot_list[0].lidar
    if lidar is not None and (lidar.sensor_type != "lidar2d" or lidar.noise):
        return "the LiDAR is not a noise-free lidar2d"
    return None


class Caster:
    """The robot's LiDAR cast as ``Lidar2D.step`` casts it, with IR-SIM's kernel, the static obstacles' boundary
    segments gathered once and the moving ones' each cast."""

    def __init__(self, env: Any):
        from irsim.lib.algorithm.ray_casting_2d import boundary_segments, cast_ray_segments

        self._boundary, self._cast = boundary_segments, cast_ray_segments
        self.robot, self.lidar = env.robot_list[0], env.robot_list[0].lidar
        fixed = [o for o in env.obstacle_list if o.static and not o.beh_config]
        self.moving = [o for o in env.obstacle_list if o not in fixed]
        geoms = [o._geometry for o in fixed if o._geometry_valid]
        self.seg_start, self.seg_end = boundary_segments(geoms) if geoms else (np.empty((0, 2)),) * 2
        self._angles = np.asarray(self.lidar.angle_list, dtype=float)
        self._offset = np.asarray(self.lidar.offset, dtype=float).reshape(-1)

    def cast(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(ranges, valid)`` ``(B,)`` from the robot's ``state`` (as ``range_data`` and ``valid``)."""
        lid = self.lidar
        x, y, th = float(state[0, 0]), float(state[1, 0]), float(state[2, 0])
        ox, oy, oyaw = self._offset[0], self._offset[1], self._offset[2] if self._offset.size > 2 else 0.0
        c, s = math.cos(th), math.sin(th)
        origin = np.array([x + c * ox - s * oy, y + s * ox + c * oy])
        a = self._angles + (th + oyaw)
        directions = np.column_stack((np.cos(a), np.sin(a)))
        start, end = self.seg_start, self.seg_end
        moving = [o._geometry for o in self.moving if o._geometry_valid]
        if moving:
            ms, me = self._boundary(moving)
            start, end = np.concatenate([start, ms]), np.concatenate([end, me])
        ranges, hit = self._cast(origin, directions, start, end, lid.range_max)
        in_band = (ranges >= lid.range_min) & (ranges <= lid.range_max)
        return np.clip(ranges, lid.range_min, lid.range_max), (hit >= 0) & in_band

    def install(self) -> None:
        """Make the LiDAR's own ``step`` this cast (for ``env.step`` in worlds with moving obstacles); it skips
        the drawn beam geometry and the per-beam velocities, which nothing here reads."""
        lid = self.lidar

        def step(state: np.ndarray) -> None:
            lid._state = state
            lid.range_data[:], lid.valid[:] = self.cast(state)

        lid.step = step


def uninstall(env: Any) -> None:
    """Give the robot's LiDAR its own ``step`` back (after :meth:`Caster.install`)."""
    lidar = env.robot_list[0].lidar if env.robot_list else None
    if lidar is not None and "step" in vars(lidar):
        del lidar.step


def static_problem(env: Any) -> str | None:
    """Why ``env`` cannot be stepped by :class:`StaticStepper` (None: it can)."""
    why = lidar_problem(env)
    if why is not None:
        return why
    if env._world_param.collision_mode != "stop":
        return f"collision_mode {env._world_param.collision_mode!r}"
    for o in env.obstacle_list:
        if not o.static or o.beh_config:
            return f"obstacle {o.name} moves"
    return None


class StaticStepper:
    """Steps the one robot of a static IR-SIM world (see the module docstring); ``ranges``/``valid`` mirror the
    LiDAR's ``range_data``/``valid`` after each step (``(B,)``, units / bool)."""

    def __init__(self, env: Any):
        import shapely

        why = static_problem(env)
        if why is not None:
            raise ValueError(f"not a static world: {why}")
        self.env, self.robot, self._shapely = env, env.robot_list[0], shapely
        self.obstacles = np.array([o._geometry for o in env.obstacle_list if o._geometry_valid], dtype=object)
        shapely.prepare(self.obstacles)
        self.lidar = self.robot.lidar
        self.caster = Caster(env) if self.lidar is not None else None
        self.collision = False
        self.scan()

    def scan(self) -> None:
        """Cast the LiDAR from the robot's current pose (into ``ranges``, ``valid``)."""
        if self.caster is not None:
            self.ranges, self.valid = self.caster.cast(self.robot.state)

    def step(self, action: np.ndarray) -> None:
        """One IR-SIM step of the robot with ``action`` ``[[v], [phi]]``, then its scan and collision check."""
        self.env._bind_config()
        self.robot.step(action, sensor_step=False)
        self.scan()
        if len(self.obstacles):
            self.collision = bool(self._shapely.intersects(self.robot._geometry, self.obstacles).any())

    def message(self) -> dict[str, Any]:
        """The scan as ``env.get_lidar_scan()`` gives it (the fields the bridge reads)."""
        lid = self.lidar
        return {"angle_min": lid.angle_min, "angle_max": lid.angle_max, "angle_increment": lid.angle_inc,
                "range_min": lid.range_min, "range_max": lid.range_max, "ranges": self.ranges,
                "valid": self.valid}  # fmt: skip
