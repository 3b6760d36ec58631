"""Jang's hybrid learning for any fuzzy layer, and a full-batch fit loop that the estimator uses.

Each epoch of ``method="hybrid"`` (Jang 1993, §IV) first solves the consequents — singletons, or the linear
coefficients of a first-order layer — by least squares for the current premises (:func:`least_squares_consequents`),
then moves the premise parameters (centres, widths, gbell slopes) one step against eq. 17's gradient
(:func:`neurofuzzy.fuzzy.gradients.eq17`). The premise step is any ``torch.optim`` optimiser by name, or
``"jang"``: :class:`NormalisedStep`, Jang's steepest descent of fixed length k, with k adapted by his two heuristic
rules (x1.1 after four decreases of the error in a row, x0.9 after two up-down oscillations).

``method="manual"`` and ``"autograd"`` step every parameter with the optimiser, the gradient coming from eq. 17
or from ``loss.backward()``.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import torch

from neurofuzzy.fuzzy.consequents import regressors, split_solution
from neurofuzzy.fuzzy.equations import weighted_loss
from neurofuzzy.fuzzy.gradients import consequent_parameters, eq17, named_parameter_groups, premise_parameters
from neurofuzzy.fuzzy.shared_layer import FuzzyLayer, constrain_
from neurofuzzy.learn.least_squares import jang_step_factor, solve_ridge

FitMethod = Literal["hybrid", "autograd", "manual"]
METHODS = ("hybrid", "autograd", "manual")


@torch.no_grad()
def least_squares_consequents(
    layer: FuzzyLayer,
    x: torch.Tensor,
    y_target: torch.Tensor,
    weights: torch.Tensor | None = None,
    ridge: float = 1e-10,
    prior: Literal["current", "zero"] = "current",
) -> tuple[torch.Tensor, torch.Tensor | None]:
    """Consequents minimising the (weighted) squared error for the layer's current premises.

    The regressors A = [w, w (x) x] (:func:`neurofuzzy.fuzzy.consequents.regressors`) go to the one ridge solver,
    :func:`neurofuzzy.learn.least_squares.solve_ridge` (lam = ridge x trace(A^T S A) / P), pulled towards the
    current consequents (``prior="current"``: a rule no sample fires keeps its consequent) or towards zero
    (``"zero"``: a ridge regression, the estimator's ``alpha``).

    Shapes: x ``(B, M)``, y_target ``(B, K)``, weights ``(B,)``. Returns ``(singletons (N, K), coefficients
    (N, M, K) or None)``.
    """
    x = layer.prepare_input(x)
    y_target = y_target.to(x).reshape(x.shape[0], layer.n_outputs)
    a = regressors(layer.firing_strengths(x), x, layer.order)  # (B, P)
    theta_now = None
    if prior == "current":
        current = [layer.singletons] + ([layer.coefficients.reshape(-1, layer.n_outputs)] if layer.order else [])
        theta_now = torch.cat(current)  # (P, K)
    theta = solve_ridge(a, y_target, ridge, theta_now, weights)
    return split_solution(theta, layer.n_rules, layer.n_inputs, layer.order)


@torch.no_grad()
def set_consequents_(layer: FuzzyLayer, singletons: torch.Tensor, coefficients: torch.Tensor | None) -> None:
    layer.singletons.copy_(singletons)
    if coefficients is not None:
        layer.coefficients.copy_(coefficients)


class NormalisedStep(torch.optim.Optimizer):
    """Jang's premise step: every parameter of the optimiser moves against the gradient by ``lr`` in total
    Euclidean length, Delta theta = -k g / ||g|| (k = ``lr``, the "step size" of MATLAB's ``anfis``)."""

    def __init__(self, params, lr: float = 0.01) -> None:
        if not lr > 0:
            raise ValueError(f"lr must be > 0, got {lr}")
        super().__init__(params, {"lr": lr})

    @torch.no_grad()
    def step(self, closure: Callable | None = None):
        for group in self.param_groups:
            grads = [p.grad for p in group["params"] if p.grad is not None]
            norm = torch.sqrt(sum(g.square().sum() for g in grads)) if grads else 0.0
            if not grads or not norm > 0:
                continue
            for p in group["params"]:
                if p.grad is not None:
                    p.sub_(p.grad * (group["lr"] / norm))
        return None


def make_optimizer(params: list[torch.nn.Parameter], name: str, lr: float) -> torch.optim.Optimizer:
    """``"jang"`` (:class:`NormalisedStep`) or any ``torch.optim`` class by name (``"Adam"``, ``"SGD"``, ...)."""
    if name.lower() == "jang":
        return NormalisedStep(params, lr=lr)
    cls = getattr(torch.optim, name, None)
    if not (isinstance(cls, type) and issubclass(cls, torch.optim.Optimizer)):
        raise ValueError(f"optimizer must be 'jang' or a torch.optim class name, got {name!r}")
    return cls(params, lr=lr)


class StepSizeRule:
    """Jang's heuristic (:func:`neurofuzzy.learn.least_squares.jang_step_factor`) on the epoch errors, applied to
    the optimiser's lr; the count restarts after each change."""

    def __init__(self, optimizer: torch.optim.Optimizer) -> None:
        self.optimizer, self.errors = optimizer, []

    def update(self, error: float) -> None:
        self.errors.append(error)
        factor = jang_step_factor(self.errors)
        if factor is None:
            return
        for group in self.optimizer.param_groups:
            group["lr"] *= factor
        self.errors = [error]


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
    ridge: float = 1e-10,
    prior: Literal["current", "zero"] = "current",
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
    :func:`least_squares_consequents`. ``target_scale`` ``(K,)``
    multiplies the errors in the reported RMSEs (to report them in the raw target's unit). ``callback(epoch,
    layer)`` is called after every epoch's least squares (epoch 0: before any premise step).

    Raises:
        FloatingPointError: the loss or a parameter became non-finite (a step size far too large), naming the epoch.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    groups = premise_parameters(layer) if method == "hybrid" else named_parameter_groups(layer)
    opt = make_optimizer(list(groups.values()), optimizer, lr)
    rule = StepSizeRule(opt) if step_adaptation else None
    y = y.to(layer.singletons)
    result, best = FitResult(), (math.inf, None)
    for epoch in range(epochs + 1):
        if method == "hybrid":
            try:
                set_consequents_(layer, *least_squares_consequents(layer, x, y, weights, ridge, prior))
            except FloatingPointError as error:
                raise FloatingPointError(f"epoch {epoch}: {error} ({_suspect(method, optimizer, lr)})") from None
        with torch.no_grad():  # one forward for the loss and the RMSE
            pred = layer(x)
            loss = float(weighted_loss(pred, y, weights))
            err = pred - y if target_scale is None else (pred - y) * target_scale
        if not math.isfinite(loss):
            raise FloatingPointError(f"epoch {epoch}: the loss became {loss} ({_suspect(method, optimizer, lr)})")
        record = {"epoch": epoch, "loss": loss, "rmse": float(err.square().mean().sqrt())}
        if x_val is not None and len(x_val):
            record["val_rmse"] = rmse(layer, x_val, y_val, target_scale)
        result.history.append(record)
        if callback is not None:
            callback(epoch, layer)
        if "val_rmse" in record and record["val_rmse"] < best[0]:
            best = (record["val_rmse"], copy.deepcopy(layer.state_dict()))
            result.best_epoch = epoch
        elif "val_rmse" not in record:
            result.best_epoch = epoch  # without validation: the last epoch
        if epoch == epochs or (patience is not None and "val_rmse" in record and epoch - result.best_epoch >= patience):
            break
        if rule is not None:
            rule.update(loss)
        _write_gradients(layer, x, y, weights, method, groups)
        opt.step()
        constrain_(layer)
        if not all(bool(p.isfinite().all()) for p in groups.values()):
            raise FloatingPointError(f"epoch {epoch + 1}: a step made the parameters non-finite "
                                     f"({_suspect(method, optimizer, lr)})")  # fmt: skip
    if best[1] is not None:
        layer.load_state_dict(best[1])
    return result


def _suspect(method: str, optimizer: str, lr: float) -> str:
    return f"{optimizer} with lr {lr:g} too large?" if method != "manual" else f"lr {lr:g} too large?"


def _write_gradients(layer, x, y, weights, method, groups) -> None:
    if method == "autograd":
        opt_params = list(groups.values())
        for p in opt_params:
            p.grad = None
        weighted_loss(layer(x), y, weights).backward()
        return
    grads = eq17(layer, x, y, weights)
    for name, p in groups.items():
        p.grad = grads[name]


__all__ = [
    "FitResult",
    "NormalisedStep",
    "StepSizeRule",
    "consequent_parameters",
    "fit_layer",
    "least_squares_consequents",
    "make_optimizer",
    "set_consequents_",
]
