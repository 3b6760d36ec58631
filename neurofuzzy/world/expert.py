"""A scripted expert: drives like a careful operator, and says what it would command in any state.

The expert plans, from wherever the robot is, the shortest path to the target around the obstacle inflated by
a clearance ``margin`` (:func:`neurofuzzy.world.geometry.tangent_arc_tangent` on ``obstacle_r + robot_radius +
margin``), and holds a **desired heading** ``theta_des`` along it:

=====================================  =====================================================================
where the robot is                     theta_des (rad, world frame)
=====================================  =====================================================================
the straight line to the target        the direction of the target, theta_att (so theta_rep = 0)
clears the inflated disc
outside the inflated disc, blocked     towards the tangent point of the inflated circle on the shorter side:
                                       ``bearing(C) - turn * asin(rho / d)`` (d: distance to the centre C,
                                       rho: inflated radius, turn = +1 counter-clockwise around C, -1 cw)
inside the inflated disc (recovery)    the circle's tangent turned outwards by
                                       ``beta = min(recovery_gain * (rho - d), pi/2)``:
                                       ``bearing_from_C + turn * (pi/2 - beta)``
=====================================  =====================================================================

All three agree where they meet, so theta_des is continuous in the position, except on the line from the
target through the obstacle centre, where the shorter way round switches sides; exactly on it (a tie) the
expert keeps to the side its heading points to. The expert steers with the
robot's own law, ``phi = navigation.steer(theta_des, theta, config)`` — the same proportional steering and
limit as the fuzzy controller — so its intent is exactly a repulsive angle even where phi saturates:
``theta_rep = degrees(wrap(theta_att - theta_des))`` (the inverse of :func:`neurofuzzy.world.navigation.compose`).
Tracking the plan with the robot's own kinematics (eq. 1, steering limit) is what the simulator does.

**Several obstacles.** The expert plans on the tangent graph of every disc inflated by the margin
(:class:`neurofuzzy.world.tangent_graph.TangentGraph`, each radius capped so that it never covers the target):
where the straight line to the target is free, theta_des = theta_att; else theta_des is the direction of the
first tangent segment of the shortest path (with one disc, the tangent point of the table above). Inside an
inflated disc (the deepest one when several) it recovers as in the table, turning round that disc the way that
is shorter to the target along the graph. A one-obstacle scene runs exactly the code of the table.

Command line (records one drive file per scenario that it completes; see docs/demonstrations.md)::

    python -m neurofuzzy.world.expert --scenarios data/scenarios/train.csv --out data/demos --count 40 --seed 0
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple, NoReturn

import torch

from neurofuzzy.safe_paths import confined_path, output_folder_problem, same_file, unique_file_names
from neurofuzzy.world.drives import DriveFileError, write_drive
from neurofuzzy.world.geometry import tangent_arc_tangent
from neurofuzzy.world.navigation import (
    DEFAULT_CONFIG,
    RobotConfig,
    _deprecated,
    attraction_angle,
    compose,
    deprecated_alias,
    steer,
    theta_rep_for_heading,
    wrap_angle,
)
from neurofuzzy.world.scenarios import ScenarioFileError, Scenarios, load_scenarios, obstacle_columns
from neurofuzzy.world.scene import Scene
from neurofuzzy.world.simulator import Outcome, RobotState, SimulationResult, Trajectory, simulate
from neurofuzzy.world.tangent_graph import TangentGraph

#: Default clearance margin (units) the expert keeps from the obstacle surface.
DEFAULT_MARGIN = 2.0
#: Robot, centre and target count as in line (both ways round equally short) below this sine of their angle.
TIE_TOLERANCE = 1e-6
#: Rounding of the shipped drive files: positions to 1e-4 units, angles to 1e-6 rad (phi to 1e-6 rad moves a
#: label by at most 1.5e-5 deg; the loader treats |phi| within 1e-6 rad of the limit as saturated).
DRIVE_DECIMALS = {
    "t": 6,
    "x": 4,
    "y": 4,
    "theta": 6,
    "phi": 6,
    "v": 6,
    "goal_x": 4,
    "goal_y": 4,
    "obstacle_x": 4,
    "obstacle_y": 4,
    "obstacle_r": 4,
    "theta_des": 6,
    **{c: 4 for k in range(2, 33) for c in obstacle_columns(k)},
}
#: Default recovery gain (rad per unit of depth inside the inflated disc).
DEFAULT_RECOVERY_GAIN = 0.5


@dataclass(frozen=True)
class ScriptedExpert:
    """The scripted expert; every method is batched over ``(R,)`` tensors (device and dtype follow them).

    Args:
        config: the robot (steering gain and limit, footprint radius).
        margin: clearance (units) kept from the obstacle surface (on top of ``config.robot_radius``).
        recovery_gain: rad per unit of depth by which the heading turns outwards inside the inflated disc.
    """

    config: RobotConfig = DEFAULT_CONFIG
    margin: float = DEFAULT_MARGIN
    recovery_gain: float = DEFAULT_RECOVERY_GAIN

    def _one_disc_heading(
        self,
        x: torch.Tensor,
        y: torch.Tensor,
        goal_x: torch.Tensor,
        goal_y: torch.Tensor,
        obstacle_x: torch.Tensor,
        obstacle_y: torch.Tensor,
        obstacle_r: torch.Tensor,
        heading: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """The one-disc kernel, theta_des ``(R,)``, rad: the heading the expert wants at position ``(x, y)`` (see
        the module table).

        All arguments broadcast (e.g. a ``(T, R)`` trajectory against ``(R,)`` scenarios). theta_des depends on
        the position only, except at a tie — robot, obstacle centre and target in line (sin of the angle at
        the centre below :data:`TIE_TOLERANCE`), where both ways round are equally short: there it keeps to
        the side the robot's ``heading`` (rad) points to (when given; else counter-clockwise).
        """
        rho = obstacle_r + self.config.robot_radius + self.margin  # (R,) inflated radius
        pos = torch.stack([x, y], dim=-1)  # (R, 2)
        goal = torch.stack([goal_x, goal_y], dim=-1)  # (R, 2)
        centre = torch.stack([obstacle_x, obstacle_y], dim=-1)  # (R, 2)
        d = torch.hypot(x - obstacle_x, y - obstacle_y)  # (R,) robot to centre
        d_goal = torch.hypot(goal_x - obstacle_x, goal_y - obstacle_y)
        # The planner refuses points inside the disc: plan with a radius that just excludes robot and goal.
        shrink = 1.0 - 1e-6
        rho_plan = torch.minimum(rho, torch.minimum(d, d_goal) * shrink)
        plan = tangent_arc_tangent(pos, goal, centre, rho_plan)
        theta_att = attraction_angle(x, y, goal_x, goal_y)
        turn = torch.where(plan.turn == 0, torch.ones_like(plan.turn), plan.turn)
        if heading is not None:
            # A tie (robot, centre and target in line, both ways equally short): keep going round the side
            # the robot is heading for, i.e. counter-clockwise when the centre is left of the heading.
            cs_x, cs_y, cg_x, cg_y = x - obstacle_x, y - obstacle_y, goal_x - obstacle_x, goal_y - obstacle_y
            cross = cs_x * cg_y - cs_y * cg_x
            tie = cross.abs() <= TIE_TOLERANCE * d * d_goal
            left = torch.cos(heading) * (obstacle_y - y) - torch.sin(heading) * (obstacle_x - x) >= 0
            turn = torch.where(tie, torch.where(left, 1.0, -1.0).to(turn.dtype), turn)
        to_centre = torch.atan2(obstacle_y - y, obstacle_x - x)  # bearing of C from the robot
        outside = d > rho
        alpha = torch.asin((rho / d.clamp_min(torch.finfo(d.dtype).tiny)).clamp(max=1.0))
        towards_tangent = to_centre - turn * alpha
        beta = (self.recovery_gain * (rho - d)).clamp(0.0, math.pi / 2)
        recovery = (to_centre + math.pi) + turn * (math.pi / 2 - beta)
        around = torch.where(outside, towards_tangent, recovery)
        return wrap_angle(torch.where(plan.blocked, around, theta_att))

    desired_heading = deprecated_alias(
        _one_disc_heading,
        "ScriptedExpert.desired_heading(x, y, goal_x, goal_y, obstacle_x, obstacle_y, obstacle_r)",
        "ScriptedExpert.scene_heading(Scene(x, y, theta, goal_x, goal_y, Obstacles.disc(...)))",
        """Deprecated (the loose one-obstacle form): :meth:`scene_heading` of a one-disc
        :class:`~neurofuzzy.world.scene.Scene`. theta_des ``(R,)``, rad; all arguments broadcast.""",
    )

    def plan_graph(self, goal_x: torch.Tensor, goal_y: torch.Tensor, obstacles: torch.Tensor,
                   mask: torch.Tensor) -> TangentGraph:  # fmt: skip
        """The tangent graph the expert plans on for R scenes: goal ``(R,)``, obstacles ``(R, K, 3)``, mask
        ``(R, K)``, every disc inflated by ``robot_radius + margin`` but never over the target."""
        goal = torch.stack([goal_x, goal_y], dim=-1)  # (R, 2)
        centres = obstacles[..., :2]
        d_goal = torch.linalg.vector_norm(goal[:, None] - centres, dim=-1)  # (R, K)
        rho = torch.minimum(obstacles[..., 2] + self.config.robot_radius + self.margin, d_goal * (1.0 - 1e-6))
        return TangentGraph(goal, torch.cat([centres, rho[..., None]], dim=-1), mask)

    def scene_heading(
        self, scene: Scene, graph: TangentGraph | None = None, rows: torch.Tensor | None = None
    ) -> torch.Tensor:
        """theta_des ``(S,)``, rad, for a :class:`~neurofuzzy.world.scene.Scene` with any number of obstacles.

        ``graph`` (from :meth:`plan_graph` for R scenes) and ``rows`` ``(S,)`` (which of them each pose is in)
        let many poses share one plan; by default the graph is built for the scene's discs. A one-disc scene
        (:attr:`~neurofuzzy.world.obstacles.Obstacles.single`) without ``graph`` runs the table's formula.
        """
        if graph is None and scene.obstacles.single:
            return self._one_disc_heading(scene.x, scene.y, scene.goal_x, scene.goal_y, *scene.obstacles.first_disc(),
                                          scene.theta)  # fmt: skip
        if graph is None:
            graph = self.plan_graph(scene.goal_x, scene.goal_y, scene.obstacles.discs, scene.obstacles.disc_mask)
        rows_ = torch.arange(scene.x.shape[0], device=scene.x.device) if rows is None else rows
        pos = torch.stack([scene.x, scene.y], dim=-1)  # (S, 2)
        centres, rho, mask = graph.centres[rows_], graph.radii[rows_], graph.mask[rows_]  # (S, K, ...)
        d = torch.linalg.vector_norm(pos[:, None] - centres, dim=-1)  # (S, K)
        depth = torch.where(mask, rho - d, torch.full_like(d, -torch.inf))
        deepest = depth.argmax(dim=-1)  # (S,)
        inside = depth.gather(-1, deepest[:, None]).squeeze(-1) > 0
        plan = graph.plan(pos, rows_)
        theta_att = attraction_angle(scene.x, scene.y, scene.goal_x, scene.goal_y)
        ahead = torch.where(plan.direct | torch.isinf(plan.length), theta_att, plan.direction)
        # Recovery inside the deepest inflated disc: the circle's tangent turned outwards.
        c = centres.gather(1, deepest[:, None, None].expand(-1, 1, 2)).squeeze(1)  # (S, 2)
        from_centre = torch.atan2(scene.y - c[:, 1], scene.x - c[:, 0])
        cost = graph.around(deepest, from_centre, rows_)  # (S, 2): ccw, cw
        turn = torch.where(cost[:, 0] <= cost[:, 1], 1.0, -1.0).to(scene.x.dtype)
        depth_k = depth.gather(-1, deepest[:, None]).squeeze(-1)
        beta = (self.recovery_gain * depth_k).clamp(0.0, math.pi / 2)
        recovery = from_centre + turn * (math.pi / 2 - beta)
        return wrap_angle(torch.where(inside, recovery, ahead))

    def scene_label(
        self, scene: Scene, graph: TangentGraph | None = None, rows: torch.Tensor | None = None
    ) -> torch.Tensor:
        """The expert's theta_rep ``(S,)`` (deg, positive = clockwise) in any state of a scene with any number of
        obstacles: ``degrees(wrap(theta_att - theta_des))`` with :meth:`scene_heading`."""
        theta_des = self.scene_heading(scene, graph, rows)
        return theta_rep_for_heading(attraction_angle(scene.x, scene.y, scene.goal_x, scene.goal_y), theta_des)

    def heading_for(self, state: RobotState) -> torch.Tensor:
        """theta_des ``(R,)`` for a simulator :class:`~neurofuzzy.world.simulator.RobotState` (any number of
        obstacles; the plan of a cluttered suite is built once and reused while the obstacles are the same).
        Robots among walls or polygons follow the visibility-graph plan round the body's covering disc
        (:func:`neurofuzzy.world.shape_adapter.scripted_heading`); the others the disc code below."""
        if state.obstacles.has_segments:
            from neurofuzzy.world.shape_adapter import scripted_heading

            rows, shaped = scripted_heading(self.config, self.margin, self.recovery_gain, state)
            if rows.numel() == state.x.shape[0]:
                return shaped
            return self._disc_heading(state).index_put((rows,), shaped)
        return self._disc_heading(state)

    def _disc_heading(self, state: RobotState) -> torch.Tensor:
        if not state.obstacles.single:
            return self.scene_heading(state, self._cached_graph(state))
        return self._one_disc_heading(state.x, state.y, state.goal_x, state.goal_y, *state.obstacles.first_disc(),
                                      state.theta)  # fmt: skip

    def _cached_graph(self, state: RobotState) -> TangentGraph:
        obs, mask = state.obstacles.discs, state.obstacles.disc_mask
        # Same tensors (addresses) with the same contents (sums: an in-place edit is noticed) -> same plan.
        key = (obs.data_ptr(), state.goal_x.data_ptr(), tuple(obs.shape), obs.dtype, self,
               float(obs.sum()), float(state.goal_x.sum()), float(state.goal_y.sum()))  # fmt: skip
        hit = _GRAPHS.get("last")
        if hit is None or hit[0] != key:
            hit = (key, self.plan_graph(state.goal_x, state.goal_y, obs, mask), (obs, state.goal_x))
            _GRAPHS["last"] = hit  # the tensors are kept so that their addresses stay theirs
        return hit[1]

    def steering(self, state: RobotState) -> torch.Tensor:
        """phi ``(R,)``, rad: the steering policy for :func:`neurofuzzy.world.simulator.simulate`."""
        return steer(self.heading_for(state), state.theta, self.config)

    def theta_rep_label(
        self,
        x: torch.Tensor,
        y: torch.Tensor,
        theta: torch.Tensor,
        goal_x: torch.Tensor,
        goal_y: torch.Tensor,
        obstacle_x: torch.Tensor,
        obstacle_y: torch.Tensor,
        obstacle_r: torch.Tensor,
    ) -> torch.Tensor:
        """Deprecated (the loose one-obstacle form): :meth:`scene_label` of a one-disc
        :class:`~neurofuzzy.world.scene.Scene`. The repulsive angle ``(R,)`` (deg); all arguments broadcast."""
        _deprecated(
            "ScriptedExpert.theta_rep_label(x, y, theta, goal_x, goal_y, obstacle_x, obstacle_y, obstacle_r)",
            "ScriptedExpert.scene_label(Scene(x, y, theta, goal_x, goal_y, Obstacles.disc(...)))",
        )
        theta_des = self._one_disc_heading(x, y, goal_x, goal_y, obstacle_x, obstacle_y, obstacle_r, theta)
        return theta_rep_for_heading(attraction_angle(x, y, goal_x, goal_y), theta_des)


#: The plan of the last cluttered suite the expert drove (key, graph, the tensors the key was taken from).
_GRAPHS: dict[str, tuple] = {}


class Labels(NamedTuple):
    """Expert labels for the states of a recorded run (closed-loop aggregation)."""

    inputs: torch.Tensor  # (S, 2) [theta_obs (deg), d_obs (units)], the layer's input order
    targets: torch.Tensor  # (S, 1) the expert's theta_rep (deg)
    scenario: torch.Tensor  # (S,) int64, which scenario (column of the trajectory) each sample is from
    step: torch.Tensor  # (S,) int64, the trajectory row


def label_trajectory(expert: ScriptedExpert, trajectory: Trajectory, scenarios: Scenarios, stride: int = 1) -> Labels:
    """Label every state a recorded run visited with the obstacle seen (rows where the robot was still
    running) with what the expert would have commanded there: the DAgger step "ask the expert".

    ``trajectory`` is the ``(T+1, R)`` record of :func:`neurofuzzy.world.simulator.simulate` on ``scenarios``
    (``record=True``), whatever drove it; ``stride`` keeps only every ``stride``-th step (neighbouring steps
    are nearly the same state). Samples are ordered by step, then scenario; only they are labelled. States in
    a scenario with walls or polygons get the visibility-graph expert's label (docs/planning.md).
    """
    tr, s = trajectory, scenarios
    steps = torch.arange(tr.x.shape[0], device=tr.x.device).unsqueeze(1)  # (T+1, 1)
    keep = tr.active & tr.seen & (steps % stride == 0)  # (T+1, R)
    step, scenario = keep.nonzero(as_tuple=True)
    world = s.obstacles()
    xs, ys, ths = tr.x[step, scenario], tr.y[step, scenario], tr.theta[step, scenario]
    gx, gy = s.goal_x[scenario], s.goal_y[scenario]
    first = (c[scenario] for c in world.first_disc())
    labels = theta_rep_for_heading(attraction_angle(xs, ys, gx, gy),
                                   expert._one_disc_heading(xs, ys, gx, gy, *first, ths))  # (S,)  # fmt: skip
    if world.discs.shape[-2] > 1:  # several obstacles: the graph's label where a scenario has more than one
        graph = expert.plan_graph(s.goal_x, s.goal_y, world.discs, world.disc_mask)
        scene = Scene(xs, ys, ths, gx, gy, world.select(scenario))
        many = world.disc_mask.sum(-1)[scenario] > 1
        labels = torch.where(many, expert.scene_label(scene, graph, scenario), labels)
    if s.shapes is not None:  # among walls or polygons: the visibility-graph expert's label
        from neurofuzzy.world.shape_adapter import scripted_labels

        pick, shaped = scripted_labels(expert.config, expert.margin, expert.recovery_gain, s, xs, ys, ths, scenario)
        labels = labels.index_put((pick.nonzero().flatten(),), shaped)
    if tr.target_x is not None:  # --attractor plan: the label is the expert's heading relative to the law's target
        theta_des = compose(attraction_angle(xs, ys, gx, gy), labels)
        at = attraction_angle(xs, ys, tr.target_x[step, scenario], tr.target_y[step, scenario])
        labels = theta_rep_for_heading(at, theta_des)
    inputs = torch.stack([tr.theta_obs[step, scenario], tr.d_obs[step, scenario]], dim=-1)  # (S, 2)
    return Labels(inputs, labels.unsqueeze(-1), scenario, step)


def drive(expert: ScriptedExpert, scenarios: Scenarios, config: RobotConfig | None = None) -> SimulationResult:
    """Simulate every scenario with the expert steering; the trajectory is recorded."""
    return simulate(scenarios, steering=expert.steering, config=config or expert.config, record=True)


def write_drives(
    expert: ScriptedExpert,
    scenarios: Scenarios,
    out_dir: str | os.PathLike,
    *,
    decimals: int | Mapping[str, int] | None = DRIVE_DECIMALS,
    keep_failures: bool = False,
) -> tuple[SimulationResult, list[Path]]:
    """Drive ``scenarios`` with the expert and write one drive file per scenario, ``<out_dir>/<id>.csv``.

    Each file is written atomically, with a ``theta_des`` column (the expert's intent, rad). Runs that did not
    reach the goal are skipped unless ``keep_failures``, and so are runs that took no step (a start within the
    goal tolerance: a drive file needs a row). Returns the simulation result and the paths written.

    The file name is made from the id by :func:`neurofuzzy.safe_paths.unique_file_names` and confined to
    ``out_dir``: an id such as ``../../x`` is written as ``x.csv`` inside it, and two ids that make the same
    name (``a/b``, ``a_b``) get ``a_b.csv`` and ``a_b-2.csv``, never one over the other.
    """
    config = expert.config
    result = drive(expert, scenarios, config)
    traj = result.trajectory
    assert traj is not None
    out_dir = Path(out_dir)
    names = unique_file_names(scenarios.ids)
    paths = []
    for r, name in enumerate(names):
        if not keep_failures and int(result.outcome[r]) != Outcome.GOAL:
            continue
        rows = traj.active[:, r]  # (T+1,) the steps actually taken
        if not bool(rows.any()):
            continue
        x, y, theta, phi = traj.x[rows, r], traj.y[rows, r], traj.theta[rows, r], traj.phi[rows, r]
        s = scenarios.select(r)
        world = s.obstacles()  # (1, K, 3) discs
        scene = Scene(x, y, theta, s.goal_x.expand_as(x), s.goal_y.expand_as(x), world.select(torch.zeros_like(
            x, dtype=torch.long)))  # fmt: skip
        extra: list[tuple[float, float, float]] = []
        if s.max_obstacles > 1:
            extra = [tuple(float(v) for v in o) for o, m in zip(world.discs[0, 1:], world.disc_mask[0, 1:],
                                                                 strict=True) if m]  # fmt: skip
            graph = expert.plan_graph(s.goal_x, s.goal_y, world.discs, world.disc_mask)
            theta_des = expert.scene_heading(scene, graph, torch.zeros_like(x, dtype=torch.long))
        else:
            theta_des = expert.scene_heading(scene)
        paths.append(
            write_drive(
                confined_path(out_dir, name, ".csv"),
                t=traj.t[rows],
                x=x,
                y=y,
                theta=theta,
                phi=phi,
                v=config.speed,
                goal_x=float(s.goal_x),
                goal_y=float(s.goal_y),
                obstacle_x=float(s.obstacle_x),
                obstacle_y=float(s.obstacle_y),
                obstacle_r=float(s.obstacle_r),
                extra_obstacles=extra,
                theta_des=theta_des,
                decimals=decimals,
            )
        )
    return result, paths


def seeded_subset(n_total: int, count: int | None, seed: int) -> list[int]:
    """The documented selection rule: the first ``count`` of ``torch.randperm(n_total)`` seeded with
    ``seed``, sorted (all rows when ``count`` is None or not smaller than ``n_total``)."""
    if count is None or count >= n_total:
        return list(range(n_total))
    perm = torch.randperm(n_total, generator=torch.Generator().manual_seed(seed))
    return sorted(perm[:count].tolist())


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m neurofuzzy.world.expert --scenarios FILE --out DIR``: record the expert's drives.

    Exit code 0 when every chosen scenario was recorded, 1 when some were not (listed), 2 and one line on bad
    input (a scenario file that cannot be used, an --out that cannot be written), before anything is driven.
    """
    ap = argparse.ArgumentParser(prog="python -m neurofuzzy.world.expert", description=main.__doc__)
    ap.add_argument("--scenarios", required=True, help="scenario CSV (docs/design.md §5)")
    ap.add_argument("--out", required=True, help="folder for the drive files (one <id>.csv per scenario)")
    ap.add_argument("--count", type=int, default=None, help="drive only this many scenarios (seeded choice)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the choice of scenarios (default 0)")
    ap.add_argument("--margin", type=float, default=DEFAULT_MARGIN, help="clearance margin, units")
    ap.add_argument(
        "--decimals",
        type=int,
        default=None,
        help="round every value to this many decimals (-1: full; default 4 for positions, 6 for angles)",
    )
    ap.add_argument("--keep-failures", action="store_true", help="also write drives that did not arrive")
    a = ap.parse_args(argv)

    def fail(message: str) -> NoReturn:
        ap.exit(2, f"{ap.prog}: error: {message}\n")

    if a.count is not None and a.count < 1:
        fail(f"--count: expected a number of scenarios >= 1, got {a.count}")
    if not (math.isfinite(a.margin) and a.margin >= 0):
        fail(f"--margin: expected a clearance >= 0 units, got {a.margin}")
    if (problem := output_folder_problem(a.out)) is not None:
        fail(f"--out: {problem}")
    try:
        scenarios = load_scenarios(a.scenarios)
    except ScenarioFileError as e:
        fail(f"--scenarios: {e}")
    picked = seeded_subset(len(scenarios), a.count, a.seed)
    scenarios = scenarios.select(picked)
    for name in unique_file_names(scenarios.ids):  # the drive files it would write: none may be the suite read
        if same_file(drive := confined_path(a.out, name, ".csv"), a.scenarios):
            fail(f"--out: {drive} would overwrite the scenario file it reads ({a.scenarios}); choose another --out")
    expert = ScriptedExpert(DEFAULT_CONFIG, margin=a.margin)
    try:
        result, paths = write_drives(
            expert,
            scenarios,
            a.out,
            decimals=DRIVE_DECIMALS if a.decimals is None else (None if a.decimals < 0 else a.decimals),
            keep_failures=a.keep_failures,
        )
    except (OSError, DriveFileError) as e:
        fail(str(e))
    outcomes = {o.name.lower(): int((result.outcome == o).sum()) for o in Outcome if o != Outcome.RUNNING}
    print(f"drove {len(scenarios)} scenario(s): {outcomes}; wrote {len(paths)} drive file(s) to {a.out}")
    failed = [scenarios.ids[r] for r in range(len(scenarios)) if int(result.outcome[r]) != Outcome.GOAL]
    no_step = [scenarios.ids[r] for r in range(len(scenarios)) if int(result.steps[r]) == 0]
    if failed and not a.keep_failures:
        print(f"not written (did not reach the goal): {', '.join(failed)}")
    if no_step:
        print(f"not written (no step taken: the start is within the goal tolerance): {', '.join(no_step)}")
    return 0 if not failed and not no_step else 1


if __name__ == "__main__":
    raise SystemExit(main())
