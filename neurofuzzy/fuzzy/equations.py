"""The paper's learning rule: the gradients of eq. 17 and the updates of eq. 14–16, without autograd.

For the loss V = (1/B) sum_b w_b * 1/2 sum_k (y_bk - y_dbk)^2 (sample weights w_b default to 1, then V is the
mean of docs/design.md §1), with normalised firing strengths phi_bn = u_bn / sum_n u_bn, eq. 17 reads

    dV/dc_nk = (1/B) sum_b w_b (y_bk - y_dbk) phi_bn
    dV/da_nm = (1/B) sum_b w_b phi_bn g_bn (x_bm - a_nm) / b_nm^2
    dV/db_nm = (1/B) sum_b w_b phi_bn g_bn (x_bm - a_nm)^2 / b_nm^3,   g_bn = sum_k (y_bk - y_dbk)(c_nk - y_bk)

and eq. 14–16 step every parameter against its gradient with the learning rates Gamma_a, Gamma_b, Gamma_c.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from neurofuzzy.fuzzy.layer import TSFuzzyLayer


@dataclass(frozen=True)
class LearningRates:
    """Gamma_a, Gamma_b, Gamma_c of eq. 14–16 (centres, widths, singletons); the run's defaults are those of
    ``TrainConfig.gamma_a/b/c`` (``TrainConfig.rates`` makes one)."""

    centres: float
    widths: float
    singletons: float


def weighted_loss(y: torch.Tensor, y_target: torch.Tensor, weights: torch.Tensor | None = None) -> torch.Tensor:
    """V = mean over the batch of w_b * 1/2 sum_k (y_bk - y_dbk)^2. Shapes ``(B, K), (B, K), (B,) -> ()``."""
    per_sample = 0.5 * (y - y_target).square().sum(dim=-1)  # (B,)
    if weights is not None:
        per_sample = per_sample * weights
    return per_sample.mean()


#: Rows per chunk in :func:`manual_gradients`: keeps the (chunk, N) intermediates in cache.
GRADIENT_CHUNK = 65536


@torch.no_grad()
def manual_gradients(
    layer: TSFuzzyLayer,
    x: torch.Tensor,
    y_target: torch.Tensor,
    weights: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Gradients of :func:`weighted_loss` with respect to the layer's parameters, by eq. 17.

    The sums over the batch of eq. 17 are taken as matrix products: with q_b = [x_b^2, x_b, 1] the batch needs
    only S = sum_b coef_bn q_b (coef_bn = w_b phi_bn g_bn), from which
    dV/da = (S_x - a S_1) / b^2 and dV/db = (S_xx - 2 a S_x + a^2 S_1) / b^3. The inputs are first shifted by the
    mean centre of each input, which keeps the expansion well conditioned. Work goes in chunks of
    :data:`GRADIENT_CHUNK` rows.

    Args:
        layer: the fuzzy layer (its parameters are read, not changed).
        x: ``(B, M)`` inputs.
        y_target: ``(B, K)`` desired outputs y_d.
        weights: optional ``(B,)`` sample weights.

    Returns:
        ``(d_centres, d_widths, d_singletons)`` of shapes ``(N, M), (N, M), (N, K)``, on the layer's device and
        in its dtype.
    """
    x = layer.prepare_input(x)  # the compute dtype: float32 for float16 / bfloat16 parameters
    b, c = layer.widths.to(x.dtype), layer.singletons.to(x.dtype)
    n_samples, m = x.shape
    y_target = y_target.to(c).reshape(n_samples, layer.n_outputs)
    if weights is not None:
        weights = weights.to(c).reshape(n_samples, 1)
    centres = layer.centres.to(x.dtype)
    shift = centres.mean(dim=0)  # (M,)
    a = centres - shift  # (N, M)
    inv_b2 = b.reciprocal().square()  # (N, M)
    # log u = q @ W with q = [x^2, x, 1]: (B, 2M+1) @ (2M+1, N)
    W = torch.cat([(-0.5 * inv_b2).T, (a * inv_b2).T, (-0.5 * (a.square() * inv_b2).sum(dim=1)).unsqueeze(0)])
    S = torch.zeros(layer.n_rules, 2 * m + 1, dtype=c.dtype, device=c.device)  # sum_b coef_bn q_b
    d_singletons = torch.zeros_like(c)  # (N, K)
    for start in range(0, n_samples, GRADIENT_CHUNK):
        xs = x[start : start + GRADIENT_CHUNK] - shift  # (C, M)
        q = torch.cat([xs.square(), xs, torch.ones_like(xs[:, :1])], dim=1)  # (C, 2M+1)
        phi = torch.softmax(q @ W, dim=-1)  # (C, N)
        y = phi @ c  # (C, K)
        err = y - y_target[start : start + GRADIENT_CHUNK]  # (C, K)
        if weights is not None:
            err = err * weights[start : start + GRADIENT_CHUNK]
        g = err @ c.T - (err * y).sum(dim=-1, keepdim=True)  # (C, N): sum_k err_k (c_nk - y_k)
        S += (phi * g).T @ q  # (N, 2M+1)
        d_singletons += phi.T @ err  # (N, K)
    S = S / n_samples
    S_xx, S_x, S_1 = S[:, :m], S[:, m : 2 * m], S[:, 2 * m :]
    d_centres = (S_x - a * S_1) * inv_b2
    d_widths = (S_xx - 2 * a * S_x + a.square() * S_1) * inv_b2 / b
    dtype = layer.singletons.dtype
    return d_centres.to(dtype), d_widths.to(dtype), (d_singletons / n_samples).to(dtype)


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
