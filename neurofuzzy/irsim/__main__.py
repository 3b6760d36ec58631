"""Drive IR-SIM worlds with our controllers and score them with our metrics.

    python -m neurofuzzy.irsim WORLD.yaml --controller runs/NAME/controller.json --render drive.gif
    python -m neurofuzzy.irsim worlds/test --controller paper --controller expert --csv per_world.csv
    python -m neurofuzzy.irsim WORLD.yaml --controller expert --record-drives demos-irsim/

A world is an IR-SIM YAML file (a folder: its *.yaml). --controller is a controller.json, a .fis with two inputs
and one output, 'paper' (the untrained Table 1, the default) or 'expert' (the scripted expert; worlds of static
circles); shipped:NAME names shipped data. Prints one summary line per controller; --csv writes one row per world
and controller; --render draws the first world's drive of the first controller (.gif or .png);
--record-drives writes every run of the first controller as a drive file. Bad input: one line, exit code 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from neurofuzzy.irsim import IrsimMissingError
from neurofuzzy.irsim.conventions import LAG_MODES
from neurofuzzy.safe_paths import confined_path, unique_file_names
from neurofuzzy.settings import add_setting_argument
from neurofuzzy.world.navigation import DEFAULT_CONFIG, RobotConfig

PROG = "neurofuzzy.irsim"


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog=f"python -m {PROG}", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    ap.add_argument("worlds", nargs="+", metavar="WORLD", help="IR-SIM world YAML files or folders of them")
    ap.add_argument("--controller", action="append", default=[], metavar="C",
                    help="controller.json, .fis, 'paper' or 'expert' (repeatable; default: paper)")  # fmt: skip
    ap.add_argument(
        "--sensing",
        choices=("lidar", "exact"),
        default="lidar",
        help="the robot's LiDAR, or exact geometry of the world's circles (default: %(default)s)",
    )
    ap.add_argument(
        "--lag",
        choices=LAG_MODES,
        default="native",
        help="IR-SIM's one-step steering lag as it is, or compensated (default: %(default)s)",
    )
    ap.add_argument(
        "--law-offset",
        type=float,
        default=None,
        metavar="UNITS",
        help="the law's point ahead of the rear axle (default: the world's, else 0)",
    )
    for name in ("d_obs_from", "beyond_goal"):  # the robot's settings, as train.py and evaluate.py offer them
        add_setting_argument(ap, RobotConfig, name)
    ap.add_argument("--csv", metavar="OUT", help="write one row per world and controller here (atomically)")
    ap.add_argument("--render", metavar="OUT", help="draw the first world's drive (.gif or .png)")
    ap.add_argument("--record-drives", metavar="DIR", help="write the first controller's runs as drive files here")
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    """The command: exit code 0, or 2 on bad input."""
    a = build_parser().parse_args(argv)

    def fail(message: str) -> int:
        print(f"{PROG}: {message}", file=sys.stderr)
        return 2

    from neurofuzzy.evaluate import INPUT_ERRORS
    from neurofuzzy.irsim.worlds import WorldFileError, world_paths

    config = replace(DEFAULT_CONFIG, d_obs_from=a.d_obs_from, beyond_goal=a.beyond_goal)  # the law's and the sensor's
    try:
        from neurofuzzy.irsim.bridge import drive_many, load_policy
        from neurofuzzy.irsim.metrics import format_summaries, run_rows, summarise, write_rows_csv

        paths = world_paths(a.worlds)
        specs = a.controller or ["paper"]
        policies = {s: load_policy(s, config) for s in specs}
    except IrsimMissingError as e:
        return fail(str(e))
    except (WorldFileError, *INPUT_ERRORS) as e:
        return fail(str(e))
    record = bool(a.render or a.record_drives)
    rows, summaries = [], []
    try:
        for i, (spec, policy) in enumerate(policies.items()):
            runs = drive_many(paths, policy, config=config, sensing=a.sensing, lag=a.lag, law_offset=a.law_offset,
                              record=record and i == 0)  # fmt: skip
            these = run_rows(runs, spec, DEFAULT_CONFIG)
            rows += these
            summaries.append({"label": spec, **summarise(these)})
            for problem in sorted({p for r in runs for p in r.problems}):
                print(f"{PROG}: warning: {problem}", file=sys.stderr)
            if i == 0 and a.render:
                from neurofuzzy.irsim.render import render_run

                render_run(runs[0], a.render, DEFAULT_CONFIG)
                print(f"drive drawn to {a.render}")
            if i == 0 and a.record_drives:
                from neurofuzzy.irsim.record import write_run_drive

                names = unique_file_names(r.world for r in runs)
                for run, name in zip(runs, names, strict=True):
                    if run.steps:
                        write_run_drive(run, confined_path(a.record_drives, name, ".csv"), DEFAULT_CONFIG)
                print(f"drive files written to {a.record_drives}/")
        if a.csv:
            write_rows_csv(rows, a.csv)
    except (WorldFileError, ValueError, OSError) as e:
        return fail(str(e))
    print(f"worlds: {len(paths)} ({Path(a.worlds[0])}{' ...' if len(a.worlds) > 1 else ''}); sensing {a.sensing}, "
          f"lag {a.lag}, d_obs from {a.d_obs_from}, beyond the goal {a.beyond_goal}")  # fmt: skip
    print(format_summaries(summaries))
    return 0


if __name__ == "__main__":
    sys.exit(main())
