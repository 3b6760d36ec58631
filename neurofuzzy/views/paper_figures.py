"""The paper's figures for the canonical scenario: Figs. 7–9 (drives) and Figs. 10–12 (tuned controller).

========================================  ===============================================================
file                                      what it shows
========================================  ===============================================================
``fig07_before_training.png``             the drive with the paper's untrained Table 1 (Fig. 7)
``fig08_training_drive.png``              the scripted expert's drive, what the controller learns from (Fig. 8)
``fig09_after_training.png``              the drive with the tuned controller (Fig. 9)
``drives_compared.png``                   the three drives in one workspace, to compare them directly
``memberships.png``                       memberships of both inputs: before | after (tuned terms beside presets)
``fig10_memberships_d_obs.png``           memberships of input 2, d_obs: before | after (Fig. 10)
``fig11_memberships_theta_obs.png``       memberships of input 1, theta_obs: before | after (Fig. 11)
``fig12_singletons.png``                  the singletons on the output axis: before above after (Fig. 12)
``control_surface.png``                   theta_rep(theta_obs, d_obs): before | after
``summary.json``                          outcome, path length, L_opt, path ratio and clearance per drive
========================================  ===============================================================

Every file is written to a temporary name and renamed. ``python evaluate.py --paper [--controller FILE]
[--out DIR]`` calls :func:`make_paper_figures`, as does this module's own command line::

    python -m neurofuzzy.views.paper_figures [--controller FILE] [--out DIR]

Without a controller it takes the newest ``runs/*/controller.json`` and says so.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
from collections.abc import Sequence
from pathlib import Path

import torch
from matplotlib.figure import Figure

from neurofuzzy.atomic import write_text_atomic
from neurofuzzy.fuzzy.controller_file import load_controller, paper_controller
from neurofuzzy.fuzzy.shared_layer import FuzzyLayer
from neurofuzzy.views.controller_plots import plot_control_surface, plot_memberships, plot_singletons
from neurofuzzy.views.workspace_plots import plot_workspace, save_figure
from neurofuzzy.world.evaluation import run_controller
from neurofuzzy.world.expert import ScriptedExpert, drive
from neurofuzzy.world.metrics import optimal_lengths
from neurofuzzy.world.navigation import RobotConfig
from neurofuzzy.world.scenarios import Scenarios, canonical_scenario
from neurofuzzy.world.simulator import Outcome, SimulationResult

log = logging.getLogger(__name__)

#: Where :func:`latest_controller` looks for trained runs by default.
RUNS_DIR = Path("runs")
#: Resolution of the written PNGs, dots per inch.
DPI = 120
#: Default output folder of the command line.
OUT_DIR = Path("figures") / "paper"


def latest_controller(runs_dir: str | os.PathLike = RUNS_DIR) -> Path:
    """The most recently written ``<runs_dir>/*/controller.json``.

    Raises:
        FileNotFoundError: there is none (train one with ``python train.py`` or name a controller file).
    """
    found = sorted(Path(runs_dir).glob("*/controller.json"), key=lambda p: (p.stat().st_mtime, str(p)))
    if not found:
        raise FileNotFoundError(
            f"no tuned controller given and none found as {Path(runs_dir) / '*' / 'controller.json'}: "
            "train one with `python train.py`, or pass --controller FILE"
        )
    return found[-1]


def _drive_summary(result: SimulationResult, scenario: Scenarios, config: RobotConfig) -> dict:
    l_opt = float(optimal_lengths(scenario.to("cpu", torch.float64), config)[0])
    length = float(result.path_length[0])
    return {
        "outcome": Outcome(int(result.outcome[0])).name.lower(),
        "steps": int(result.steps[0]),
        "path_length": length,
        "l_opt": l_opt,
        "path_ratio": length / l_opt,
        "min_clearance": float(result.min_clearance[0]),
        "steering_effort_deg": float(result.steering_effort[0]),
    }


def _label(name: str, s: dict) -> str:
    return f"{name}: {s['outcome']}, L = {s['path_length']:.1f} ({s['path_ratio']:.3f} L_opt)"


def _legend_below(fig: Figure) -> Figure:
    """Move the workspace legend under the axes, so it never covers the obstacle or a path."""
    ax = fig.axes[0]
    legend = ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncols=1, fontsize="small", frameon=False)
    width, height = fig.get_size_inches()
    fig.set_size_inches(width, height + 0.2 * len(legend.get_texts()) + 0.4)  # room for the legend below
    return fig


def make_paper_figures(
    out_dir: str | os.PathLike,
    tuned_controller: FuzzyLayer | str | os.PathLike | None = None,
    *,
    untrained: FuzzyLayer | None = None,
    scenario: Scenarios | None = None,
    robot_config: RobotConfig | None = None,
    expert: ScriptedExpert | None = None,
    runs_dir: str | os.PathLike = RUNS_DIR,
    dpi: int = DPI,
) -> dict[str, Path]:
    """Write the paper's Figs. 7–12 (and a comparison, a control surface and ``summary.json``) into ``out_dir``.

    Args:
        out_dir: folder for the files (created).
        tuned_controller: the trained controller, or its controller file; None: the newest
            ``<runs_dir>/*/controller.json`` (logged; :class:`FileNotFoundError` when there is none).
        untrained: the controller before training (default the paper's Table 1, :func:`paper_controller`).
        scenario: a one-scenario suite (default :func:`neurofuzzy.world.scenarios.canonical_scenario`).
        robot_config: the robot (default ``RobotConfig()``).
        expert: the demonstrator of Fig. 8 (default ``ScriptedExpert(robot_config)``).
        runs_dir: where to look for the newest run.
        dpi: resolution of the PNGs.

    Returns:
        name -> path of every file written (names are the file stems, see the module table).
    """
    out = Path(out_dir)
    config = robot_config if robot_config is not None else RobotConfig()
    if tuned_controller is None:
        tuned_controller = latest_controller(runs_dir)
        log.warning("paper figures: no controller given, using the newest run's %s", tuned_controller)
    if not isinstance(tuned_controller, torch.nn.Module):
        tuned_controller = load_controller(tuned_controller, dtype=torch.float64)
    tuned = tuned_controller
    before = untrained if untrained is not None else paper_controller(dtype=torch.float64)
    canon = scenario if scenario is not None else canonical_scenario()
    if len(canon) != 1:
        raise ValueError(f"the paper's figures are for one scenario; got a suite of {len(canon)}")
    expert = expert if expert is not None else ScriptedExpert(config)

    with torch.no_grad():  # simulate() runs single-threaded on CPU
        runs = {
            "before": run_controller(before, canon, config, record=True),
            "expert": drive(expert, canon, config),
            "after": run_controller(tuned, canon, config, record=True),
        }
    summary = {k: _drive_summary(r, canon, config) for k, r in runs.items()}
    names = {"before": "untrained Table 1", "expert": "expert (training drive)", "after": "tuned controller"}

    paths: dict[str, Path] = {}

    def save(name: str, fig: Figure) -> None:
        path = out / f"{name}.png"
        save_figure(fig, path, dpi=dpi)
        paths[name] = path

    titles = {
        "before": ("fig07_before_training", "Fig. 7 — before training (the paper's Table 1)"),
        "expert": ("fig08_training_drive", "Fig. 8 — the training drive (scripted expert)"),
        "after": ("fig09_after_training", "Fig. 9 — after training (tuned controller)"),
    }
    for key, (name, title) in titles.items():
        traj = runs[key].trajectory
        save(name, _legend_below(plot_workspace(canon, {_label(names[key], summary[key]): traj}, title=title)))
    compared = {_label(names[k], summary[k]): runs[k].trajectory for k in ("before", "expert", "after")}
    title = "Figs. 7–9 compared: before training, the expert, after training"
    save("drives_compared", _legend_below(plot_workspace(canon, compared, title=title)))
    save("memberships", plot_memberships(tuned, before=before))
    save("fig10_memberships_d_obs", plot_memberships(tuned, before=before, inputs=[1]))
    save("fig11_memberships_theta_obs", plot_memberships(tuned, before=before, inputs=[0]))
    save("fig12_singletons", plot_singletons(tuned, before=before))
    save("control_surface", plot_control_surface(tuned, before=before))

    summary_path = out / "summary.json"
    doc = {"scenario": canon.ids[0], "drives": {names[k]: v for k, v in summary.items()}}
    write_text_atomic(summary_path, json.dumps(doc, indent=2) + "\n")
    paths["summary"] = summary_path
    return paths


def main(argv: Sequence[str] | None = None) -> dict[str, Path]:
    """Command line: write the paper's figures and print where they went."""
    ap = argparse.ArgumentParser(description="Write the paper's Figs. 7-12 for the canonical scenario.")
    ap.add_argument(
        "--controller", metavar="FILE", help="tuned controller file (default: newest runs/*/controller.json)"
    )
    ap.add_argument("--out", default=str(OUT_DIR), metavar="DIR", help=f"output folder (default {OUT_DIR})")
    ap.add_argument("--runs", default=str(RUNS_DIR), metavar="DIR", help="where to look for the newest run")
    ap.add_argument("--dpi", type=int, default=DPI, help=f"PNG resolution (default {DPI})")
    a = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    torch.set_num_threads(min(2, torch.get_num_threads()))
    try:
        paths = make_paper_figures(a.out, a.controller, runs_dir=a.runs, dpi=a.dpi)
    except OSError as e:  # an output that cannot be written (neurofuzzy.atomic names it): one line
        ap.exit(2, f"{ap.prog}: error: {e}\n")
    for name, path in paths.items():
        print(f"{name:32s} {path}")
    return paths


if __name__ == "__main__":
    main()
