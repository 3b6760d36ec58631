"""The one ridge least-squares solver of the hybrid rule (robot trainer and estimator), and Jang's step-size rule.

:func:`least_squares_consequents` is what the trainer calls each hybrid epoch (:mod:`neurofuzzy.learn.training`);
:func:`solve_ridge` is the solver under it, also used by the estimator to re-solve on every row.

Ridge definition (used everywhere a consequent is solved): for regressors A ``(B, P)``, targets Y ``(B, K)``,
sample weights S and a prior theta_0 ``(P, K)``,

    theta = argmin ||S^(1/2) (A theta - Y)||^2 + lam ||theta - theta_0||^2,   lam = ridge x trace(A^T S A) / P,

i.e. ``ridge`` is relative to the mean squared (weighted) column norm of A, so it means the same for any row count
and any scale of the firing strengths. theta_0 is the current consequents (a rule no sample fires keeps its value:
the robot trainer's and hybrid's stabilising ridge) or zero (the estimator's ``alpha``, a ridge regression that
shrinks the consequents).
"""

from __future__ import annotations

import math
from typing import Literal

import torch

from neurofuzzy.fuzzy.consequents import regressors, split_solution
from neurofuzzy.fuzzy.shared_layer import FuzzyLayer

#: Where the ridge pulls the consequents: ``"current"`` (the layer's own: a rule no sample fires keeps its value)
#: or ``"zero"`` (a ridge regression that shrinks them: the estimator's ``alpha``).
Prior = Literal["current", "zero"]


def ridge_lambda(a: torch.Tensor, ridge: float) -> float:
    """lam = ridge x trace(A^T A) / P for the (already weighted) regressors ``a`` ``(B, P)``, plus the dtype's
    smallest normal number so the system is never singular."""
    return ridge * float(a.square().sum()) / a.shape[1] + torch.finfo(a.dtype).tiny


@torch.no_grad()
def solve_ridge(
    a: torch.Tensor,
    y: torch.Tensor,
    ridge: float,
    prior: torch.Tensor | None = None,
    weights: torch.Tensor | None = None,
) -> torch.Tensor:
    """The ridge minimiser of the module docstring: ``a`` ``(B, P)``, ``y`` ``(B, K)``, ``prior`` ``(P, K)`` (None:
    zero), ``weights`` ``(B,)`` (>= 0). Returns theta ``(P, K)``.

    With P <= B one least-squares problem on the stacked system [S^(1/2) A; sqrt(lam) I] (no normal equations,
    whose condition number is squared); with more unknowns than rows the same minimiser from the (B, B) dual
    system theta_0 + A^T (A A^T + lam I)^-1 (Y - A theta_0). With ``ridge > 0`` the stacked system has full
    column rank, so it is solved by plain QR (LAPACK ``gels``): the CPU default, column-pivoted ``gelsy``, returns
    results that differ in the last bits from one call to the next on the same input with torch's MKL, which made
    a training run's bits depend on chance. With ``ridge = 0`` (a rank-deficient A possible) ``gelsy`` stays.

    Raises:
        FloatingPointError: ``a`` is not finite (LAPACK would fail with an internal error).
    """
    if not bool(a.isfinite().all()):
        raise FloatingPointError("the least-squares regressors (firing strengths) are not finite: the premise is "
                                 "degenerate")  # fmt: skip
    y = y.to(a)
    if weights is not None:
        root = weights.to(a).clamp_min(0).sqrt().unsqueeze(1)
        a, y = a * root, y * root
    n_rows, n_cols = a.shape
    theta_0 = torch.zeros(n_cols, y.shape[1], dtype=a.dtype, device=a.device) if prior is None else prior.to(a)
    lam = ridge_lambda(a, ridge)
    if n_cols <= n_rows:
        eye = torch.eye(n_cols, dtype=a.dtype, device=a.device)
        stacked_a = torch.cat([a, math.sqrt(lam) * eye])
        stacked_y = torch.cat([y, math.sqrt(lam) * theta_0])
        driver = "gels" if ridge > 0 else None
        return torch.linalg.lstsq(stacked_a, stacked_y, driver=driver).solution
    gram = a @ a.T + lam * torch.eye(n_rows, dtype=a.dtype, device=a.device)
    return theta_0 + a.T @ torch.linalg.solve(gram, y - a @ theta_0)


def jang_step_factor(errors: list[float]) -> float | None:
    """Jang's step-size heuristic on the errors since the last change: 1.1 after four decreases in a row, 0.9
    after two up-down oscillations, else None (no change; the caller restarts its list after a change)."""
    if len(errors) < 5:
        return None
    d = [b - a for a, b in zip(errors[-5:-1], errors[-4:], strict=True)]
    if all(v < 0 for v in d):
        return 1.1
    if d[0] > 0 > d[1] and d[2] > 0 > d[3]:
        return 0.9
    return None


@torch.no_grad()
def least_squares_consequents(
    layer: FuzzyLayer,
    x: torch.Tensor,
    y_target: torch.Tensor,
    weights: torch.Tensor | None,
    ridge: float,
    prior: Prior = "current",
) -> tuple[torch.Tensor, torch.Tensor | None]:
    """Consequents minimising the (weighted) squared error for the layer's current premises.

    The regressors A = [w, w (x) x] (:func:`neurofuzzy.fuzzy.consequents.regressors`; for a zero-order layer the
    normalised firing strengths w) go to :func:`solve_ridge` with the module's ridge definition, pulled towards
    ``prior``. Shapes: x ``(B, M)``, y_target ``(B, K)``, weights ``(B,)`` or None. Returns ``(singletons (N, K),
    coefficients (N, M, K) or None)``.

    Raises:
        FloatingPointError: the firing strengths are not finite (:func:`solve_ridge`).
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
    """Copy solved consequents (:func:`least_squares_consequents`) into the layer, in place."""
    layer.singletons.copy_(singletons)
    if coefficients is not None:
        layer.coefficients.copy_(coefficients)
