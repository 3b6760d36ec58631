"""Evaluate repulsive controllers in closed loop on a scenario suite (the metrics of docs/simulation.md).

    neurofuzzy-evaluate                                  # the paper's untrained Table 1 on the shipped test suite
    neurofuzzy-evaluate --controller tuned.json --controller shipped:paper_controller.json \\
        --scenarios shipped:scenarios/validation.csv --json metrics.json --plots figures/
    neurofuzzy-evaluate --paper [--controller runs/NAME/controller.json] [--out docs/figures]
    neurofuzzy-evaluate --controller expert --controller tuned.json --scenarios shipped:scenarios/cluttered-test.csv \\
        --per-scenario per_scenario.csv

(``python evaluate.py`` in the repository and ``python -m neurofuzzy.evaluate`` are the same command.)
Prints one table row per controller; --json writes the metrics (one object, or a list with several
controllers), --plots writes workspace figures (PNG) of the first scenarios with every controller's path.
--controller expert is the scripted expert as a row; --per-scenario OUT.csv writes one row per scenario
(id, outcome, steps, path_length, l_opt, min_clearance; a leading controller column with several).
--paper instead redraws the paper's Figs. 7-12 for the canonical scenario (before training, the expert's
training drive, after training, memberships, singletons) into --out, with the tuned controller given by
--controller (default: the newest runs/*/controller.json under the current directory).
A path may name a file of the shipped data as shipped:NAME (shipped:scenarios/test.csv = data/scenarios/test.csv).
Every output (--json, --per-scenario, --plots, --out) is checked before the evaluation runs (a folder, FIFO or
device given as a file, an output that is one of the inputs, also through a link); a bad input or output, or
robot settings that make a run meaningless (a step speed * dt beyond half the goal tolerance), is one line and exit
code 2. A figure's file name comes from its scenario id made safe and unique, inside --plots.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NoReturn

import torch

from neurofuzzy.export.fis import FisFormatError, read_fis
from neurofuzzy.fuzzy.controller_file import ControllerFileError, load_controller, paper_controller
from neurofuzzy.fuzzy.interpretability import interpretability_report, report_markdown
from neurofuzzy.fuzzy.shared_layer import FuzzyLayer
from neurofuzzy.safe_paths import (
    confined_path,
    input_among,
    output_file_problem,
    output_folder_problem,
    unique_file_names,
)
from neurofuzzy.settings import ConfigError, add_arguments, find_setting, given_settings, replace_settings, section
from neurofuzzy.shipped import SHIPPED, resolve_path
from neurofuzzy.world.drives import DriveFileError
from neurofuzzy.world.evaluation import (
    evaluate_controller,
    format_table,
    per_scenario_rows,
    run_controller,
    write_metrics_json,
    write_per_scenario_csv,
)
from neurofuzzy.world.expert import ScriptedExpert
from neurofuzzy.world.metrics import suite_metrics
from neurofuzzy.world.navigation import RobotConfig
from neurofuzzy.world.scenarios import ScenarioFileError, canonical_scenario, load_scenarios
from neurofuzzy.world.table_files import not_a_regular_file

# --- defaults ------------------------------------------------------------------------------------------
SCENARIOS = f"{SHIPPED}scenarios/test.csv"  # the shipped test suite
PAPER_FIGURES = Path("figures") / "paper"  # --paper writes here unless --out says otherwise
N_PLOTS = 3  # workspace figures written by --plots: the canonical scenario plus this many of the suite
DTYPE = torch.float64


@dataclass(frozen=True)
class EvaluateConfig:
    """The robot the controllers drive (the same --robot-* options as neurofuzzy-train)."""

    robot: RobotConfig = section(RobotConfig, "the robot and its navigation law", flag_prefix="robot-")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.set_defaults(robot_settings=add_arguments(ap, EvaluateConfig))
    ap.add_argument("--controller", action="append", default=[], metavar="FILE",
                    help="controller file (.json, or a .fis with 2 inputs and 1 output; repeatable), or 'expert' for "
                    "the scripted expert "
                    "(default: the paper's untrained table)")  # fmt: skip
    ap.add_argument("--per-scenario", metavar="OUT", help="write one CSV row per scenario here (atomically)")
    ap.add_argument("--scenarios", default=SCENARIOS, metavar="FILE", help="scenario CSV (default: %(default)s)")
    ap.add_argument("--json", metavar="OUT", help="write the metrics as JSON here (atomically)")
    ap.add_argument("--plots", metavar="DIR", help="write workspace figures (PNG) into this folder")
    ap.add_argument("--n-plots", type=int, default=N_PLOTS, help="suite scenarios to plot (default: %(default)s)")
    ap.add_argument("--paper", action="store_true", help="redraw the paper's Figs. 7-12 (canonical scenario)")
    ap.add_argument(
        "--interpretability",
        action="store_true",
        help="also print each controller's interpretability report (order, coverage, similarity)",
    )
    ap.add_argument("--out", default=str(PAPER_FIGURES), metavar="DIR", help="--paper folder (default: %(default)s)")
    return ap


#: What a bad input raises while it is read: each is reported in one line with exit code 2.
INPUT_ERRORS = (ScenarioFileError, ControllerFileError, FisFormatError, DriveFileError, OSError)


def load_robot_controller(path: Path) -> FuzzyLayer:
    """A controller file: our JSON, or a ``.fis`` (e.g. edited in MATLAB / Octave) with the robot's two inputs
    (theta_obs deg, d_obs units) and one output (theta_rep deg).

    Raises:
        ControllerFileError, FisFormatError: the file cannot be read, or it is not a robot controller (other than
            2 inputs and 1 output: a three-input ``ANFISRegressor`` saved with ``save_controller``, say).
    """
    fis = path.suffix.lower() == ".fis"
    layer = read_fis(path, dtype=DTYPE) if fis else load_controller(path, dtype=DTYPE)
    n_in, n_out = getattr(layer, "n_inputs", None), getattr(layer, "n_outputs", None)
    wrong = [f"{n_in} inputs where the robot's needs 2 (theta_obs deg, d_obs units)"] if n_in != 2 else []
    wrong += [f"{n_out} outputs where the robot's needs 1 (theta_rep deg)"] if n_out != 1 else []
    if wrong:
        problem = f"the controller has {' and '.join(wrong)}"
        raise FisFormatError(path, None, problem) if fis else ControllerFileError(path, "inputs", problem)
    return layer


def output_problems(a: argparse.Namespace) -> list[str]:
    """Every output the command line names that cannot be written, checked before any work (empty: all fine).

    Files (--json, --per-scenario) must not be folders and their folder must be writable; folders (--plots, and
    --out with --paper) must be folders or creatable; no output may be one of the inputs."""
    if a.paper:
        outputs = [("--out", a.out, output_folder_problem)]
    else:
        outputs = [("--json", a.json, output_file_problem), ("--per-scenario", a.per_scenario, output_file_problem),
                   ("--plots", a.plots, output_folder_problem)]  # fmt: skip
    problems = [f"{flag}: {why}" for flag, value, check in outputs if value and (why := check(value)) is not None]
    inputs = {}
    for given in [a.scenarios, *(c for c in a.controller if c != "expert")]:
        with contextlib.suppress(OSError):  # a shipped name that does not exist is reported when it is read
            inputs[resolve_path(given)] = given
    for flag, value, _ in outputs:
        if value and (given := input_among(value, inputs)) is not None:
            problems.append(f"{flag}: {value} is also an input ({inputs[given]}); it would be overwritten")
    return problems


def evaluate(argv: Sequence[str] | None = None) -> list[dict]:
    """Run the command line; returns one metrics row per controller (none for ``--paper``).

    Exits with code 2 and one line on bad input (argparse's convention): an unreadable scenario or controller
    file, or an output that cannot be written, the latter found before the evaluation runs."""
    ap = build_parser()
    a = ap.parse_args(argv)

    def fail(message: str) -> NoReturn:
        ap.exit(2, f"{ap.prog}: error: {message}\n")

    if problems := output_problems(a):
        fail(problems[0])
    if a.paper:
        from neurofuzzy.views.paper_figures import make_paper_figures

        if len(a.controller) > 1:
            ap.error("--paper takes at most one --controller (the tuned one)")
        try:
            tuned = resolve_path(a.controller[0]) if a.controller else None
            paths = make_paper_figures(a.out, tuned)
        except INPUT_ERRORS as e:
            fail(str(e))
        print("\n".join(str(p) for p in paths.values()))
        return []

    try:
        config = replace_settings(EvaluateConfig(), given_settings(a, a.robot_settings)).robot
    except ConfigError as e:
        flag = find_setting(EvaluateConfig, owner=e.owner, name=e.name).flag
        fail(f"{flag}: {e.problem}")
    try:
        scenarios = load_scenarios(resolve_path(a.scenarios))
        controllers = {}
        for p in a.controller:
            if p != "expert" and (why := not_a_regular_file(resolve_path(p))) is not None:
                fail(f"--controller: {p}: {why}")  # stat before open: a FIFO would block the reader forever
            controllers[str(p)] = ScriptedExpert(config) if p == "expert" else load_robot_controller(resolve_path(p))
        if not a.controller:
            controllers = {"paper (untrained)": paper_controller(dtype=DTYPE)}
    except INPUT_ERRORS as e:
        fail(str(e))

    rows: list[dict] = []
    try:
        _evaluate(a, scenarios, controllers, config, rows)
    except OSError as e:  # a disk that filled up or a folder removed meanwhile: the table is printed already
        fail(f"cannot write the results: {e}")
    return rows


def _evaluate(a: argparse.Namespace, scenarios, controllers: dict, config: RobotConfig, rows: list) -> None:
    """The evaluation and its outputs; appends one metrics row per controller to ``rows``."""
    if a.per_scenario:
        per = []
        for name, ctrl in controllers.items():
            result = run_controller(ctrl, scenarios, config)
            rows.append({"controller": name, **suite_metrics(result, scenarios, config)})
            rows_of = per_scenario_rows(result, scenarios, config)
            per += [{"controller": name, **r} for r in rows_of] if len(controllers) > 1 else rows_of
        write_per_scenario_csv(per, a.per_scenario)
    else:
        rows += [{"controller": n, **evaluate_controller(c, scenarios, config)} for n, c in controllers.items()]
    print(f"scenarios: {a.scenarios} ({len(scenarios)})")
    print(format_table(rows))

    if a.interpretability:
        for row, (name, ctrl) in zip(rows, controllers.items(), strict=True):
            if isinstance(ctrl, ScriptedExpert):
                continue
            row["interpretability"] = interpretability_report(ctrl)
            print(f"\n{name}\n{report_markdown(row['interpretability'])}")
    if a.json:
        write_metrics_json(rows, a.json)
    if a.plots:
        write_workspace_plots(a.plots, scenarios, controllers, config, a.n_plots)
        print(f"figures written to {a.plots}/")


def write_workspace_plots(
    out: str | Path, scenarios, controllers: dict, config: RobotConfig, n_plots: int = N_PLOTS
) -> list[Path]:
    """``workspace_<id>.png`` in ``out`` for the canonical scenario and the first ``n_plots`` of the suite, every
    controller's path in each. File names come from the ids through :func:`unique_file_names`, confined to
    ``out``: an id never chooses where a figure goes, and two ids never share a file."""
    from neurofuzzy.views.workspace_plots import plot_workspace, save_figure

    suites = [s for s in (canonical_scenario(), scenarios.select(slice(0, max(n_plots, 0)))) if len(s)]
    names = iter(f"workspace_{n}" for n in unique_file_names(i for s in suites for i in s.ids))
    written = []
    for suite in suites:
        paths = {name: run_controller(c, suite, config, record=True).trajectory for name, c in controllers.items()}
        for i in range(len(suite)):
            path = confined_path(out, next(names), ".png")
            save_figure(plot_workspace(suite, paths, index=i), path)
            written.append(path)
    return written


def main(argv: Sequence[str] | None = None) -> int:
    """The ``neurofuzzy-evaluate`` command: exit code 0, or 2 on bad input."""
    evaluate(argv)
    return 0


if __name__ == "__main__":
    sys.exit(main())
