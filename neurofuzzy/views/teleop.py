"""A recorder for a human expert: steer the robot with the keyboard and save the drive (the paper's teaching).

``python -m neurofuzzy.views.teleop --scenario data/scenarios/canonical.csv --out my_drive.csv`` opens a window
with the workspace; the robot moves at the configured speed, one simulator step per timer tick:

===============  ==========================================================================================
key              action
===============  ==========================================================================================
left / right     turn the steering wheel by ``--step-deg`` (default 5 deg) left / right, clipped to +-phi_max
down             centre the steering wheel (phi = 0)
space            start / pause (the session starts paused)
r                restart from the start pose (the recorded rows are discarded)
q                quit and save the drive file (atomically); closing the window otherwise saves nothing
===============  ==========================================================================================

The run ends by itself at the target, on a collision or at the step limit (the simulator's rules); the drive
is saved on ``q`` whatever the outcome, and the outcome is printed. The logic is in :class:`TeleopSession`
(``on_key(key)``, ``tick()``), which runs headless on any figure canvas; the matplotlib timer and
``plt.show()`` are only used by :func:`main`.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path

import torch
from matplotlib.backend_bases import KeyEvent
from matplotlib.figure import Figure

from neurofuzzy.safe_paths import same_file
from neurofuzzy.views.workspace_plots import add_obstacles, scenario_obstacles
from neurofuzzy.world.drives import write_drive
from neurofuzzy.world.navigation import DEFAULT_CONFIG, RobotConfig
from neurofuzzy.world.scenarios import CANONICAL_PATH, Scenarios, load_scenarios
from neurofuzzy.world.simulator import BatchRobots, Outcome

#: matplotlib's default key bindings that the teleop keys would otherwise trigger (quit, home, back, forward).
_CONFLICTING_KEYMAPS = ("keymap.quit", "keymap.home", "keymap.back", "keymap.forward")


class TeleopSession:
    """One scenario driven by key presses; records a drive file's rows (pose before each step, phi at it).

    Args:
        scenario: a one-scenario :class:`~neurofuzzy.world.scenarios.Scenarios` (float64).
        out: the drive file written on ``q``.
        config: the robot (speed, dt, steering limit).
        step_deg: steering change per left / right press, degrees.
        figure: draw into this figure and listen to its canvas' key presses (None: no drawing).
    """

    def __init__(
        self,
        scenario: Scenarios,
        out: str | os.PathLike,
        config: RobotConfig = DEFAULT_CONFIG,
        step_deg: float = 5.0,
        figure: Figure | None = None,
    ) -> None:
        if len(scenario) != 1:
            raise ValueError(f"teleop drives one scenario, got {len(scenario)}")
        self.scenario = scenario.to(dtype=torch.float64)
        self.out = Path(out)
        self.config = config
        self.step = math.radians(step_deg)
        self.figure = figure
        self.saved: Path | None = None
        self.quit = False
        self.restart()
        if figure is not None:
            self._setup_figure(figure)
            figure.canvas.mpl_connect("key_press_event", self._on_key_event)

    # --- state ---------------------------------------------------------------------------------------------

    def restart(self) -> None:
        """Back to the start pose, steering centred, paused, nothing recorded."""
        self.robots = BatchRobots(self.config)
        self.robots.reset(self.scenario)
        self.phi = 0.0
        self.paused = True
        self.rows: list[tuple[float, float, float, float, float]] = []  # t, x, y, theta, phi

    @property
    def outcome(self) -> Outcome:
        return Outcome(int(self.robots.outcome[0]))

    @property
    def finished(self) -> bool:
        return self.outcome != Outcome.RUNNING

    def on_key(self, key: str | None) -> None:
        """Handle one key (matplotlib key names: ``left``, ``right``, ``down``, `` ``, ``r``, ``q``)."""
        if key == "left":
            self.phi = min(self.phi + self.step, self.config.phi_max)
        elif key == "right":
            self.phi = max(self.phi - self.step, -self.config.phi_max)
        elif key == "down":
            self.phi = 0.0
        elif key == " ":
            self.paused = not self.paused
        elif key == "r":
            self.restart()
        elif key == "q":
            self.save()
            self.quit = True
        if self.paused or self.finished:  # while running, the next tick redraws
            self.draw()

    def tick(self) -> bool:
        """Advance one simulator step with the current steering; False when paused or finished.

        It does not redraw (the timer callback does, so headless use renders nothing per step).
        """
        if self.paused or self.finished:
            return False
        r = self.robots
        x, y, theta = float(r.x[0]), float(r.y[0]), float(r.theta[0])
        self.rows.append((len(self.rows) * self.config.dt, x, y, theta, self.phi))
        r.step(torch.tensor([self.phi], dtype=torch.float64))
        return True

    def save(self) -> Path | None:
        """Write the recorded rows as a drive file (atomically); None when nothing was recorded."""
        if not self.rows:
            print("nothing recorded: no drive file written")
            return None
        t, x, y, theta, phi = (list(c) for c in zip(*self.rows, strict=True))
        s = {k: float(v[0]) for k, v in self.scenario.tensors().items()}
        self.saved = write_drive(
            self.out, t=t, x=x, y=y, theta=theta, phi=phi, v=self.config.speed,
            goal_x=s["goal_x"], goal_y=s["goal_y"], obstacle_x=s["obstacle_x"],
            obstacle_y=s["obstacle_y"], obstacle_r=s["obstacle_r"],
            extra_obstacles=scenario_obstacles(self.scenario)[1:],
        )  # fmt: skip
        print(f"wrote {len(self.rows)} rows to {self.saved} (outcome: {self.outcome.name.lower()})")
        return self.saved

    # --- drawing -------------------------------------------------------------------------------------------

    def _on_key_event(self, event: KeyEvent) -> None:
        self.on_key(event.key)

    def _setup_figure(self, fig: Figure) -> None:
        s = {k: float(v[0]) for k, v in self.scenario.tensors().items()}
        ax = fig.add_subplot()
        ox, oy = add_obstacles(ax, scenario_obstacles(self.scenario))
        ax.plot(s["start_x"], s["start_y"], "ko", ms=6, label="start")
        ax.plot(s["goal_x"], s["goal_y"], "r*", ms=13, label="target")
        (self._path,) = ax.plot([], [], "C0-", lw=1.5, label="drive")
        (self._robot,) = ax.plot([], [], "C3-", lw=3)
        xs = [s["start_x"], s["goal_x"], *ox]
        ys = [s["start_y"], s["goal_y"], *oy]
        pad = 0.15 * max(max(xs) - min(xs), max(ys) - min(ys), 1.0)
        ax.set_xlim(min(xs) - pad, max(xs) + pad)
        ax.set_ylim(min(ys) - pad, max(ys) + pad)
        ax.set_aspect("equal", adjustable="box")
        ax.grid(True, lw=0.4, alpha=0.5)
        ax.legend(loc="upper right", fontsize="small")
        ax.set_xlabel("x (units)")
        ax.set_ylabel("y (units)")
        self._arrow = 0.04 * (max(xs) - min(xs) + 2 * pad)
        self._text = ax.set_title("")
        self.draw()

    def draw(self) -> None:
        """Update the figure (no-op without one)."""
        if self.figure is None:
            return
        r = self.robots
        x, y, th = float(r.x[0]), float(r.y[0]), float(r.theta[0])
        self._path.set_data([row[1] for row in self.rows] + [x], [row[2] for row in self.rows] + [y])
        self._robot.set_data([x, x + self._arrow * math.cos(th)], [y, y + self._arrow * math.sin(th)])
        state = "paused (space: go)" if self.paused and not self.finished else self.outcome.name.lower()
        self._text.set_text(
            f"t = {len(self.rows) * self.config.dt:.1f} s   phi = {math.degrees(self.phi):+.0f} deg   {state}\n"
            "left/right steer, down centre, space pause, r restart, q save & quit"
        )
        self.figure.canvas.draw_idle()


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m neurofuzzy.views.teleop --scenario FILE [--row N] --out FILE``: record a drive by keyboard."""
    ap = argparse.ArgumentParser(prog="python -m neurofuzzy.views.teleop", description=main.__doc__)
    ap.add_argument("--scenario", default=str(CANONICAL_PATH), help="scenario CSV (default: the canonical one)")
    ap.add_argument("--row", type=int, default=0, help="which scenario of the file, from 0 (default 0)")
    ap.add_argument("--out", required=True, help="drive file to write on q")
    ap.add_argument("--step-deg", type=float, default=5.0, help="steering change per key press, deg")
    a = ap.parse_args(argv)
    if same_file(a.out, a.scenario):
        ap.error(f"--out {a.out} is the scenario file it reads ({a.scenario}); it would be overwritten")
    suite = load_scenarios(a.scenario)
    if not 0 <= a.row < len(suite):
        ap.error(f"--row {a.row}: {a.scenario} has {len(suite)} scenario(s), rows 0..{len(suite) - 1}")

    import matplotlib as mpl
    import matplotlib.pyplot as plt

    backend = mpl.get_backend()
    if backend.lower() in {"agg", "pdf", "ps", "svg", "cairo", "template"} or backend.startswith("module://"):
        print(f"python -m neurofuzzy.views.teleop: error: it needs a window, but matplotlib's backend is {backend!r} "
              "(no display?); run it on a desktop or set MPLBACKEND=TkAgg", file=sys.stderr)  # fmt: skip
        return 2
    for name in _CONFLICTING_KEYMAPS:  # our keys, not matplotlib's quit / home / back / forward
        mpl.rcParams[name] = [k for k in mpl.rcParams[name] if k not in ("q", "r", "left", "right")]
    fig = plt.figure(figsize=(8, 6.5))
    session = TeleopSession(suite.select(a.row), a.out, DEFAULT_CONFIG, a.step_deg, figure=fig)
    timer = fig.canvas.new_timer(interval=int(round(1000 * DEFAULT_CONFIG.dt)))

    def on_timer() -> None:
        if session.tick():
            session.draw()
        if session.quit:
            timer.stop()
            plt.close(fig)

    timer.add_callback(on_timer)
    timer.start()
    plt.show()
    if session.saved is None:
        print("window closed without q: no drive file written")
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
