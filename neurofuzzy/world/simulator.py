"""Batched closed-loop simulation of the paper's car-like robot (eq. 1) among obstacles of any shape.

R robots step together as ``(R,)`` tensors, each with its own start, target and obstacles (a
:class:`~neurofuzzy.world.scenarios.Scenarios`); one robot is R = 1. Each robot has its own obstacles, held
as one :class:`~neurofuzzy.world.obstacles.Obstacles` (discs and segments padded with masks, converted once from
the scenarios' columns) in a :class:`~neurofuzzy.world.scene.Scene`. The controller sees the nearest obstacle
surface in view; ``d_obs`` in the termination table is the distance to the **nearest** surface of all (seen or
not). ``config.perception == "scan"`` perceives through the simulated
range sensor (:mod:`neurofuzzy.world.range_sensor`), ``config.length > 0`` makes the body a rectangle
(:mod:`neurofuzzy.world.body`). Collision is swept: the step's chord (or the body's sweep) is checked too, so no
wall is crossed between two steps. Device and dtype follow the scenarios.

**State** (per robot, world frame REP 103: x forward, y left, angles counter-clockwise positive)

=========  =====  ======================================================
name       unit   meaning
=========  =====  ======================================================
``x``      units  position of the reference point (the rear axle: eq. 1)
``y``      units
``theta``  rad    heading, kept wrapped into [-pi, pi)
=========  =====  ======================================================

**Action**: the steering angle ``phi`` (rad, positive = turn left), clipped to ``+-config.phi_max``.
It comes either from the navigation law (docs/design.md §3, :func:`neurofuzzy.world.navigation.command_scene`)
around a repulsive ``controller`` ``(B, 2) -> (B, 1)``, or from a ``steering`` policy ``RobotState -> phi (R,)``.

**The controller interface** (stable; closed-loop tuners drive populations through it): ``controller`` is
called once per step with one ``(R, 2)`` tensor ``[theta_obs (deg), d_obs (units)]`` for every robot (ended
ones and robots that see nothing included), in the scenarios' dtype and on their device, under
``torch.no_grad()``; it returns ``(R, 1)`` or ``(R,)`` theta_rep in degrees, which is ignored where nothing is
seen. Row r of the input always belongs to scenario r, so a population of P controllers can be run as one
callable over a suite of P * n scenarios.

**Dynamics** (eq. 1, integrated exactly over ``dt`` for the constant ``phi`` of the step)

==============================================================  ================================
update                                                          note
==============================================================  ================================
``omega = v tan(phi) / l``                                      rad/s; v = ``config.speed``,
                                                                l = ``config.wheelbase``
``theta' = theta + omega dt``                                   then wrapped into [-pi, pi)
``x' = x + v dt cos(theta + omega dt / 2) sinc(omega dt / 2)``  the chord of the arc of radius
``y' = y + v dt sin(theta + omega dt / 2) sinc(omega dt / 2)``  l / tan(phi); sinc(u) = sin(u)/u,
                                                                so phi = 0 is the straight line
==============================================================  ================================

Every step moves a running robot by exactly ``v dt`` along its path (``path_length`` adds ``v dt``).

**Step order** (one call of :meth:`BatchRobots.step`, row t of a recorded trajectory):

1. at pose t the policy commands ``phi_t`` (clipped to ``+-phi_max``);
2. every running robot integrates ``phi_t`` over ``dt`` to pose t+1 (ended robots do not move);
3. at pose t+1: **collision** if ``d_obs < config.robot_radius`` (the reference point, or a disc footprint of
   that radius, is inside the obstacle), else **goal** if the distance to the target is
   ``<= config.goal_tolerance``, else **timeout** if the robot has now taken ``config.max_steps`` steps.

Before the first step the start pose is checked the same way (a start already within the goal tolerance ends
as GOAL with 0 steps). The loop stops when every robot has ended.

**Termination**

===============  =====================================================================
outcome          condition (checked after moving, in this order)
===============  =====================================================================
``COLLISION``    d_obs < ``robot_radius`` (d_obs: distance to the obstacle surface)
``GOAL``         distance to the target <= ``goal_tolerance``
``TIMEOUT``      ``max_steps`` steps taken
===============  =====================================================================

The motion is eq. 1 integrated exactly over ``dt`` (:func:`neurofuzzy.world.kinematics.integrate`, one
definition for these tensors and for the one-robot environment's floats).

There is no drawing here; see :mod:`neurofuzzy.views.workspace_plots`.
"""

from __future__ import annotations

import ctypes
import math
import sys
from collections.abc import Callable
from enum import IntEnum
from typing import NamedTuple

import torch

from neurofuzzy.world.body import body_clearance, swept_body_hits
from neurofuzzy.world.kinematics import integrate
from neurofuzzy.world.navigation import (
    DEFAULT_CONFIG,
    RepulsiveController,
    RobotConfig,
    command_scene,
    perceive_scene,
    wrap_angle,
)
from neurofuzzy.world.obstacles import chord_hits
from neurofuzzy.world.obstacles import clearance as obstacle_clearance
from neurofuzzy.world.scenarios import Scenarios
from neurofuzzy.world.scene import Scene


class Outcome(IntEnum):
    """How a robot's run ended (stored as int8 in the result tensors)."""

    RUNNING = 0
    GOAL = 1
    COLLISION = 2
    TIMEOUT = 3


#: What a steering policy sees: the pose and the scenario, a :class:`~neurofuzzy.world.scene.Scene` of ``(R,)``
#: tensors (units, rad, world frame) with every obstacle in one :class:`~neurofuzzy.world.obstacles.Obstacles`.
RobotState = Scene


#: A steering policy: ``RobotState`` -> phi ``(R,)`` in rad (the simulator clips it to +-phi_max).
SteeringPolicy = Callable[[RobotState], torch.Tensor]


class Trajectory(NamedTuple):
    """A recorded run, every field ``(T+1, R)`` (``t`` is ``(T+1,)``).

    Row t is the pose *before* step t and what the law saw and commanded there; row t+1 is the pose after
    integrating ``phi[t]`` over ``dt`` — exactly a drive file's rows (docs/design.md §4). ``active[t]`` is True
    when the robot was still running at row t, i.e. ``phi[t]`` was applied; a robot that ended after k steps
    has ``active`` rows 0..k-1 and its final pose in row k (and, frozen, in every later row). On inactive rows
    ``phi`` etc. are what the policy would command at the frozen pose (not applied). T is the number of steps
    the longest run took.

    ===============  =====  =========================================================
    field            unit   meaning
    ===============  =====  =========================================================
    ``t``            s      time of the row, t * dt
    ``x, y, theta``  units  pose of the reference point (theta in rad, wrapped)
    ``phi``          rad    steering commanded at this pose (clipped)
    ``theta_obs``    deg    bearing of the perceived obstacle (nearest surface in view),
                            fuzzy convention (negative = left)
    ``d_obs``        units  distance to the perceived obstacle's surface
    ``theta_rep``    deg    repulsive angle (0 where unseen; NaN for a steering policy)
    ``seen``         bool   obstacle within sensor range and field of view
    ``active``       bool   the robot was running at this row
    ``outcome``      --     int8 :class:`Outcome` at this pose: RUNNING until the row of the final
                            pose, then how the run ended
    ``target_x, _y`` units  the law's target where it is not the goal (``--attractor plan``: the
                            lookahead point on the plan), else None
    ===============  =====  =========================================================
    """

    t: torch.Tensor
    x: torch.Tensor
    y: torch.Tensor
    theta: torch.Tensor
    phi: torch.Tensor
    theta_obs: torch.Tensor
    d_obs: torch.Tensor
    theta_rep: torch.Tensor
    seen: torch.Tensor
    active: torch.Tensor
    outcome: torch.Tensor
    target_x: torch.Tensor | None = None
    target_y: torch.Tensor | None = None


class SimulationResult(NamedTuple):
    """Per-robot summary of a run, each ``(R,)``.

    ====================  ======  ===================================================================
    field                 unit    meaning
    ====================  ======  ===================================================================
    ``outcome``           --      :class:`Outcome` as int8
    ``steps``             steps   steps taken (time = steps * dt)
    ``path_length``       units   distance driven, steps * v * dt
    ``min_clearance``     units   smallest distance to the nearest obstacle surface minus robot_radius over
                                  every pose of the run (start included); negative after a collision
    ``steering_effort``   deg     mean abs(phi) over the steps taken (0 for a run of 0 steps)
    ``trajectory``        --      a :class:`Trajectory` when ``record=True``, else None
    ====================  ======  ===================================================================
    """

    outcome: torch.Tensor
    steps: torch.Tensor
    path_length: torch.Tensor
    min_clearance: torch.Tensor
    steering_effort: torch.Tensor
    trajectory: Trajectory | None = None


class BatchRobots:
    """R robots of one :class:`Scenarios`: :meth:`reset`, then :meth:`step` with each phi.

    Attributes (all ``(R,)``): ``x, y, theta``, ``outcome`` (int8 :class:`Outcome`), ``steps``,
    ``min_clearance``, ``abs_phi_sum`` (rad, sum over steps taken), ``active`` (bool).
    """

    def __init__(self, config: RobotConfig = DEFAULT_CONFIG) -> None:
        self.config = config

    def reset(self, scenarios: Scenarios) -> RobotState:
        """Put every robot at its start and check the start pose; returns the state."""
        s = scenarios
        self._adopt(s)
        self.generator = torch.Generator(device=s.start_x.device).manual_seed(SCAN_SEED)
        self.x, self.y, self.theta = s.start_x.clone(), s.start_y.clone(), wrap_angle(s.start_theta.clone())
        self.outcome = torch.zeros(len(s), dtype=torch.int8, device=s.start_x.device)
        self.steps = torch.zeros(len(s), dtype=torch.long, device=s.start_x.device)
        self.abs_phi_sum = torch.zeros_like(self.x)
        self.min_clearance = torch.full_like(self.x, math.inf)
        self._clearance = torch.full_like(self.x, math.inf)
        self._calls = 0  # step() calls since the reset: no robot has taken more steps
        self._check(torch.ones_like(self.outcome, dtype=torch.bool))
        return self.state()

    def subset(self, keep: torch.Tensor) -> BatchRobots:
        """The robots at ``keep`` (index ``(R',)``) as a batch of their own, in the state they are in (no reset:
        their poses, counts and clearances go on from here). Not for the simulated scan, whose noise draws
        depend on the batch."""
        other = BatchRobots(self.config)
        other._adopt(self.scenarios.select(keep))
        other.generator, other._calls = self.generator, self._calls
        for name in ("x", "y", "theta", "outcome", "steps", "abs_phi_sum", "min_clearance", "_clearance"):
            setattr(other, name, getattr(self, name)[keep])
        return other

    def _adopt(self, s: Scenarios) -> None:
        """Take the scenarios' targets and obstacles (the per-robot constants of a batch): the file's columns
        become one :class:`~neurofuzzy.world.obstacles.Obstacles`, its discs stored column by column: the per-step
        arithmetic reads each of x, y, r as a contiguous ``(R, K)`` tensor (strided reads of ``(R, K, 3)`` made
        the cluttered steps ~25 % slower)."""
        self.scenarios = s
        self.obstacles = s.obstacles().columnar()
        # one disc each: its (R,) columns once, for the clearance at every step (obstacles.clearance's formula)
        self._disc = self.obstacles.first_disc() if self.obstacles.single else None

    def state(self) -> RobotState:
        s = self.scenarios
        return Scene(self.x, self.y, self.theta, s.goal_x, s.goal_y, self.obstacles)

    @property
    def active(self) -> torch.Tensor:
        return self.outcome == Outcome.RUNNING

    def _check(self, moved: torch.Tensor, before: tuple[torch.Tensor, torch.Tensor] | None = None) -> None:
        """Termination at the current pose for the robots in ``moved``: collision (at the pose, or on the way
        from ``before``, the previous position), then goal, then timeout."""
        s, c = self.scenarios, self.config
        if c.has_body:
            clearance = body_clearance(self.obstacles, self.x, self.y, self.theta, c)
        elif self._disc is not None:
            ox, oy, r = self._disc
            clearance = torch.hypot(ox - self.x, oy - self.y) - r
        else:
            clearance = obstacle_clearance(self.obstacles, self.x, self.y)
        if c.robot_radius:  # (x - 0.0 is x, bit for bit: the point robot skips the op)
            clearance = clearance - c.robot_radius
        # An ended robot stands where it ended, and its clearance there was taken when it last moved (at the same
        # row of the same batch: compaction drops ended robots), so the minimum and the last clearance need no
        # mask: for it they come out as they were.
        self.min_clearance = torch.minimum(self.min_clearance, clearance)
        at_goal = torch.hypot(s.goal_x - self.x, s.goal_y - self.y) <= c.goal_tolerance
        collided = clearance < 0
        if before is not None and c.has_body:
            collided = collided | swept_body_hits(self.obstacles, before, self.x, self.y, self.theta, c)
        elif before is not None:
            # A chord that meets an obstacle passes within half its length of one of its ends, so only robots
            # that close (at either end) need the swept test; on most steps none is.
            near = moved & (torch.minimum(self._clearance, clearance) <= 0.5 * c.speed * c.dt)
            if bool(near.any()):
                hit = chord_hits(self.obstacles, *before, self.x, self.y, c.robot_radius)
                collided = collided | (near & hit)
        self._clearance = clearance
        codes = _outcome_codes(self.x.device)
        later = codes[Outcome.RUNNING]
        if self._calls >= c.max_steps:  # no robot has taken more steps than step() was called
            later = torch.where(self.steps >= c.max_steps, codes[Outcome.TIMEOUT], later)
        new = torch.where(collided, codes[Outcome.COLLISION], torch.where(at_goal, codes[Outcome.GOAL], later))
        self.outcome = torch.where(moved, new, self.outcome)

    def step(self, phi: torch.Tensor) -> RobotState:
        """Clip ``phi`` (rad, ``(R,)``), move the running robots over ``dt``, then check termination."""
        c = self.config
        moving = self.active
        phi = phi.to(self.x.dtype).clamp(-c.phi_max, c.phi_max)
        nx, ny, nt = integrate(self.x, self.y, self.theta, phi, c)
        self._calls += 1
        before = (self.x, self.y)
        self.x = torch.where(moving, nx, self.x)
        self.y = torch.where(moving, ny, self.y)
        self.theta = torch.where(moving, nt, self.theta)
        self.steps = self.steps + moving
        self.abs_phi_sum = self.abs_phi_sum + torch.where(moving, phi.abs(), 0.0)
        self._check(moving, before)
        return self.state()

    def result(self, trajectory: Trajectory | None = None) -> SimulationResult:
        c = self.config
        steps_f = self.steps.to(self.x.dtype)
        effort = torch.rad2deg(self.abs_phi_sum / steps_f.clamp_min(1.0))
        return SimulationResult(
            self.outcome, self.steps, steps_f * (c.speed * c.dt), self.min_clearance, effort, trajectory
        )


_CODES: dict[torch.device, tuple[torch.Tensor, ...]] = {}


def _outcome_codes(device: torch.device) -> tuple[torch.Tensor, ...]:
    """Every :class:`Outcome` as an int8 scalar tensor on ``device`` (indexed by the outcome): ``torch.where``
    with them gives int8 directly, without a conversion per step."""
    if device not in _CODES:
        _CODES[device] = tuple(torch.tensor(int(o), dtype=torch.int8, device=device) for o in Outcome)
    return _CODES[device]


#: Seed of the simulated scan's noise and dropouts (each :meth:`BatchRobots.reset` restarts the draws).
SCAN_SEED = 0

#: CPU intra-op threads :func:`simulate` uses unless told otherwise.
DEFAULT_THREADS = 1

#: How many steps run between checks whether every robot has ended (a host sync).
CHECK_EVERY = 32

#: At a check, when at most this share of the batch is still running (and no trajectory is recorded), the
#: ended robots are dropped from it: every operation of a step works on one robot's row alone, so the running
#: ones go on as before, and a long last run no longer drags the whole batch along.
COMPACT_SHARE = 0.5


def simulate(
    scenarios: Scenarios,
    controller: RepulsiveController | None = None,
    *,
    steering: SteeringPolicy | None = None,
    config: RobotConfig = DEFAULT_CONFIG,
    record: bool = False,
    threads: int | None = None,
) -> SimulationResult:
    """Drive every scenario to its end (goal, collision or timeout) and summarise each run.

    Args:
        scenarios: R scenarios; the simulation runs on their device and in their dtype.
        controller: a repulsive controller ``(B, 2) -> (B, 1)`` (e.g. a ``TSFuzzyLayer``), driven through the
            navigation law :func:`neurofuzzy.world.navigation.command_scene`.
        steering: instead of ``controller``, a policy ``RobotState -> phi (R,)`` in rad.
        config: the robot and the law's constants.
        record: also return the :class:`Trajectory`.
        threads: CPU intra-op threads for the loop (torch's setting is restored afterwards). Default
            :data:`DEFAULT_THREADS` (1): the per-step tensors are small, and waking a thread pool at every
            operation costs more than it gains (measured ~10x slower at R = 10,000 with 2 threads on a busy
            2-core machine, see docs/simulation.md). ``0`` keeps torch's current setting.

    Exactly one of ``controller`` and ``steering`` must be given. Policies are called on all R robots every
    step (ended robots included; their commands are not applied).
    """
    if (controller is None) == (steering is None):
        raise ValueError("give exactly one of controller or steering")
    if threads is None:
        threads = DEFAULT_THREADS
    if scenarios.start_x.device.type == "cpu":
        _keep_freed_memory()
    if scenarios.start_x.device.type != "cpu" or threads in (0, torch.get_num_threads()):
        return _simulate(scenarios, controller, steering, config, record)
    previous = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        return _simulate(scenarios, controller, steering, config, record)
    finally:
        torch.set_num_threads(previous)


#: glibc's malloc settings (bytes) :func:`simulate` makes once per process on Linux: blocks up to 32 MiB come from
#: the heap rather than from fresh mmap pages, and up to 256 MiB of freed heap stay with the process.
MALLOC_MMAP_THRESHOLD = 32 << 20
MALLOC_TRIM_THRESHOLD = 256 << 20
_malloc_tuned = False


def _keep_freed_memory() -> None:
    """Let glibc keep and reuse the memory of the loop's temporaries (Linux only, once per process).

    Every step of the loop allocates and frees the same few dozen tensors. With glibc's adaptive defaults a
    temporary above 128 KiB (a (21, B) controller term from B = 780 float64 robots on, an (R, K) one at R = 10,000)
    is mapped fresh or the heap top is trimmed and regrown, so the kernels spend their time faulting in zeroed
    pages (docs/simulation.md). Fixed thresholds make glibc reuse the freed blocks. Results do not change (only
    where the memory comes from)."""
    global _malloc_tuned
    if _malloc_tuned or not sys.platform.startswith("linux"):
        return
    _malloc_tuned = True
    try:
        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt(-3, MALLOC_MMAP_THRESHOLD)  # M_MMAP_THRESHOLD
        libc.mallopt(-1, MALLOC_TRIM_THRESHOLD)  # M_TRIM_THRESHOLD
    except (OSError, AttributeError):  # not glibc (musl, ...): its allocator as it is
        pass


def _simulate(
    scenarios: Scenarios,
    controller: RepulsiveController | None,
    steering: SteeringPolicy | None,
    config: RobotConfig,
    record: bool,
) -> SimulationResult:
    """The loop of :func:`simulate` (the only copy of it)."""
    robots = BatchRobots(config)
    state = robots.reset(scenarios)
    rows: list[tuple[torch.Tensor, ...]] = []
    # Dropping ended robots (module note at COMPACT_SHARE): not while recording (every row is kept), not for the
    # scan (its noise draws depend on the batch), not for shapes (their world is rebuilt per batch), and only
    # for a controller (a steering policy may plan across robots).
    compacting = not record and controller is not None and config.perception != "scan" and not scenarios.needs_world
    attractor = None  # --attractor plan: the target is a lookahead point on each robot's path (state: no compaction)
    if controller is not None and config.attractor == "plan":
        from neurofuzzy.world.attractor import PlanAttractor

        attractor, compacting = PlanAttractor(scenarios, config), False
    rows_of: torch.Tensor | None = None  # original row of each robot of the current batch (None: all, in order)
    final = robots  # the full batch, whose fields collect the ended robots' summaries
    if compacting:
        controller = _FullRows(controller, len(scenarios))

    def policy(st: RobotState) -> tuple[torch.Tensor, ...]:
        if controller is not None:
            if attractor is not None:  # the law steers to the carrot; termination still looks at the goal
                tx, ty = attractor.target(st.x, st.y, robots.active)
                st = st._replace(goal_x=tx, goal_y=ty)
            cmd = command_scene(controller, st, config, robots.generator)
            head = (cmd.phi, cmd.theta_obs, cmd.d_obs, cmd.theta_rep, cmd.seen)
            return head + (tx, ty) if attractor is not None and record else head
        phi = torch.as_tensor(steering(st), dtype=st.x.dtype, device=st.x.device).reshape(st.x.shape)
        phi = phi.clamp(-config.phi_max, config.phi_max)
        if not record:
            return (phi,)
        p = perceive_scene(st, config, robots.generator)
        return phi, p.theta_obs, p.d_obs, torch.full_like(phi, math.nan), p.seen

    n = 0
    while n < config.max_steps:
        if n % CHECK_EVERY == 0:
            running = robots.active
            n_running = int(running.sum())
            if n_running == 0:
                break
            if compacting and n_running <= COMPACT_SHARE * len(running):
                rows_of = _store_ended(final, robots, rows_of)
                keep = torch.nonzero(running).flatten()
                robots, rows_of = robots.subset(keep), rows_of[keep]
                controller.rows = rows_of
                state = robots.state()
        out = policy(state)
        if record:
            rows.append((state.x, state.y, state.theta, *out[:5], robots.active, robots.outcome, *out[5:]))
        state = robots.step(out[0])
        n += 1

    trajectory = None
    if record:
        out = policy(state)
        rows.append((state.x, state.y, state.theta, *out[:5], robots.active, robots.outcome, *out[5:]))
        last = int(robots.steps.max()) if len(scenarios) else 0
        cols = [torch.stack(col)[: last + 1] for col in zip(*rows, strict=True)]  # each (T+1, R)
        t = torch.arange(last + 1, dtype=scenarios.start_x.dtype, device=scenarios.start_x.device) * config.dt
        trajectory = Trajectory(t, *cols)
    if rows_of is not None:
        _store_ended(final, robots, rows_of)
        robots = final
    return robots.result(trajectory)


def _store_ended(final: BatchRobots, robots: BatchRobots, rows_of: torch.Tensor | None) -> torch.Tensor:
    """Write the summaries of ``robots`` (a compacted batch whose robot i is row ``rows_of[i]`` of ``final``)
    into ``final``; returns ``rows_of`` (every row, for the full batch itself)."""
    if rows_of is None:
        return torch.arange(len(final.x), device=final.x.device)
    for name in ("outcome", "steps", "abs_phi_sum", "min_clearance"):
        getattr(final, name)[rows_of] = getattr(robots, name)
    return rows_of


class _FullRows:
    """A controller called with the rows of a compacted batch, seen by the controller as its full batch: row r of
    its input is still robot r (a population routes rows to candidates by position); the ended robots' rows
    hold their last inputs, and their outputs are not used."""

    def __init__(self, controller: RepulsiveController, n: int) -> None:
        self.controller, self.n = controller, n
        self.rows: torch.Tensor | None = None
        self.inputs: torch.Tensor | None = None

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        if self.rows is None:
            return self.controller(x)
        if self.inputs is None or self.inputs.dtype != x.dtype:
            self.inputs = torch.zeros(self.n, x.shape[1], dtype=x.dtype, device=x.device)
        self.inputs[self.rows] = x
        out = self.controller(self.inputs)
        return out.reshape(self.n, -1)[self.rows]
