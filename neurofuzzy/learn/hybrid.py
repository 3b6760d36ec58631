"""The estimator's keyword entry to the one trainer: :func:`fit_layer` fits any fuzzy layer on the full batch.

Each epoch of ``method="hybrid"`` (Jang 1993, §IV) solves the consequents — singletons, or the linear coefficients
of a first-order layer — by least squares for the current premises
(:func:`neurofuzzy.learn.least_squares.least_squares_consequents`), then moves the premise parameters (centres,
widths, gbell slopes) one step against eq. 17's gradient. The premise step is any ``torch.optim`` optimiser by
name, or ``"jang"``: Jang's steepest descent of fixed length k (:class:`neurofuzzy.learn.optimizers.NormalisedStep`),
with k adapted by his two heuristic rules. ``method="manual"`` and ``"autograd"`` step every parameter with the
optimiser, the gradient coming from eq. 17 or from ``loss.backward()``.

All of it is :class:`neurofuzzy.learn.training.Trainer` (the loop of ``train.py``) with one batch of every row (the full
batch) and the estimator's :class:`~neurofuzzy.learn.training.FitOptions`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import torch

from neurofuzzy.fuzzy.shared_layer import FuzzyLayer
from neurofuzzy.learn.least_squares import Prior
from neurofuzzy.learn.training import METHODS, FitOptions, Method, NumericalError, TrainConfig, Trainer, TrainingData

FitMethod = Method


@dataclass
class FitResult:
    """What :func:`fit_layer` did: per-epoch ``history`` (``loss`` = weighted V on the training rows, ``rmse`` and
    ``val_rmse``, in the target's unit), and the epoch whose parameters the layer kept."""

    history: list[dict[str, float]] = field(default_factory=list)
    best_epoch: int = 0


@torch.no_grad()
def rmse(layer: FuzzyLayer, x: torch.Tensor, y: torch.Tensor, scale: torch.Tensor | None = None) -> float:
    """Root mean squared error over samples and outputs, each output's error multiplied by ``scale`` ``(K,)``."""
    err = layer(x) - y.to(layer.singletons)
    return float((err if scale is None else err * scale).square().mean().sqrt())


class _EpochCallback:
    def __init__(self, callback: Callable[[int, FuzzyLayer], None]) -> None:
        self.callback = callback

    def on_epoch_end(self, epoch: int, layer: FuzzyLayer, scalars: dict[str, float]) -> None:
        self.callback(epoch, layer)


def fit_layer(
    layer: FuzzyLayer,
    x: torch.Tensor,
    y: torch.Tensor,
    *,
    method: FitMethod = "hybrid",
    epochs: int = 100,
    optimizer: str = "Adam",
    lr: float = 0.01,
    step_adaptation: bool = False,
    weights: torch.Tensor | None = None,
    x_val: torch.Tensor | None = None,
    y_val: torch.Tensor | None = None,
    ridge: float = TrainConfig.ridge,
    prior: Prior = "current",
    patience: int | None = None,
    target_scale: torch.Tensor | None = None,
    callback: Callable[[int, FuzzyLayer], None] | None = None,
) -> FitResult:
    """Fit ``layer`` in place on the full batch ``x`` ``(B, M)``, ``y`` ``(B, K)``.

    ``hybrid``: least-squares consequents, then one optimiser step of the premises (eq. 17), every epoch; a last
    least-squares solve after the final step. ``manual`` / ``autograd``: one optimiser step of every parameter per
    epoch, gradients by eq. 17 / autograd. With validation rows the layer keeps the parameters of the epoch with the
    lowest validation RMSE (MATLAB's checking data), otherwise those of the last epoch; with ``patience`` the fit
    stops after that many epochs without a lower validation RMSE. ``ridge`` and ``prior`` are those of
    :func:`~neurofuzzy.learn.least_squares.least_squares_consequents` (the trainer's ``ridge`` by default).
    ``target_scale`` ``(K,)`` multiplies the errors in the reported RMSEs (to report them in the raw target's
    unit). ``callback(epoch, layer)`` is called after every epoch's least squares (epoch 0: before any step).

    Raises:
        FloatingPointError: the loss or a parameter became non-finite (a step size far too large), naming the epoch.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    config = TrainConfig(method=method, epochs=max(epochs, 1), batch_size=max(len(x), 1), lr=lr, optimizer=optimizer,
                         step_adaptation=step_adaptation, patience=patience or 0, ridge=ridge)  # fmt: skip
    has_val = x_val is not None and len(x_val) > 0
    options = FitOptions(manual_optimizer=True, prior=prior, solve_before_evaluation=True, initial_evaluation=True,
                         select_on="rmse", keep_last_without_validation=True, output_scale=target_scale)  # fmt: skip
    trainer = Trainer(layer, config, [_EpochCallback(callback)] if callback else [], options=options)
    train = TrainingData(x, y.to(layer.singletons).reshape(len(x), -1), weights, check=False)
    val = TrainingData(x_val, y_val.reshape(len(x_val), -1), check=False) if has_val else None
    try:
        state = trainer.fit(train, val, epochs=epochs)
    except NumericalError as error:
        raise FloatingPointError(f"{error} ({_suspect(method, optimizer, lr)})") from None
    return FitResult([_record(h, has_val) for h in state.history], max(state.best_epoch, 0))


def _record(scalars: dict[str, Any], has_val: bool) -> dict[str, float]:
    """The trainer's epoch scalars as the estimator's ``history_`` rows."""
    record = {"epoch": scalars["epoch"], "loss": scalars["loss/train"], "rmse": scalars["rmse_deg/train"]}
    if has_val:
        record["val_rmse"] = scalars["rmse_deg/val"]
    return record


def _suspect(method: str, optimizer: str, lr: float) -> str:
    return f"{optimizer} with lr {lr:g} too large?" if method != "manual" else f"lr {lr:g} too large?"


__all__ = ["FitResult", "fit_layer", "rmse"]
