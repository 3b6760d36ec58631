"""Our metrics for IR-SIM runs: one row per world, a summary per suite, and the per-world CSV.

==========================  =====  ==========================================================================
column                      unit   meaning
==========================  =====  ==========================================================================
``world``                   --     the world file's name
``controller``              --     what drove it
``outcome``                 --     goal / collision / timeout (:mod:`neurofuzzy.irsim.bridge`)
``steps``                   steps  steps taken (time = steps * dt)
``path_length``             units  distance the law's point travelled
``straight``                units  straight start-goal distance
``path_ratio``              1      path_length / straight
``l_opt``                   units  shortest collision-free path of the point among the world's discs (our
                                   tangent graph, :func:`neurofuzzy.world.metrics.optimal_lengths`); empty
                                   where the world has other obstacles
``path_ratio_opt``          1      path_length / l_opt (empty without l_opt)
``min_clearance``           units  smallest distance from the body (IR-SIM's footprint) to any obstacle
``steering_effort``         deg    mean abs steering angle applied
``hit``                     --     a collision's ``KIND/PART``: circle, polygon, wall or pedestrian, and the
                                   body's front (its last 0.5 units), side or rear (behind the rear axle)
==========================  =====  ==========================================================================

The summary (:func:`summarise`): ``n``, ``success_rate``, ``collision_rate``, ``timeout_rate``,
``mean_path_ratio`` and ``mean_path_ratio_opt`` (over successes), ``worst_clearance`` (the smallest
``min_clearance`` of the successful runs: how close a safe drive came; a collision is 0), ``mean_clearance`` and
``steering_effort`` (means over all runs).
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Sequence

import torch

from neurofuzzy.atomic import atomic_path
from neurofuzzy.irsim.bridge import IrsimRun
from neurofuzzy.world.metrics import optimal_lengths
from neurofuzzy.world.navigation import DEFAULT_CONFIG, RobotConfig
from neurofuzzy.world.scenarios import Scenarios

#: Columns of :func:`run_rows` and the per-world CSV.
RUN_COLUMNS = ("world", "controller", "outcome", "steps", "path_length", "straight", "path_ratio", "l_opt",
               "path_ratio_opt", "min_clearance", "steering_effort", "hit")  # fmt: skip
#: Keys of :func:`summarise`.
SUMMARY_KEYS = ("n", "success_rate", "collision_rate", "timeout_rate", "mean_path_ratio", "mean_path_ratio_opt",
                "worst_clearance", "mean_clearance", "steering_effort")  # fmt: skip


def l_opt(run: IrsimRun, config: RobotConfig = DEFAULT_CONFIG) -> float | None:
    """The world's L_opt (units) where our planner computes it (static discs), else None."""
    if run.discs is None or len(run.discs) == 0:
        return None
    d = run.discs.to(torch.float64)
    one = lambda v: torch.tensor([float(v)], dtype=torch.float64)  # noqa: E731
    extra = d[1:].unsqueeze(0) if len(d) > 1 else None
    s = Scenarios(one(run.start[0]), one(run.start[1]), one(run.start[2]), one(run.goal[0]), one(run.goal[1]),
                  d[:1, 0], d[:1, 1], d[:1, 2], ["w"], extra)  # fmt: skip
    return float(optimal_lengths(s, config)[0])


def run_rows(runs: Sequence[IrsimRun], controller: str, config: RobotConfig = DEFAULT_CONFIG) -> list[dict]:
    """One dict per run with :data:`RUN_COLUMNS`."""
    rows = []
    for r in runs:
        opt = l_opt(r, config)
        rows.append({"world": r.world, "controller": controller, "outcome": r.outcome, "steps": r.steps,
                     "path_length": r.path_length, "straight": r.straight,
                     "path_ratio": r.path_length / r.straight if r.straight > 0 else None, "l_opt": opt,
                     "path_ratio_opt": r.path_length / opt if opt else None, "min_clearance": r.min_clearance,
                     "steering_effort": r.steering_effort, "hit": r.hit})  # fmt: skip
    return rows


def _mean(values: list) -> float | None:
    values = [v for v in values if v is not None and math.isfinite(v)]
    return sum(values) / len(values) if values else None


def summarise(rows: Sequence[dict]) -> dict[str, float | int | None]:
    """The suite's summary (see the module docstring) from :func:`run_rows`."""
    n = len(rows)
    if n == 0:
        raise ValueError("summarise: no runs")
    ok = [r for r in rows if r["outcome"] == "goal"]
    return {
        "n": n,
        "success_rate": len(ok) / n,
        "collision_rate": sum(r["outcome"] == "collision" for r in rows) / n,
        "timeout_rate": sum(r["outcome"] == "timeout" for r in rows) / n,
        "mean_path_ratio": _mean([r["path_ratio"] for r in ok]),
        "mean_path_ratio_opt": _mean([r["path_ratio_opt"] for r in ok]),
        "worst_clearance": min((r["min_clearance"] for r in ok), default=None),
        "mean_clearance": _mean([r["min_clearance"] for r in rows]),
        "steering_effort": _mean([r["steering_effort"] for r in rows]),
    }


def write_rows_csv(rows: Sequence[dict], path: str | os.PathLike) -> None:
    """The per-world CSV (:data:`RUN_COLUMNS`, empty cells for None), atomically."""
    with atomic_path(path) as tmp, open(tmp, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=RUN_COLUMNS, lineterminator="\n", extrasaction="ignore")
        w.writeheader()
        for row in rows:
            w.writerow({k: "" if v is None else repr(v) if isinstance(v, float) else v for k, v in row.items()})


_FORMATS = {"n": ("n", "{:d}"), "success_rate": ("success", "{:.1%}"), "collision_rate": ("collision", "{:.1%}"),
            "timeout_rate": ("timeout", "{:.1%}"), "mean_path_ratio": ("ratio/straight", "{:.3f}"),
            "mean_path_ratio_opt": ("ratio/L_opt", "{:.3f}"), "worst_clearance": ("worst clear", "{:.2f}"),
            "mean_clearance": ("mean clear", "{:.2f}"), "steering_effort": ("effort deg", "{:.2f}")}  # fmt: skip


def format_summaries(rows: Sequence[dict]) -> str:
    """A plain-text table, one line per summary dict (its ``label`` names the line)."""
    head = ["", *(_FORMATS[k][0] for k in SUMMARY_KEYS)]
    body = [[str(r.get("label", "")), *("-" if r.get(k) is None else _FORMATS[k][1].format(r[k]) for k in SUMMARY_KEYS)]
            for r in rows]  # fmt: skip
    widths = [max(len(x[i]) for x in [head, *body]) for i in range(len(head))]
    lines = ["  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(x, widths, strict=True)))
             for x in [head, *body]]  # fmt: skip
    return "\n".join([lines[0], "  ".join("-" * w for w in widths), *lines[1:]])
