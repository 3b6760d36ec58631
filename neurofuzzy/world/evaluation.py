"""Closed-loop evaluation of repulsive controllers on a scenario suite (the logic behind ``evaluate.py``).

Anything :func:`run_controller` takes can be a row: a repulsive controller ``(B, 2) -> (B, 1)`` driven through
the navigation law, or the :class:`~neurofuzzy.world.expert.ScriptedExpert` (which steers itself).
:func:`per_scenario_rows` gives one row per scenario (``id, outcome, steps, path_length, l_opt,
min_clearance``) and :func:`write_per_scenario_csv` writes them.
"""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Sequence

import torch

from neurofuzzy.atomic import atomic_path, write_text_atomic
from neurofuzzy.fuzzy.layer import TSFuzzyLayer, compute_dtype
from neurofuzzy.fuzzy.shared_layer import SharedTermLayer
from neurofuzzy.world.expert import ScriptedExpert
from neurofuzzy.world.metrics import METRIC_KEYS, optimal_lengths, suite_metrics
from neurofuzzy.world.navigation import DEFAULT_CONFIG, RepulsiveController, RobotConfig
from neurofuzzy.world.scenarios import Scenarios
from neurofuzzy.world.simulator import Outcome, SimulationResult, simulate

#: Columns of :func:`per_scenario_rows`.
PER_SCENARIO_COLUMNS = ("id", "outcome", "steps", "path_length", "l_opt", "min_clearance")


def _dtype_of(controller: RepulsiveController) -> torch.dtype | None:
    params = getattr(controller, "parameters", None)
    if params is None:
        return None
    first = next(iter(params()), None)
    return None if first is None else first.dtype


def run_controller(
    controller: RepulsiveController,
    scenarios: Scenarios,
    config: RobotConfig = DEFAULT_CONFIG,
    record: bool = False,
    fused: bool = True,
    threads: int | None = None,
) -> SimulationResult:
    """Simulate ``scenarios`` with ``controller``, in the controller's dtype (float32 for a float16 / bfloat16
    layer) and on its device when it is an ``nn.Module`` (otherwise in the scenarios' own). A plain
    :class:`TSFuzzyLayer` or :class:`SharedTermLayer` runs through :meth:`TSFuzzyLayer.infer` (the fast
    inference-only path, as :meth:`~TSFuzzyLayer.frozen_infer`) unless ``fused=False``; ``threads`` as in
    :func:`simulate`. A :class:`~neurofuzzy.world.expert.ScriptedExpert` is run as its own steering policy (in
    the scenarios' dtype; ``config`` is the robot it drives)."""
    if isinstance(controller, ScriptedExpert):
        return simulate(scenarios, steering=controller.steering, config=config, record=record, threads=threads)
    dtype = _dtype_of(controller)
    if dtype is not None:  # a float16 / bfloat16 layer computes in float32: so does the robot it drives
        device = next(iter(controller.parameters())).device  # type: ignore[union-attr]
        scenarios = scenarios.to(device=device, dtype=compute_dtype(dtype))
    if fused and type(controller) in (TSFuzzyLayer, SharedTermLayer):
        controller = controller.frozen_infer()  # infer, its parameter terms computed once for the whole drive
    return simulate(scenarios, controller, config=config, record=record, threads=threads)


def evaluate_controller(
    controller: RepulsiveController, scenarios: Scenarios, config: RobotConfig = DEFAULT_CONFIG
) -> dict[str, float | int | None]:
    """The metrics of docs/design.md §5 (:func:`neurofuzzy.world.metrics.suite_metrics`) of ``controller`` on a
    suite."""
    result = run_controller(controller, scenarios, config)
    return suite_metrics(result, scenarios, config)


def per_scenario_rows(
    result: SimulationResult, scenarios: Scenarios, config: RobotConfig = DEFAULT_CONFIG
) -> list[dict[str, object]]:
    """One dict per scenario: ``id``, ``outcome`` (goal / collision / timeout), ``steps``, ``path_length``
    (units), ``l_opt`` (units, the shortest collision-free path), ``min_clearance`` (units)."""
    l_opt = optimal_lengths(scenarios.to("cpu", torch.float64), config).tolist()
    outcome = [Outcome(int(o)).name.lower() for o in result.outcome.to("cpu")]
    steps = result.steps.to("cpu").tolist()
    length = result.path_length.to("cpu", torch.float64).tolist()
    clearance = result.min_clearance.to("cpu", torch.float64).tolist()
    return [
        dict(zip(PER_SCENARIO_COLUMNS, row, strict=True))
        for row in zip(scenarios.ids, outcome, steps, length, l_opt, clearance, strict=True)
    ]


def write_per_scenario_csv(rows: Sequence[dict], path: str | os.PathLike) -> None:
    """Write :func:`per_scenario_rows` (with a leading ``controller`` column when the rows have one), atomically."""
    columns = (("controller",) if rows and "controller" in rows[0] else ()) + PER_SCENARIO_COLUMNS
    with atomic_path(path) as tmp, open(tmp, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=columns, lineterminator="\n", extrasaction="ignore")
        w.writeheader()
        for row in rows:
            w.writerow({k: repr(v) if isinstance(v, float) else v for k, v in row.items()})


#: Column headings and formats of :func:`format_table`.
_COLUMNS = {
    "n": ("n", "{:d}"),
    "success_rate": ("success", "{:.1%}"),
    "collision_rate": ("collision", "{:.1%}"),
    "timeout_rate": ("timeout", "{:.1%}"),
    "mean_path_ratio": ("path ratio", "{:.3f}"),
    "spl": ("SPL", "{:.3f}"),
    "min_clearance": ("min clear", "{:.2f}"),
    "mean_clearance": ("mean clear", "{:.2f}"),
    "steering_effort": ("effort deg", "{:.2f}"),
}


def format_table(rows: Sequence[dict]) -> str:
    """A plain-text table, one row per metrics dict (its ``controller`` key names the row)."""
    head = ["controller"] + [_COLUMNS[k][0] for k in METRIC_KEYS]
    body = []
    for row in rows:
        cells = [str(row.get("controller", ""))]
        for k in METRIC_KEYS:
            v = row.get(k)
            cells.append("-" if v is None else _COLUMNS[k][1].format(v))
        body.append(cells)
    widths = [max(len(r[i]) for r in [head, *body]) for i in range(len(head))]
    lines = [
        "  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths, strict=True)))
        for r in [head, *body]
    ]
    return "\n".join([lines[0], "  ".join("-" * w for w in widths), *lines[1:]])


def write_metrics_json(rows: Sequence[dict], path: str | os.PathLike) -> None:
    """One object for a single controller, a list (each with ``controller``) for several; atomic."""
    doc = rows[0] if len(rows) == 1 else list(rows)
    write_text_atomic(path, json.dumps(doc, indent=2) + "\n")
