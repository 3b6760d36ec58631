"""Demonstrator benchmark (issue 19): the default pipeline trained on other demonstrators' drives.

    python bench/bench_demonstrators.py                                   # the full table (hours on 2 cores)
    python bench/bench_demonstrators.py --who far-side,keyboard --seeds 0 --modes expert --out /tmp/bench

For every demonstrator (:mod:`neurofuzzy.world.demonstrators`), seed and mode, 30 drives of the demonstrator
(seeded choice of training scenarios) are recorded, ``train.py`` runs on them with that seed and its default
settings (mode ``expert``: the scripted expert in the loop, 10 aggregation rounds; mode ``none``:
``--aggregate 0 --tune cmaes``, no expert), and the kept controller drives the **test** suites (one obstacle,
cluttered, stress; reporting only, nothing is chosen on them): success, collisions, timeouts, SPL and the
worst clearance per suite, the theta_obs and d_obs coverage, the validation range over the rounds, the kept
controller's validation collisions (``metrics.json``'s ``validation``) and the run's time. Prints a markdown table
(the README's) and writes ``results.json`` and one interpretability figure per run (``<who>-s<seed>-<mode>.png``,
:func:`neurofuzzy.views.controller_plots.plot_interpretability`) into ``--out``. Threads are pinned (``--threads``,
default 1); runs are sequential.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import sys
import time
from pathlib import Path

import torch

from neurofuzzy.atomic import write_text_atomic
from neurofuzzy.fuzzy.controller_file import load_controller
from neurofuzzy.fuzzy.interpretability import interpretability_report
from neurofuzzy.world.demonstrators import DEMONSTRATORS, demonstrate
from neurofuzzy.world.evaluation import evaluate_controller
from neurofuzzy.world.navigation import DEFAULT_CONFIG
from neurofuzzy.world.scenarios import SCENARIO_DIR, load_scenarios

DEFAULT_WHO = "expert-1.5,expert-2,expert-3,far-side,human,keyboard,car-35"
TEST_SUITES = {"one": "test.csv", "cluttered": "cluttered-test.csv", "stress": "stress-test.csv"}
MODES = {"expert": [], "none": ["--aggregate", "0", "--tune", "cmaes"]}


def train(data: Path, out: Path, seed: int, mode: str, threads: int, extra: list[str]) -> tuple[int, float]:
    """``train.py`` on ``data`` (its log kept in ``out/train.log``); returns the exit code and the wall time."""
    from neurofuzzy.train import main

    args = ["--data", str(data), "--out", str(out), "--seed", str(seed), "--threads", str(threads),
            "--no-tensorboard", *MODES[mode], *extra]  # fmt: skip
    start = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        code = main(args)
    return code, time.perf_counter() - start


def test_figures(controller_path: Path) -> dict[str, dict[str, float]]:
    layer = load_controller(controller_path).double()
    figures = {}
    for name, file in TEST_SUITES.items():
        m = evaluate_controller(layer, load_scenarios(SCENARIO_DIR / file).to(dtype=torch.float64), DEFAULT_CONFIG)
        figures[name] = {k: m[k] for k in ("success_rate", "collision_rate", "timeout_rate", "spl", "min_clearance")}
    report = interpretability_report(layer)
    figures["coverage"] = {k: v["coverage"] for k, v in report["inputs"].items()}
    return figures


def figure(controller_path: Path, png: Path, title: str) -> None:
    from neurofuzzy.views.controller_plots import plot_interpretability

    fig = plot_interpretability({title: load_controller(controller_path)})
    fig.savefig(png, dpi=60)


HEADER = (
    "| demonstrator | seed | expert | one obstacle: success / coll. / timeout % / SPL / worst clear. | cluttered "
    "| stress | coverage θ / d | validation over rounds % | kept: validation collisions | s |\n"
    "|---|---|---|---|---|---|---|---|---|---|"
)


COLUMNS = HEADER.splitlines()[0].count("|") - 1


def row(r: dict) -> str:
    cells = [r["who"], str(r["seed"]), r["mode"]]
    if r.get("error"):
        return "| " + " | ".join(cells) + f" | failed: {r['error']} |" + " |" * (COLUMNS - len(cells) - 1)
    for suite in TEST_SUITES:
        f = r["test"][suite]
        cells.append(f"{100 * f['success_rate']:.1f} / {100 * f['collision_rate']:.1f} / {100 * f['timeout_rate']:.1f}"
                     f" / {f['spl']:.3f} / {f['min_clearance']:.2f}")  # fmt: skip
    cov = r["test"]["coverage"]
    cells.append(f"{cov['theta_obs']:.2f} / {cov['d_obs']:.2f}")
    rounds = r.get("validation_range")
    cells.append(f"{100 * rounds[0]:.1f}–{100 * rounds[1]:.1f}" if rounds else "–")
    kept = r.get("validation")
    cells.append(f"{kept['collisions']} of {kept['scenarios']}" if kept else "–")
    cells.append(f"{r['wall_s']:.0f}")
    return "| " + " | ".join(cells) + " |"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python bench/bench_demonstrators.py", description=__doc__.split("\n")[0])
    ap.add_argument("--who", default=DEFAULT_WHO, help=f"demonstrators, comma-separated (default {DEFAULT_WHO})")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--modes", default="expert,none", help="expert (aggregation) and/or none (--tune cmaes)")
    ap.add_argument("--count", type=int, default=30, help="drives per demonstrator")
    ap.add_argument("--out", default="runs/bench-demonstrators")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--train-args", default="", help="extra train.py options for every run (space-separated)")
    a = ap.parse_args(argv)
    torch.set_num_threads(a.threads)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    results = []
    print(HEADER, flush=True)
    for who in a.who.split(","):
        if who not in DEMONSTRATORS:
            ap.error(f"--who: unknown demonstrator {who!r} (known: {', '.join(DEMONSTRATORS)})")
        for seed in (int(s) for s in a.seeds.split(",")):
            data = out / f"drives-{who}-s{seed}"
            if not data.is_dir():
                demonstrate(who, a.count, seed, data)
            for mode in a.modes.split(","):
                name = f"{who}-s{seed}-{mode}"
                run = out / name
                r = {"who": who, "seed": seed, "mode": mode, "run": str(run), "train_args": a.train_args}
                code, wall = train(data, run, seed, mode, a.threads, a.train_args.split())
                r.update(exit_code=code, wall_s=wall)
                if not (run / "controller.json").is_file():
                    r["error"] = f"train.py exit {code}"
                else:
                    metrics = json.loads((run / "metrics.json").read_text())
                    success = [m["success_rate"] for m in metrics["rounds"]]
                    r["validation_range"] = [min(success), max(success)] if len(success) > 1 else None
                    r["validation"] = metrics.get("validation")
                    r["test"] = test_figures(run / "controller.json")
                    figure(run / "controller.json", out / f"{name}.png", name)
                results.append(r)
                print(row(r), flush=True)
                write_text_atomic(out / "results.json", json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
