"""Eq. 17 for every layer variant: Gaussian or gbell memberships, zero- or first-order consequents, per-rule or
shared terms, without autograd: every form of eq. 17 in one module.

With the normalised firing strengths w_bn, the rule outputs f_bnk (:func:`~neurofuzzy.fuzzy.consequents.rule_outputs`)
and the errors e_bk = s_b (y_bk - y_dbk) (s_b the sample weights) of V = (1/B) sum_b s_b 1/2 sum_k (y_bk - y_dbk)^2,

    dV/dr_nk   = (1/B) sum_b e_bk w_bn
    dV/dp_nmk  = (1/B) sum_b e_bk w_bn x_bm
    dV/dtheta_nm = (1/B) sum_b w_bn g_bn d log mu_nm(x_bm) / d theta_nm,   g_bn = sum_k e_bk (f_bnk - y_bk)

for every membership parameter theta (centre, width, slope; see
:func:`~neurofuzzy.fuzzy.memberships.log_membership_derivatives`).
For the paper's layer (Gaussian, singletons) this is eq. 17 as written (f_bnk = c_nk); for shared terms a term's
gradient is the sum over the (rule, input) pairs that use it (each layer's ``gather_rule_gradient``).
:func:`eq17_gradients` is the paper's fast path (:func:`~neurofuzzy.fuzzy.equations.manual_gradients`, Gaussian
and zero order) for either storage.
"""

from __future__ import annotations

import torch
from torch import nn

from neurofuzzy.fuzzy.consequents import rule_outputs
from neurofuzzy.fuzzy.equations import manual_gradients
from neurofuzzy.fuzzy.layer_base import FuzzyLayerBase as FuzzyLayer
from neurofuzzy.fuzzy.memberships import log_membership, log_membership_derivatives

#: Rows per chunk: bounds the ``(C, N, M)`` intermediates.
CHUNK = 16384


def premise_parameters(layer: FuzzyLayer) -> dict[str, nn.Parameter]:
    """The membership parameters the layer has, by name: per rule ``(N, M)`` or per shared term ``(T,)``."""
    return layer.premise_parameters()


def consequent_parameters(layer: FuzzyLayer) -> dict[str, nn.Parameter]:
    """``singletons`` ``(N, K)`` and, for order 1, ``coefficients`` ``(N, M, K)``."""
    return layer.consequent_parameters()


def named_parameter_groups(layer: FuzzyLayer) -> dict[str, nn.Parameter]:
    """Premise then consequent parameters, by name (the keys of :func:`eq17`)."""
    return layer.named_parameter_groups()


@torch.no_grad()
def eq17_gradients(
    layer: FuzzyLayer, x: torch.Tensor, y_target: torch.Tensor, weights: torch.Tensor | None = None
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Eq. 17 of the paper's layer (Gaussian, zero order) for either storage, shaped like its
    ``parameter_groups()``: :func:`~neurofuzzy.fuzzy.equations.manual_gradients` on the ``(N, M)`` per-rule
    views, mapped onto the stored parameters (for shared terms a term's gradient is the sum over the (rule,
    input) pairs that use it: the chain rule through the gather)."""
    d_a, d_b, d_c = manual_gradients(layer, x, y_target, weights)  # type: ignore[arg-type]
    return layer.gather_rule_gradient(d_a), layer.gather_rule_gradient(d_b), d_c


@torch.no_grad()
def eq17(
    layer: FuzzyLayer, x: torch.Tensor, y_target: torch.Tensor, weights: torch.Tensor | None = None
) -> dict[str, torch.Tensor]:
    """Gradients of :func:`~neurofuzzy.fuzzy.equations.weighted_loss` for every parameter of ``layer``.

    Args:
        x: ``(B, M)`` inputs; y_target: ``(B, K)``; weights: optional ``(B,)``.

    Returns:
        name -> gradient, shaped like the parameter, for every key of :func:`named_parameter_groups`.
    """
    x = layer.prepare_input(x)
    n_samples = x.shape[0]
    y_target = y_target.to(x).reshape(n_samples, layer.n_outputs)
    s = None if weights is None else weights.to(x).reshape(n_samples, 1)
    def work(t: torch.Tensor | None) -> torch.Tensor | None:  # the compute dtype (float32 for 16-bit layers)
        return None if t is None else t.to(x.dtype)

    centres, widths, slopes = work(layer.centres), work(layer.widths), work(layer.slopes)  # (N, M) per-rule
    singletons, coefficients = work(layer.singletons), work(layer.coefficients)
    premise = [torch.zeros_like(centres) for _ in range(2 if slopes is None else 3)]
    d_r = torch.zeros_like(singletons)
    d_p = None if coefficients is None else torch.zeros_like(coefficients)
    for start in range(0, n_samples, CHUNK):
        xs = x[start : start + CHUNK]  # (C, M)
        diff = xs.unsqueeze(1) - centres  # (C, N, M)
        w = torch.softmax(log_membership(layer.membership, diff, widths, slopes).sum(-1), dim=-1)  # (C, N)
        f = rule_outputs(xs, singletons, coefficients)  # (C, N, K)
        y = torch.einsum("cn,cnk->ck", w, f)
        err = y - y_target[start : start + CHUNK]
        if s is not None:
            err = err * s[start : start + CHUNK]
        coef = w * torch.einsum("ck,cnk->cn", err, f - y.unsqueeze(1))  # (C, N): w_bn g_bn
        for acc, d in zip(premise, log_membership_derivatives(layer.membership, diff, widths, slopes), strict=True):
            acc += torch.einsum("cn,cnm->nm", coef, d)
        d_r += w.T @ err
        if d_p is not None:
            d_p += torch.einsum("cn,cm,ck->nmk", w, xs, err)
    dtype = layer.singletons.dtype  # gradients come back in the parameters' dtype (summed over terms before)
    grads = [layer.gather_rule_gradient(g / n_samples).to(dtype) for g in premise]
    out = dict(zip(premise_parameters(layer), grads, strict=True))
    out["singletons"] = (d_r / n_samples).to(dtype)
    if d_p is not None:
        out["coefficients"] = (d_p / n_samples).to(dtype)
    return out
