"""The paper's navigation law (docs/design.md §2–§3): perception, composition and steering, batched.

Every function takes and returns tensors of shape ``(R,)`` (R robots), angles in radians in the world frame
(REP 103: x forward, y left, counter-clockwise positive) except the two fuzzy variables, which follow the
paper in degrees:

=============  =====================================================  ========
variable       meaning                                                unit
=============  =====================================================  ========
``theta_obs``  bearing of the obstacle centre, **negative = left**    degrees
``d_obs``      distance from the reference point to the obstacle      units
               surface (negative inside the obstacle)
``theta_rep``  repulsive angle, **positive = turn clockwise/right**   degrees
=============  =====================================================  ========

The sign conversions between the world frame and the fuzzy variables live in :func:`theta_obs_from_bearing`,
:func:`heading_offset_from_theta_rep` and its inverse :func:`theta_rep_for_heading`, and nowhere else.
"""

from __future__ import annotations

import functools
import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Literal, NamedTuple

import torch

from neurofuzzy.settings import ConfigError, check_fields, setting
from neurofuzzy.world.obstacles import Obstacles, segment_closest
from neurofuzzy.world.scene import Scene

#: A repulsive controller: ``(B, 2)`` inputs ``[theta_obs (deg), d_obs (units)]`` -> ``(B, 1)`` theta_rep (deg).
RepulsiveController = Callable[[torch.Tensor], torch.Tensor]


def _has_body(cfg: RobotConfig) -> bool:
    return cfg.length > 0


def _scanning(cfg: RobotConfig) -> bool:
    return cfg.perception == "scan"


def _planning(cfg: RobotConfig) -> bool:
    return cfg.attractor == "plan"


@dataclass(frozen=True)
class RobotConfig:
    """Every constant of the robot and of the navigation law; each field's unit and meaning are in its
    :func:`~neurofuzzy.settings.setting` (``train.py --help`` and the README's option table list them)."""

    speed: float = setting(1.0, "forward speed v (constant)", "units/s", exclusive_minimum=0)
    dt: float = setting(0.1, "integration step", "s", exclusive_minimum=0)
    wheelbase: float = setting(2.0, "l, distance between front and rear axles", "units", exclusive_minimum=0)
    phi_max_deg: float = setting(30.0, "steering limit: phi is clipped to +-phi_max", "deg",
                                 exclusive_minimum=0, exclusive_maximum=90)  # fmt: skip
    k_phi: float = setting(2.0, "steering gain: phi = k_phi * heading error (rad/rad)", "1", exclusive_minimum=0)
    goal_tolerance: float = setting(1.0, "the robot has arrived when this close to the target", "units",
                                    exclusive_minimum=0)  # fmt: skip
    max_steps: int = setting(3000, "a run that has not arrived after this many steps times out", "steps", minimum=1)
    sensor_range: float = setting(30.0, "the obstacle is seen when d_obs <= sensor_range ...", "units",
                                  exclusive_minimum=0)  # fmt: skip
    field_of_view_deg: float = setting(90.0, "... and abs(theta_obs) <= field_of_view_deg", "deg",
                                       exclusive_minimum=0, maximum=180)  # fmt: skip
    robot_radius: float = setting(0.0, "footprint radius around the reference point: a collision is "
                                  "d_obs < robot_radius (0: the point)", "units", minimum=0,
                                  flag="--robot-radius")  # fmt: skip
    length: float = setting(0.0, "a rectangular body of this length along the heading (0: no rectangle, the "
                            "point or disc of --robot-radius); with --robot-width", "units", minimum=0)  # fmt: skip
    width: float = setting(0.0, "the rectangle's width", "units", minimum=0, applies=_has_body,
                           applies_text="--robot-length > 0")  # fmt: skip
    rear_overhang: float = setting(0.0, "how far the rectangle reaches behind the reference point (the rear "
                                   "axle); it reaches length - rear_overhang ahead", "units", minimum=0,
                                   applies=_has_body, applies_text="--robot-length > 0")  # fmt: skip
    perception: Literal["geometry", "scan"] = setting(
        "geometry", "what the controller's inputs come from: geometry (the exact nearest surface in view) or scan "
        "(a simulated range sensor, ROS LaserScan conventions; docs/simulation.md)", flag="--perception")  # fmt: skip
    d_obs_from: Literal["reference", "body"] = setting(
        "reference", "where d_obs is measured from: reference (the reference point, the paper's) or body (the "
        "body of --robot-length/-width/-rear-overhang or --robot-radius, 0 = contact; docs/simulation.md)",
        flag="--d-obs-from")  # fmt: skip
    beyond_goal: Literal["ignore", "repel"] = setting(
        "ignore", "obstacles seen farther than the target (d_obs > the reference point's distance to it): ignore "
        "(no repulsion from what lies beyond the target, such as the wall behind a goal) or repel (the paper's "
        "law: whatever is in view repels; docs/simulation.md)", flag="--beyond-goal", legacy="repel")  # fmt: skip
    attractor: Literal["goal", "plan"] = setting(
        "goal", "what the law is attracted to: goal (the target's bearing, the paper's law) or plan (a lookahead "
        "point on the shortest path the visibility-graph planner finds round the obstacles; the fuzzy controller "
        "still repels from the nearest one in view; docs/planning.md)", flag="--attractor")  # fmt: skip
    plan_margin: float = setting(2.0, "clearance the plan keeps from every surface, on top of the disc that "
                                 "covers the body", "units", flag="--plan-margin", minimum=0, applies=_planning,
                                 applies_text="--attractor plan")  # fmt: skip
    plan_lookahead: float = setting(3.0, "how far along the path ahead of the robot its target is", "units",
                                    flag="--plan-lookahead", exclusive_minimum=0, applies=_planning,
                                    applies_text="--attractor plan")  # fmt: skip
    plan_replan_distance: float = setting(3.0, "a robot farther than this from its path is planned again from "
                                          "where it is", "units", flag="--plan-replan-distance",
                                          exclusive_minimum=0, applies=_planning,
                                          applies_text="--attractor plan")  # fmt: skip
    plan_every: int = setting(0, "also plan every running robot again every this many steps (0: only when it "
                              "strays)", "steps", flag="--plan-every", minimum=0, applies=_planning,
                              applies_text="--attractor plan")  # fmt: skip
    scan_beams: int = setting(181, "beams of the simulated scan, evenly spaced over --scan-fov-deg", "beams",
                              flag="--scan-beams", minimum=2, applies=_scanning,
                              applies_text="--perception scan")  # fmt: skip
    scan_fov_deg: float = setting(180.0, "the scan's whole angle, centred on the sensor's heading (180: +-90 deg)",
                                  "deg", flag="--scan-fov-deg", exclusive_minimum=0, maximum=360,
                                  applies=_scanning, applies_text="--perception scan")  # fmt: skip
    scan_range: float = setting(30.0, "the scan's range_max (farther: no return, inf)", "units",
                                flag="--scan-range", exclusive_minimum=0, applies=_scanning,
                                applies_text="--perception scan")  # fmt: skip
    scan_noise_std: float = setting(0.0, "Gaussian noise added to every return", "units", flag="--scan-noise-std",
                                    minimum=0, applies=_scanning, applies_text="--perception scan")  # fmt: skip
    scan_dropout: float = setting(0.0, "share of beams that return nothing (drawn per beam and step)", "1",
                                  flag="--scan-dropout", minimum=0, exclusive_maximum=1, applies=_scanning,
                                  applies_text="--perception scan")  # fmt: skip
    scan_mount_x: float = setting(0.0, "the sensor's position ahead of the reference point", "units",
                                  flag="--scan-mount-x", applies=_scanning,
                                  applies_text="--perception scan")  # fmt: skip
    scan_mount_y: float = setting(0.0, "... and to its left", "units", flag="--scan-mount-y", applies=_scanning,
                                  applies_text="--perception scan")  # fmt: skip
    scan_mount_yaw_deg: float = setting(0.0, "the sensor's heading relative to the robot's", "deg",
                                        flag="--scan-mount-yaw", applies=_scanning,
                                        applies_text="--perception scan")  # fmt: skip

    def __post_init__(self) -> None:
        check_fields(self)
        if self.length > 0 and (self.width <= 0 or self.rear_overhang >= self.length):
            problem = (
                "needs --robot-width > 0"
                if self.width <= 0
                else f"--robot-rear-overhang {self.rear_overhang:g} must be < --robot-length {self.length:g}"
            )
            raise ConfigError(type(self), "length", f"a rectangular body {problem}")  # fmt: skip
        self._check_step()

    def _check_step(self) -> None:
        """One step (``speed * dt``) must not exceed half the goal tolerance: a longer one can jump over the goal
        (and through obstacles), and the path lengths, clearances and success of such a run mean nothing."""
        step = self.speed * self.dt
        if step <= self.goal_tolerance / 2:
            return
        # Blame the setting that was changed (the command line names its option), dt when none was.
        changed = [n for n in ("speed", "dt", "goal_tolerance") if getattr(self, n) != _DEFAULTS[n]] or ["dt"]
        raise ConfigError(type(self), changed[0], f"a step of speed * dt = {step:g} units is more than half the goal "
                          f"tolerance ({self.goal_tolerance:g} units): the robot could step over the goal and "
                          "through obstacles, which makes a run meaningless; make speed or dt smaller, or "
                          "goal_tolerance larger")  # fmt: skip

    @property
    def has_body(self) -> bool:
        """True when the robot is a rectangle (``length`` > 0) rather than a point or a disc."""
        return self.length > 0

    @property
    def phi_max(self) -> float:
        """Steering limit in radians."""
        return math.radians(self.phi_max_deg)

    @property
    def min_turn_radius(self) -> float:
        """Radius of the tightest circle the robot can drive, l / tan(phi_max), units."""
        return self.wheelbase / math.tan(self.phi_max)


#: The defaults of the settings :meth:`RobotConfig._check_step` relates.
_DEFAULTS = {f.name: f.default for f in fields(RobotConfig)}

#: The default constants, shared by every module that takes a ``config``.
DEFAULT_CONFIG = RobotConfig()


def wrap_angle(angle: torch.Tensor) -> torch.Tensor:
    """Wrap radians into [-pi, pi)."""
    return torch.remainder(angle + math.pi, 2 * math.pi) - math.pi


# --- the sign conversions of docs/design.md §2: the only two places they happen -------------------------------


def theta_obs_from_bearing(bearing_ccw: torch.Tensor) -> torch.Tensor:
    """Fuzzy ``theta_obs`` (deg, negative = left) from a world bearing (rad, counter-clockwise positive)."""
    return -torch.rad2deg(bearing_ccw)


def heading_offset_from_theta_rep(theta_rep_deg: torch.Tensor) -> torch.Tensor:
    """World heading offset (rad, ccw positive) for a fuzzy ``theta_rep`` (deg, positive = clockwise)."""
    return -torch.deg2rad(theta_rep_deg)


def theta_rep_for_heading(theta_att: torch.Tensor, theta_or: torch.Tensor) -> torch.Tensor:
    """The fuzzy ``theta_rep`` (deg) that turns the attraction ``theta_att`` into the orientation ``theta_or``
    (both rad): the inverse of :func:`compose`, and of :func:`heading_offset_from_theta_rep`."""
    return -torch.rad2deg(wrap_angle(theta_or - theta_att))


# --- the law ---------------------------------------------------------------------------------------------


class Perception(NamedTuple):
    """What the robot perceives of the obstacle, each ``(R,)``."""

    theta_obs: torch.Tensor  # deg, fuzzy convention
    d_obs: torch.Tensor  # units to the obstacle surface
    seen: torch.Tensor  # bool


def _perceive_disc(
    x: torch.Tensor,
    y: torch.Tensor,
    theta: torch.Tensor,
    obstacle_x: torch.Tensor,
    obstacle_y: torch.Tensor,
    obstacle_r: torch.Tensor,
    config: RobotConfig,
) -> Perception:
    """The one-disc kernel: bearing and surface distance of the disc ``(R,)`` from pose ``(R,)``."""
    dx, dy = obstacle_x - x, obstacle_y - y
    bearing = wrap_angle(torch.atan2(dy, dx) - theta)
    theta_obs = theta_obs_from_bearing(bearing)
    d_obs = torch.hypot(dx, dy) - obstacle_r
    seen = (d_obs <= config.sensor_range) & (theta_obs.abs() <= config.field_of_view_deg)
    return Perception(theta_obs, d_obs, seen)


def _deprecated(old: str, new: str) -> None:
    warnings.warn(f"{old} is deprecated: use {new} (docs/simulation.md)", DeprecationWarning, stacklevel=3)


def deprecated_alias(kernel: Callable, old: str, new: str, doc: str) -> Callable:
    """``kernel`` under an old public name: the same call (arguments passed through), a DeprecationWarning naming
    ``old`` and its replacement ``new`` first, ``doc`` as its docstring and its name taken from ``old``
    (``"perceive(...)"``, ``"ScriptedExpert.desired_heading(...)"``)."""

    @functools.wraps(kernel)
    def alias(*args: object, **kwargs: object) -> object:
        _deprecated(old, new)
        return kernel(*args, **kwargs)

    alias.__doc__ = doc
    alias.__qualname__ = old.split("(")[0]
    alias.__name__ = alias.__qualname__.split(".")[-1]
    return alias


perceive = deprecated_alias(
    _perceive_disc,
    "perceive(x, y, theta, obstacle_x, obstacle_y, obstacle_r, config)",
    "perceive_scene(Scene(x, y, theta, goal_x, goal_y, Obstacles.disc(...)), config)",
    """Deprecated (the loose one-obstacle form): :func:`perceive_scene` of
    ``Scene(x, y, theta, x, y, Obstacles.disc(obstacle_x, obstacle_y, obstacle_r))``; all ``(R,)``.""",
)


def perceive_obstacles(
    x: torch.Tensor, y: torch.Tensor, theta: torch.Tensor, world: Obstacles, config: RobotConfig
) -> Perception:
    """Exact geometry among obstacles of any shape: every primitive's nearest surface point (a disc's lies
    towards its centre, a segment's is its closest point); a primitive is **in view** when that point is within
    ``sensor_range`` and ``field_of_view_deg``; the nearest in view is perceived, else the nearest of all with
    ``seen`` False (as :func:`perceive_scene`). Pose ``(R,)``; outputs ``(R,)``."""
    parts_d, parts_b = [], []
    if world.discs.shape[-2]:
        dx, dy = world.discs[..., 0] - x.unsqueeze(-1), world.discs[..., 1] - y.unsqueeze(-1)
        parts_d.append(torch.where(world.disc_mask, torch.hypot(dx, dy) - world.discs[..., 2], torch.inf))
        parts_b.append(torch.atan2(dy, dx))
    if world.has_segments:
        dist, qx, qy = segment_closest(world.segments, x, y)
        parts_d.append(torch.where(world.segment_mask, dist, torch.inf))
        parts_b.append(torch.atan2(qy - y.unsqueeze(-1), qx - x.unsqueeze(-1)))
    if not parts_d:  # an empty world: nothing to see, nothing near
        inf = torch.full_like(x, torch.inf)
        return Perception(torch.zeros_like(x), inf, torch.zeros_like(x, dtype=torch.bool))
    d = torch.cat(parts_d, dim=-1)  # (R, K) surface distances
    theta_obs = theta_obs_from_bearing(wrap_angle(torch.cat(parts_b, dim=-1) - theta.unsqueeze(-1)))
    in_view = (d <= config.sensor_range) & (theta_obs.abs() <= config.field_of_view_deg)
    k = torch.where(in_view, d, d + 1e6).argmin(dim=-1, keepdim=True)  # (R, 1)
    return Perception(theta_obs.gather(-1, k).squeeze(-1), d.gather(-1, k).squeeze(-1),
                      in_view.gather(-1, k).squeeze(-1))  # fmt: skip


def perceive_scene(scene: Scene, config: RobotConfig, generator: torch.Generator | None = None) -> Perception:
    """What the robot perceives among its obstacles: the **nearest obstacle surface in view**.

    Every obstacle's bearing and surface distance are computed from the pose; among those in view
    (``d_obs <= sensor_range`` and ``abs(theta_obs) <= field_of_view``) the one with the smallest ``d_obs`` is
    the controller's input. When none is in view, the nearest obstacle is reported with ``seen`` False. All
    outputs ``(R,)``. The code path follows the obstacles' shape: one disc per world and no segments
    (:attr:`~neurofuzzy.world.obstacles.Obstacles.single`) runs the paper's one-obstacle formula; discs alone
    the padded disc code; segments :func:`perceive_obstacles`. ``config.perception == "scan"`` perceives through
    the simulated range sensor instead (:func:`neurofuzzy.world.range_sensor.perceive_by_scan`, its noise drawn
    from ``generator``). ``config.d_obs_from == "body"`` measures d_obs from the robot's body instead of the
    reference point (:mod:`neurofuzzy.world.body_view`).
    """
    world = scene.obstacles
    if config.perception == "geometry" and config.d_obs_from == "body":
        from neurofuzzy.world.body_view import perceive_from_body

        return perceive_from_body(scene.x, scene.y, scene.theta, world, config)
    if config.perception == "scan":
        from neurofuzzy.world.range_sensor import perceive_by_scan

        return perceive_by_scan(world, scene.x, scene.y, scene.theta, config, generator)
    if world.has_segments:
        return perceive_obstacles(scene.x, scene.y, scene.theta, world, config)
    if world.single:
        return _perceive_disc(scene.x, scene.y, scene.theta, *world.first_disc(), config)
    obs, mask = world.discs, world.disc_mask  # (R, K, 3), (R, K)
    ox, oy, r = obs[..., 0], obs[..., 1], obs[..., 2]  # (R, K) each; contiguous when built by the simulator
    dx, dy = ox - scene.x.unsqueeze(-1), oy - scene.y.unsqueeze(-1)  # (R, K)
    dist = torch.hypot(dx, dy)
    d = torch.where(mask, dist - r, torch.inf)  # (R, K) surface distances
    # In view without an angle per obstacle: |bearing| <= fov  <=>  cos(bearing) >= cos(fov).
    ahead = dx * torch.cos(scene.theta).unsqueeze(-1) + dy * torch.sin(scene.theta).unsqueeze(-1)  # (R, K)
    cos_fov = 0.0 if config.field_of_view_deg == 90.0 else math.cos(math.radians(config.field_of_view_deg))
    in_view = (d <= config.sensor_range) & (ahead >= dist * cos_fov)
    # One argmin: the nearest in view, else (pushed back by a large offset) the nearest of all.
    k = torch.where(in_view, d, d + 1e6).argmin(dim=-1, keepdim=True)  # (R, 1)
    return _perceive_disc(
        scene.x, scene.y, scene.theta, ox.gather(-1, k).squeeze(-1), oy.gather(-1, k).squeeze(-1),
        r.gather(-1, k).squeeze(-1), config,
    )  # fmt: skip


def repelling(
    seen: torch.Tensor | bool, d_obs: torch.Tensor | float, d_goal: torch.Tensor | float, config: RobotConfig
) -> torch.Tensor | bool:
    """Where the repulsive angle applies, bool ``(R,)`` (or one Python bool for floats): an obstacle is seen and,
    with ``config.beyond_goal == "ignore"`` (the default), it is no farther (``d_obs``, units) than the target is
    from the reference point (``d_goal``, units); ``"repel"`` is the paper's law.

    Why not the paper's law by default: with it a surface just beyond the target (a room's far wall, a disc past
    the goal) repels the robot in its last metres, it misses the target's tolerance, and a car that cannot turn
    inside its turning circle then circles the target (a timeout) or drives into that wall."""
    if config.beyond_goal == "repel":
        return seen
    return seen & (d_obs <= d_goal)


def attraction_angle(x: torch.Tensor, y: torch.Tensor, goal_x: torch.Tensor, goal_y: torch.Tensor) -> torch.Tensor:
    """Angle of V_att, the unit vector from the robot to the target, rad (world)."""
    return torch.atan2(goal_y - y, goal_x - x)


def compose(theta_att: torch.Tensor, theta_rep_deg: torch.Tensor) -> torch.Tensor:
    """Commanded orientation theta_or (rad): V_att turned by theta_rep, V_or = R(-theta_rep) V_att."""
    return wrap_angle(theta_att + heading_offset_from_theta_rep(theta_rep_deg))


def steer(theta_or: torch.Tensor, theta: torch.Tensor, config: RobotConfig) -> torch.Tensor:
    """Steering angle phi (rad): k_phi times the heading error, clipped to +-phi_max."""
    return (config.k_phi * wrap_angle(theta_or - theta)).clamp(-config.phi_max, config.phi_max)


class SteeringInverse(NamedTuple):
    """The theta_rep that reproduces a commanded steering angle, each ``(R,)``."""

    theta_rep: torch.Tensor  # deg; for saturated steps only a bound is known
    saturated: torch.Tensor  # bool: abs(phi) at the steering limit


def invert_steering(
    phi: torch.Tensor, theta: torch.Tensor, theta_att: torch.Tensor, config: RobotConfig, atol: float = 1e-9
) -> SteeringInverse:
    """Invert :func:`steer` and :func:`compose`: the theta_rep (deg) for which the law commands ``phi``.

    At a saturated step (``abs(phi) >= phi_max - atol``) the law is not invertible: any heading error beyond
    phi_max / k_phi gives the same phi, so ``theta_rep`` there is only the value at the edge of saturation.
    """
    theta_rep = theta_rep_for_heading(theta_att, theta + phi / config.k_phi)
    saturated = phi.abs() >= config.phi_max - atol
    return SteeringInverse(theta_rep, saturated)


class Command(NamedTuple):
    """One step of the law for R robots, each ``(R,)``."""

    phi: torch.Tensor  # rad, steering command
    theta_obs: torch.Tensor  # deg
    d_obs: torch.Tensor  # units
    seen: torch.Tensor  # bool
    theta_rep: torch.Tensor  # deg, 0 where the obstacle is unseen
    theta_att: torch.Tensor  # rad
    theta_or: torch.Tensor  # rad


def command(
    controller: RepulsiveController,
    x: torch.Tensor,
    y: torch.Tensor,
    theta: torch.Tensor,
    goal_x: torch.Tensor,
    goal_y: torch.Tensor,
    obstacle_x: torch.Tensor,
    obstacle_y: torch.Tensor,
    obstacle_r: torch.Tensor,
    config: RobotConfig,
) -> Command:
    """Deprecated (the loose one-obstacle form): :func:`command_scene` of
    ``Scene(x, y, theta, goal_x, goal_y, Obstacles.disc(obstacle_x, obstacle_y, obstacle_r))``."""
    _deprecated(
        "command(controller, x, y, theta, goal_x, goal_y, obstacle_x, obstacle_y, obstacle_r, config)",
        "command_scene(controller, Scene(x, y, theta, goal_x, goal_y, Obstacles.disc(...)), config)",
    )
    scene = Scene(x, y, theta, goal_x, goal_y, Obstacles.disc(obstacle_x, obstacle_y, obstacle_r))
    return command_scene(controller, scene, config)


def command_scene(
    controller: RepulsiveController, scene: Scene, config: RobotConfig, generator: torch.Generator | None = None
) -> Command:
    """The whole law for a :class:`~neurofuzzy.world.scene.Scene`: perceive the nearest obstacle surface in view
    (:func:`perceive_scene`, ``generator`` for a noisy scan), ask the repulsive controller, compose with the
    attraction, steer.

    ``controller`` is any callable ``(B, 2) -> (B, 1)`` (a :class:`~neurofuzzy.TSFuzzyLayer` included); it is
    called on every robot at once and its output is ignored where nothing is seen (or, with ``config.beyond_goal
    == "ignore"``, where what is seen lies beyond the target: :func:`repelling`). The law and Table 1 are the
    paper's."""
    x, y, theta, goal_x, goal_y = scene.x, scene.y, scene.theta, scene.goal_x, scene.goal_y
    p = perceive_scene(scene, config, generator)
    inputs = torch.stack([p.theta_obs, p.d_obs], dim=-1)  # (R, 2)
    with torch.no_grad():
        raw = controller(inputs)
    raw = raw.reshape(-1).to(dtype=x.dtype, device=x.device)  # (R,)
    d_goal = torch.hypot(goal_x - x, goal_y - y)
    theta_rep = torch.where(repelling(p.seen, p.d_obs, d_goal, config), raw, 0.0)
    theta_att = attraction_angle(x, y, goal_x, goal_y)
    theta_or = compose(theta_att, theta_rep)
    phi = steer(theta_or, theta, config)
    return Command(phi, p.theta_obs, p.d_obs, p.seen, theta_rep, theta_att, theta_or)
