"""What a finished run reports: its summary table, the scalars for TensorBoard, JSON-ready metrics."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import torch

from neurofuzzy.world.evaluation import format_table


def _non_finite_entries(parameters: Mapping[str, torch.Tensor]) -> list[str]:
    """The names of the parameters holding a non-finite value."""
    return [k for k, v in parameters.items() if not bool(torch.isfinite(v).all())]


def _smaller(value: float, default: float) -> str:
    """An example of a smaller step size: the default where the value is far above it, else a tenth."""
    if not value > 0:
        return "X"
    return f"{default:g}" if 0 < default < value / 10 else f"{value / 10:g}"


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _final_scalars(metrics: dict[str, Any]) -> dict[str, float]:
    out = {}
    for when in ("before", "after"):
        out[f"{when}/imitation_rmse_deg"] = metrics[when]["imitation_rmse_deg"]
        for k, v in metrics[when]["closed_loop"].items():
            if _is_number(v):
                out[f"{when}/{k}"] = float(v)
    return out


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def summary_table(metrics: dict[str, Any]) -> str:
    """The end-of-run table: imitation RMSE and the closed-loop metrics, before and after training."""
    rows = []
    for when in ("before", "after"):
        row = dict(metrics[when]["closed_loop"])
        row["controller"] = f"{when} (RMSE {metrics[when]['imitation_rmse_deg']:.2f} deg)"
        rows.append(row)
    return format_table(rows)


def _round_key(metrics: dict[str, Any], clearance_target: float) -> list[float]:
    """Ordering of rounds on the validation suite: fewer collisions, then more successes, then the smallest
    clearance over the suite up to ``clearance_target`` (units), then higher SPL."""
    clearance = metrics["min_clearance"] if metrics["min_clearance"] is not None else -math.inf
    return [-metrics["collision_rate"], metrics["success_rate"], min(clearance, clearance_target), metrics["spl"]]
