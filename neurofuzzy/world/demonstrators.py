"""Demonstrators other than the shipped scripted expert: who else might record drives (issue 19).

A user does not bring our expert's drives. These simulated demonstrators drive one-obstacle scenarios the way
someone else would, and write ordinary drive files (:func:`neurofuzzy.world.drives.write_drive`), so that the
pipeline and ``bench/bench_demonstrators.py`` can be tried on foreign data. Each starts from the scripted
expert's plan (:class:`~neurofuzzy.world.expert.ScriptedExpert`, at its own margin) and changes it:

================  ===========================================================================================
name              what it does differently
================  ===========================================================================================
``expert-1.5``    the scripted expert keeping 1.5 units (intent column written, as the expert's own drives)
``expert-2``      the shipped expert itself (margin 2)
``expert-3``      margin 3
``far-side``      margin 2, but in about half the drives (seeded) it passes the obstacle on the longer side:
                  the other tangent, kept to once chosen
``human``         reaction delay 0.3 s, steering noise sigma 2 deg, steering rate <= 60 deg/s, and it starts
                  avoiding late: it heads for the goal until 8 units from the surface; no intent column
``keyboard``      the expert's steering rounded to 7 deg notches (a key held: 0, +-7, +-14, +-21, +-28 deg)
``car-35``        a foreign car: the same plan steered with a 35 deg steering limit (our robot's is 30; rows
                  beyond 30 deg are left out by the loader as saturated)
================  ===========================================================================================

    python -m neurofuzzy.world.demonstrators --who human --count 30 --seed 0 --out /tmp/human
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import torch

from neurofuzzy.safe_paths import confined_path, unique_file_names
from neurofuzzy.world.drives import write_drive
from neurofuzzy.world.expert import DRIVE_DECIMALS, ScriptedExpert
from neurofuzzy.world.navigation import DEFAULT_CONFIG, RobotConfig, attraction_angle, steer, wrap_angle
from neurofuzzy.world.scenarios import TRAIN_PATH, Scenarios, load_scenarios
from neurofuzzy.world.simulator import Outcome, RobotState, SimulationResult, simulate


@dataclass(frozen=True)
class Demonstrator:
    """How a demonstrator departs from the scripted expert (lengths in units, angles in degrees, times in s)."""

    name: str
    margin: float = 2.0
    far_side_share: float = 0.0  # share of drives passing on the longer side
    delay_s: float = 0.0  # reaction delay of the steering command
    noise_deg: float = 0.0  # Gaussian steering noise, per step
    rate_deg_s: float = 0.0  # steering rate limit (0: none)
    late_distance: float = 0.0  # heads for the goal until this close to the surface (0: plans from the start)
    notch_deg: float = 0.0  # steering rounded to multiples of this (0: continuous)
    phi_max_deg: float = 30.0  # the demonstrator's car's steering limit

    @property
    def writes_intent(self) -> bool:
        """Whether its drives carry the ``theta_des`` column: only a planner whose phi is the law's (no delay,
        noise, rate limit, notches, other car), as the scripted expert's own drives."""
        plain = not (self.delay_s or self.noise_deg or self.rate_deg_s or self.notch_deg or self.late_distance)
        return plain and self.phi_max_deg == DEFAULT_CONFIG.phi_max_deg

    def car(self, robot: RobotConfig = DEFAULT_CONFIG) -> RobotConfig:
        """The robot it drives: ours with its own steering limit."""
        return dataclasses.replace(robot, phi_max_deg=self.phi_max_deg)


DEMONSTRATORS: dict[str, Demonstrator] = {
    d.name: d
    for d in (
        Demonstrator("expert-1.5", margin=1.5),
        Demonstrator("expert-2", margin=2.0),
        Demonstrator("expert-3", margin=3.0),
        Demonstrator("far-side", far_side_share=0.5),
        Demonstrator("human", delay_s=0.3, noise_deg=2.0, rate_deg_s=60.0, late_distance=8.0),
        Demonstrator("keyboard", notch_deg=7.0),
        Demonstrator("car-35", phi_max_deg=35.0),
    )
}


class DemonstratorPolicy:
    """The steering policy ``RobotState -> phi (R,)`` of a :class:`Demonstrator` over R one-obstacle robots.

    Stateful (the delay line, the last command, the chosen sides): one instance per simulation.
    """

    def __init__(self, who: Demonstrator, robot: RobotConfig, n: int, seed: int) -> None:
        self.who, self.car = who, who.car(robot)
        self.expert = ScriptedExpert(self.car, margin=who.margin)
        self.generator = torch.Generator().manual_seed(seed)
        self.far = torch.rand(n, generator=self.generator, dtype=torch.float64) < who.far_side_share
        self.side: torch.Tensor | None = None  # +1 / -1 once the far side is chosen, 0 before
        self.delay = round(who.delay_s / robot.dt)
        self.queue: list[torch.Tensor] = []
        self.last: torch.Tensor | None = None
        self.dt = robot.dt
        self.headings: list[torch.Tensor] = []  # the heading meant at every step: the drives' intent column

    def heading(self, st: RobotState) -> torch.Tensor:
        """The heading ``(R,)`` (rad) it means to hold."""
        theta_des = self.expert.heading_for(st)
        theta_att = attraction_angle(st.x, st.y, st.goal_x, st.goal_y)
        ox, oy, r = st.obstacles.first_disc()  # the one-obstacle suites these demonstrators drive
        to_centre = torch.atan2(oy - st.y, ox - st.x)
        d = torch.hypot(st.x - ox, st.y - oy)
        rho = r + self.car.robot_radius + self.who.margin
        blocked = wrap_angle(theta_des - theta_att).abs() > 1e-9
        outside = d > rho
        if self.far.any():
            expert_side = torch.sign(wrap_angle(theta_des - to_centre))  # +1: the tangent left of the centre
            if self.side is None:
                self.side = torch.zeros_like(expert_side)
            choose = (self.side == 0) & blocked & outside
            self.side = torch.where(choose, -expert_side, self.side)
            mirror = self.far & blocked & outside & (expert_side != self.side) & (self.side != 0)
            theta_des = torch.where(mirror, wrap_angle(2 * to_centre - theta_des), theta_des)
        if self.who.late_distance:
            far_away = (d - r) > self.who.late_distance
            theta_des = torch.where(far_away, theta_att, theta_des)
        return theta_des

    def __call__(self, st: RobotState) -> torch.Tensor:
        who = self.who
        heading = self.heading(st)
        self.headings.append(heading)
        phi = steer(heading, st.theta, self.car)
        if self.delay:
            self.queue.append(phi)
            phi = self.queue.pop(0) if len(self.queue) > self.delay else torch.zeros_like(phi)
        if who.noise_deg:
            noise = torch.randn(phi.shape, generator=self.generator, dtype=torch.float64).to(phi)
            phi = phi + math.radians(who.noise_deg) * noise
        if who.rate_deg_s and self.last is not None:
            step = math.radians(who.rate_deg_s) * self.dt
            phi = torch.maximum(torch.minimum(phi, self.last + step), self.last - step)
        if who.notch_deg:
            notch = math.radians(who.notch_deg)
            limit = math.floor(self.car.phi_max / notch + 1e-9) * notch
            phi = (torch.round(phi / notch) * notch).clamp(-limit, limit)
        phi = phi.clamp(-self.car.phi_max, self.car.phi_max)
        self.last = phi
        return phi


def record_drives(
    who: Demonstrator, scenarios: Scenarios, out_dir: str | os.PathLike, seed: int = 0,
    robot: RobotConfig = DEFAULT_CONFIG, limit: int | None = None,
) -> tuple[SimulationResult, list[Path]]:  # fmt: skip
    """Drive one-obstacle ``scenarios`` as ``who`` and write a drive file per run that reached the goal
    (``<out_dir>/<id>.csv``, rounded as the shipped drives; at most ``limit``); returns the simulation and the
    paths."""
    if scenarios.max_obstacles > 1:
        raise ValueError("the demonstrators drive one-obstacle scenarios")
    policy = DemonstratorPolicy(who, robot, len(scenarios), seed)
    car = who.car(robot)
    result = simulate(scenarios, steering=policy, config=car, record=True)
    traj = result.trajectory
    paths = []
    out_dir = Path(out_dir)
    for r, name in enumerate(unique_file_names(scenarios.ids)):
        rows = traj.active[:, r]
        if int(result.outcome[r]) != Outcome.GOAL or not bool(rows.any()):
            continue
        if limit is not None and len(paths) >= limit:
            break
        s = scenarios.select(r)
        x, y, theta = traj.x[rows, r], traj.y[rows, r], traj.theta[rows, r]
        intent = None
        if who.writes_intent:  # the heading it meant at each step; its phi is exactly the law's
            steps = torch.nonzero(rows).flatten()
            intent = torch.stack(policy.headings)[steps, r]
        paths.append(write_drive(
            confined_path(out_dir, name, ".csv"), t=traj.t[rows], x=x, y=y, theta=theta, phi=traj.phi[rows, r],
            v=robot.speed, goal_x=float(s.goal_x), goal_y=float(s.goal_y), obstacle_x=float(s.obstacle_x),
            obstacle_y=float(s.obstacle_y), obstacle_r=float(s.obstacle_r), theta_des=intent, decimals=DRIVE_DECIMALS,
        ))  # fmt: skip
    return result, paths


def demonstrate(
    name: str, count: int, seed: int, out_dir: str | os.PathLike, scenarios: str | os.PathLike = TRAIN_PATH
) -> list[Path]:
    """``count`` successful drives of demonstrator ``name`` on a seeded choice of ``scenarios`` (default the
    training suite, as the shipped drives); more scenarios are tried when some fail."""
    who = DEMONSTRATORS[name]
    suite = load_scenarios(scenarios)
    perm = torch.randperm(len(suite), generator=torch.Generator().manual_seed(seed)).tolist()
    written: list[Path] = []
    start = 0
    while len(written) < count and start < len(perm):
        take = perm[start : start + 2 * (count - len(written))]
        start += len(take)
        _, paths = record_drives(who, suite.select(take), out_dir, seed=seed + start, limit=count - len(written))
        written += paths
    return written


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m neurofuzzy.world.demonstrators", description=__doc__.split("\n")[0])
    ap.add_argument("--who", required=True, choices=sorted(DEMONSTRATORS))
    ap.add_argument("--count", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", required=True)
    a = ap.parse_args(argv)
    paths = demonstrate(a.who, a.count, a.seed, a.out)
    print(f"wrote {len(paths)} drives of {a.who} to {a.out}")


if __name__ == "__main__":
    main()
