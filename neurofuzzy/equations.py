"""The paper's learning rule: the gradients of eq. 17 and the updates of eq. 14–16, without autograd.

For the loss V = (1/B) sum_b w_b * 1/2 sum_k (y_bk - y_dbk)^2 (sample weights w_b default to 1, then V is the
mean of design.md §1), with normalised firing strengths phi_bn = u_bn / sum_n u_bn, eq. 17 reads

    dV/dc_nk = (1/B) sum_b w_b (y_bk - y_dbk) phi_bn
    dV/da_nm = (1/B) sum_b w_b phi_bn g_bn (x_bm - a_nm) / b_nm^2
    dV/db_nm = (1/B) sum_b w_b phi_bn g_bn (x_bm - a_nm)^2 / b_nm^3,   g_bn = sum_k (y_bk - y_dbk)(c_nk - y_bk)

and eq. 14–16 step every parameter against its gradient with the learning rates Gamma_a, Gamma_b, Gamma_c.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from neurofuzzy.layer import TSFuzzyLayer


@dataclass(frozen=True)
class LearningRates:
    """Gamma_a, Gamma_b, Gamma_c of eq. 14–16 (centres, widths, singletons)."""

    centres: float = 0.05
    widths: float = 0.02
    singletons: float = 0.5


def weighted_loss(y: torch.Tensor, y_target: torch.Tensor, weights: torch.Tensor | None = None) -> torch.Tensor:
    """V = mean over the batch of w_b * 1/2 sum_k (y_bk - y_dbk)^2. Shapes ``(B, K), (B, K), (B,) -> ()``."""
    per_sample = 0.5 * (y - y_target).square().sum(dim=-1)  # (B,)
    if weights is not None:
        per_sample = per_sample * weights
    return per_sample.mean()


@torch.no_grad()
def manual_gradients(
    layer: TSFuzzyLayer,
    x: torch.Tensor,
    y_target: torch.Tensor,
    weights: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Gradients of :func:`weighted_loss` with respect to the layer's parameters, by eq. 17.

    Args:
        layer: the fuzzy layer (its parameters are read, not changed).
        x: ``(B, M)`` inputs.
        y_target: ``(B, K)`` desired outputs y_d.
        weights: optional ``(B,)`` sample weights.

    Returns:
        ``(d_centres, d_widths, d_singletons)`` of shapes ``(N, M), (N, M), (N, K)``, on the layer's device and
        in its dtype.
    """
    b, c = layer.widths, layer.singletons
    diff = layer.differences(x)  # (B, N, M)
    n_samples = diff.shape[0]
    y_target = y_target.to(device=c.device, dtype=c.dtype).reshape(n_samples, layer.n_outputs)
    phi = torch.softmax(layer.log_firing_from_differences(diff), dim=-1)  # (B, N)
    y = phi @ c  # (B, K)
    err = y - y_target  # (B, K)
    if weights is not None:
        err = err * weights.to(err).reshape(-1, 1)
    err = err / n_samples  # the 1/B of the mean, folded in once
    g = err @ c.T - (err * y).sum(dim=-1, keepdim=True)  # (B, N): sum_k err_k (c_nk - y_k)
    coef = (phi * g).unsqueeze(-1)  # (B, N, 1)
    inv_b2 = b.reciprocal().square()  # (N, M)
    d_centres = (coef * diff).sum(dim=0) * inv_b2  # (N, M)
    d_widths = (coef * diff.square()).sum(dim=0) * inv_b2 / b  # (N, M)
    d_singletons = phi.T @ err  # (N, K)
    return d_centres, d_widths, d_singletons


@torch.no_grad()
def apply_update_(
    layer: TSFuzzyLayer,
    gradients: tuple[torch.Tensor, torch.Tensor, torch.Tensor],
    rates: LearningRates,
) -> None:
    """Eq. 14–16: z(t+1) = z(t) - Gamma_z dV/dz for the three groups at once, then the width floor."""
    d_a, d_b, d_c = gradients
    layer.centres.sub_(rates.centres * d_a)
    layer.widths.sub_(rates.widths * d_b)
    layer.singletons.sub_(rates.singletons * d_c)
    layer.clamp_widths_()


def batch_update_(
    layer: TSFuzzyLayer,
    x: torch.Tensor,
    y_target: torch.Tensor,
    rates: LearningRates,
    weights: torch.Tensor | None = None,
) -> None:
    """One mini-batch step of eq. 14–16 on ``(B, M)`` inputs and ``(B, K)`` targets."""
    apply_update_(layer, manual_gradients(layer, x, y_target, weights), rates)


def online_epoch_(
    layer: TSFuzzyLayer,
    x: torch.Tensor,
    y_target: torch.Tensor,
    rates: LearningRates,
    order: torch.Tensor | None = None,
) -> None:
    """Eq. 14–16 as the paper writes them: one sample at a time, t -> t+1, over ``(T, M)`` samples.

    Each step uses the parameters left by the step before. ``order`` optionally permutes the samples.
    """
    index = order if order is not None else torch.arange(x.shape[0])
    for t in index.tolist():
        batch_update_(layer, x[t : t + 1], y_target[t : t + 1], rates)
