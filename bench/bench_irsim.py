"""Our controllers in IR-SIM worlds of each kind: success / collisions / path ratio / worst footprint clearance.

    python bench/bench_irsim.py --default runs/NAME/controller.json                 # 100 worlds of each kind
    python bench/bench_irsim.py --no-paper --no-expert --target runs/CAR/controller.json --kinds open-circles open rooms
    python bench/bench_irsim.py --default /tmp/run/controller.json --n 20 --json out.json --csv per_world.csv \\
        --render docs/figures/irsim/drive.gif

Worlds come from :mod:`neurofuzzy.irsim.generate` (seed ``--seed``; every controller drives the same worlds):
open fields of circles, open fields of circles and convex polygons, walled rooms, corridors with boxes, and open
fields with 1-2 pedestrians (``dash`` / ``rvo``). The car is the issue's 2.6 x 1.2 (rear overhang 0.3, wheelbase
2, +-30 deg), the law and a 181-beam LiDAR (+-90 deg, range 30) at the rear axle unless ``--law-offset`` moves
both ahead, IR-SIM's steering lag as it is (``--lag compensate`` to remove it). Controllers: ``paper`` (the
untrained Table 1), ``--default`` (a ``python train.py`` controller; skipped when not given), ``--target`` (one
trained with the car's body and the noisy scan) and the scripted expert on the worlds it can plan in (static
circles). Each world's IR-SIM environment is made once and reset for every controller; worlds of static obstacles
are stepped by :class:`neurofuzzy.irsim.fast.StaticStepper` (the same outcomes as ``env.step``; ``--env-step``
to use IR-SIM's step throughout). Threads pinned to 1; the wall time and the milliseconds per world-step are
printed (a shared machine's figures). ``--json`` / ``--csv`` are written atomically.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from dataclasses import replace
from itertools import product
from pathlib import Path

import torch

from neurofuzzy.atomic import write_text_atomic
from neurofuzzy.irsim.bridge import drive_many, load_policy, open_worlds
from neurofuzzy.irsim.conventions import Car
from neurofuzzy.irsim.generate import KINDS, make_worlds
from neurofuzzy.irsim.metrics import format_summaries, run_rows, summarise, write_rows_csv
from neurofuzzy.irsim.worlds import write_worlds
from neurofuzzy.settings import add_setting_argument
from neurofuzzy.world.navigation import DEFAULT_CONFIG, RobotConfig

#: The kinds the scripted expert can plan in.
EXPERT_KINDS = ("open-circles",)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=100, help="worlds of each kind (default: %(default)s)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--kinds", nargs="+", choices=KINDS, default=list(KINDS))
    ap.add_argument("--default", metavar="CONTROLLER", help="the default train.py controller (controller.json)")
    ap.add_argument("--target", metavar="CONTROLLER", help="a train.py controller trained with the car's body and "
                    "the noisy scan (controller.json; issue 21's target)")  # fmt: skip
    ap.add_argument("--no-paper", action="store_true", help="leave the untrained Table 1 out")
    ap.add_argument("--env-step", action="store_true", help="step every world with IR-SIM's env.step (no "
                    "static fast path; slower, the same outcomes)")  # fmt: skip
    ap.add_argument("--no-expert", action="store_true", help="leave the scripted expert out")
    ap.add_argument("--law-offset", type=float, default=0.0, help="law and LiDAR ahead of the rear axle, units")
    ap.add_argument("--lag", choices=("native", "compensate"), default="native")
    # each controller is driven with each --d-obs-from given
    add_setting_argument(ap, RobotConfig, "d_obs_from", nargs="+", default=[DEFAULT_CONFIG.d_obs_from])
    add_setting_argument(ap, RobotConfig, "beyond_goal")
    ap.add_argument("--json", help="write the summaries here")
    ap.add_argument("--csv", help="write one row per world and controller here")
    ap.add_argument("--render", help="draw the default (else paper) controller's drive in the first world of the "
                    "last kind (.gif or .png)")  # fmt: skip
    a = ap.parse_args(argv)
    torch.set_num_threads(1)
    controllers = {} if a.no_paper else {"paper (untrained Table 1)": "paper"}
    if a.default:
        controllers["default train.py"] = a.default
    if a.target:
        controllers["car+scan train.py"] = a.target
    law = replace(DEFAULT_CONFIG, beyond_goal=a.beyond_goal)  # a LawPolicy keeps the config it is made with
    policies = {label: load_policy(spec, law) for label, spec in controllers.items()}
    if not a.no_expert:
        policies["scripted expert"] = load_policy("expert", law)
    car = Car(law_offset=a.law_offset)
    summaries, rows = [], []
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="bench-irsim-") as tmp:
        for kind in a.kinds:
            paths = write_worlds(make_worlds(kind, a.n, a.seed, car, DEFAULT_CONFIG), Path(tmp) / kind)
            envs = open_worlds(paths)  # made once, reset for each controller
            try:
                for (name, policy), source in product(policies.items(), a.d_obs_from):
                    if name == "scripted expert" and (kind not in EXPERT_KINDS or source != a.d_obs_from[0]):
                        continue
                    config = replace(DEFAULT_CONFIG, d_obs_from=source, beyond_goal=a.beyond_goal)
                    several = len(a.d_obs_from) > 1 and name != "scripted expert"
                    label = f"{name}, d_obs from {source}" if several else name
                    t0 = time.perf_counter()
                    draw = bool(a.render) and kind == a.kinds[-1] and name == list(controllers)[-1]
                    draw = draw and source == a.d_obs_from[-1]
                    runs = drive_many(paths, policy, config=config, lag=a.lag, fast=not a.env_step, envs=envs)
                    if draw:  # the first world again, recorded
                        from neurofuzzy.irsim.render import render_run

                        one = drive_many(paths[:1], policy, config=config, lag=a.lag, record=True,
                                         fast=not a.env_step, envs=envs[:1])  # fmt: skip
                        render_run(one[0], a.render, DEFAULT_CONFIG)
                    these = run_rows(runs, label, DEFAULT_CONFIG)
                    for r in these:
                        r["kind"] = kind
                    rows += these
                    wall = time.perf_counter() - t0
                    steps = sum(r.steps for r in runs)
                    summary = {"label": f"{kind}: {label}", "kind": kind, "controller": label, **summarise(these),
                               "wall_s": wall, "world_steps": steps}  # fmt: skip
                    summaries.append(summary)
                    print(
                        format_summaries([summary]).splitlines()[-1],
                        f"  ({wall:.0f} s, {1e3 * wall / max(steps, 1):.2f} ms per world-step)",
                        flush=True,
                    )
            finally:
                for env in envs:
                    env.end(0)
    print(f"\n{a.n} worlds of each kind, seed {a.seed}, law offset {a.law_offset}, lag {a.lag}, d_obs from "
          f"{' and '.join(a.d_obs_from)}, beyond the goal {a.beyond_goal}; "
          f"{time.perf_counter() - started:.0f} s wall, 1 thread")  # fmt: skip
    print(format_summaries(summaries))
    if a.json:
        meta = {
            "n": a.n,
            "seed": a.seed,
            "law_offset": a.law_offset,
            "lag": a.lag,
            "default": a.default,
            "target": a.target,
            "env_step": a.env_step,
            "d_obs_from": a.d_obs_from,
            "beyond_goal": a.beyond_goal,
        }
        write_text_atomic(a.json, json.dumps({"settings": meta, "summaries": summaries}, indent=2) + "\n")
    if a.csv:
        write_rows_csv(rows, a.csv)
    return 0


if __name__ == "__main__":
    sys.exit(main())
