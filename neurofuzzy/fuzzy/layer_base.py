r"""What every Takagi–Sugeno layer of the project shares, whatever the storage of its parameters.

A layer has N rules over M inputs and K outputs (docs/design.md §1). Rule n fires with strength
:math:`u_n = \prod_m \mu_{nm}(x_m)` and the output is :math:`y_k = \sum_n u_n f_{nk} / \sum_n u_n`, f the rule's
consequent (a singleton, or linear in x for order 1). :class:`FuzzyLayerBase` holds all of that — the premise,
the normalisation in the log domain, the forward pass and its fast no-grad form, the parameter groups, the
flat parameter vector — once, reading the rules' parameters through three ``(N, M)`` views: ``centres``,
``widths`` and ``slopes`` (gbell). A subclass only says how it stores them:

========================================  ==================================================================
:class:`~neurofuzzy.fuzzy.layer.TSFuzzyLayer`        every rule its own parameters: the views are the parameters
:class:`~neurofuzzy.fuzzy.shared_layer.SharedTermLayer`  each input's terms, shared by the rules of a row or
                                                     column: the views gather the terms through ``rule_index``
========================================  ==================================================================

and implements :meth:`~FuzzyLayerBase.premise_parameters` (the stored membership parameters by name),
:meth:`~FuzzyLayerBase.gather_rule_gradient` (a per-rule ``(N, M)`` gradient onto the stored parameter: the
identity, or a sum over the rules using each term) and :meth:`~FuzzyLayerBase.constrain_` (what to enforce after
an update).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import ClassVar

import torch
from torch import nn

from neurofuzzy.fuzzy.consequents import combine
from neurofuzzy.fuzzy.memberships import GBELL_SLOPE, log_membership

#: Smallest width a Gaussian may have, in the input's own unit (degrees for theta_obs, units for d_obs); the
#: trainers enforce it after every update (:meth:`FuzzyLayerBase.constrain_`).
WIDTH_FLOOR = 0.1

#: Smallest slope b of a generalised bell: below 1/2 its log-membership has an infinite slope at the centre.
SLOPE_FLOOR = 0.5

#: Inputs are clipped to +-INPUT_LIMIT before fuzzification, so that squared distances stay finite even in
#: float32 (1e6 is far beyond any universe; the layer's output there has long reached its limiting value).
INPUT_LIMIT = 1.0e6

#: Floating dtypes a layer may store its parameters in but does not compute in: float16 ends at 65504, so a
#: squared distance over a 0.1 width overflows 25 units from a centre (and the +-1e6 clip is not even
#: representable); bfloat16 keeps 8 bits, too few for a softmax over 21 rules. Such a layer computes in float32
#: (as torch.autocast does for softmax) and returns its output in its own dtype.
LOW_PRECISION = (torch.float16, torch.bfloat16)

#: Names of the consequent parameters, in the order of :meth:`FuzzyLayerBase.consequent_parameters`.
CONSEQUENTS = ("singletons", "coefficients")


def compute_dtype(dtype: torch.dtype) -> torch.dtype:
    """The dtype a layer with parameters in ``dtype`` computes in: float32 for :data:`LOW_PRECISION`, else
    ``dtype``."""
    return torch.float32 if dtype in LOW_PRECISION else dtype


class FuzzyLayerBase(nn.Module):
    """The shared machinery of the fuzzy layers (see the module docstring); not instantiated itself.

    Subclasses set ``n_inputs``, ``n_rules``, ``n_outputs``, ``width_floor``, ``membership``, ``order``,
    ``rulebase`` and the Parameters ``singletons`` ``(N, K)`` and ``coefficients`` ``(N, M, K)`` (order 1, else
    None), provide the ``(N, M)`` views ``centres``, ``widths``, ``slopes``, and implement the three storage
    methods.

    Shape:
        - Input: ``(B, M)``
        - Output: ``(B, K)``
    """

    #: Whether the rules share each input's terms (a grid partition named by a rule table).
    shares_terms: ClassVar[bool] = False

    # --- what a subclass provides ------------------------------------------------------------------------

    def premise_parameters(self) -> dict[str, nn.Parameter]:
        """The stored membership Parameters by name (centres, widths, then slopes for gbell)."""
        raise NotImplementedError

    def gather_rule_gradient(self, per_rule: torch.Tensor) -> torch.Tensor:
        """A gradient with respect to the ``(N, M)`` per-rule view, mapped onto the stored parameter."""
        raise NotImplementedError

    def constrain_(self) -> None:
        """Enforce the layer's constraints in place (call after every parameter update)."""
        raise NotImplementedError

    # --- parameter groups and the flat vector --------------------------------------------------------------

    def consequent_parameters(self) -> dict[str, nn.Parameter]:
        """``singletons`` ``(N, K)`` and, for order 1, ``coefficients`` ``(N, M, K)``."""
        found = {name: getattr(self, name, None) for name in CONSEQUENTS}
        return {name: p for name, p in found.items() if p is not None}

    def named_parameter_groups(self) -> dict[str, nn.Parameter]:
        """Premise then consequent Parameters, by name (the keys of :func:`neurofuzzy.fuzzy.gradients.eq17`)."""
        return {**self.premise_parameters(), **self.consequent_parameters()}

    def parameter_groups(self) -> tuple[nn.Parameter, nn.Parameter, nn.Parameter]:
        """The (centres, widths, singletons) Parameters as stored: per rule ``(N, M)`` or per term ``(T,)``."""
        premise = list(self.premise_parameters().values())
        return premise[0], premise[1], self.singletons

    @property
    def n_flat(self) -> int:
        """D: length of :meth:`flat_parameters`."""
        return sum(p.numel() for p in self.parameter_groups())

    def flat_parameters(self) -> torch.Tensor:
        """``(D,)`` = the centres, widths and singletons as stored, each flattened row-major, detached (Gaussian,
        zero-order layers: the vector has no room for gbell slopes or linear coefficients)."""
        require_paper_variant(self, "flat_parameters (black-box tuning)")
        return torch.cat([p.reshape(-1) for p in self.parameter_groups()]).detach().clone()

    @torch.no_grad()
    def load_flat_(self, theta: torch.Tensor) -> None:
        """Set the parameters from a ``(D,)`` vector laid out as :meth:`flat_parameters`."""
        theta, start = theta.to(self.singletons), 0
        for p in self.parameter_groups():
            p.copy_(theta[start : start + p.numel()].reshape(p.shape))
            start += p.numel()

    # --- the premise and the output -------------------------------------------------------------------------

    def prepare_input(self, x: torch.Tensor) -> torch.Tensor:
        """Check the shape ``(B, M)``, move to the layer's device and compute dtype (its own, float32 for
        float16 / bfloat16 parameters), clip to +-INPUT_LIMIT."""
        if x.dim() != 2 or x.shape[1] != self.n_inputs:
            raise ValueError(f"expected input of shape (B, {self.n_inputs}), got {tuple(x.shape)}")
        x = x.to(device=self.singletons.device, dtype=compute_dtype(self.singletons.dtype))
        return x.clamp(-INPUT_LIMIT, INPUT_LIMIT)

    def differences(self, x: torch.Tensor) -> torch.Tensor:
        """Distances of the inputs from every rule's centres, x_m - a_nm: ``(B, M) -> (B, N, M)``.

        ``x`` is moved to the layer's device and dtype and clipped to +-:data:`INPUT_LIMIT` first.
        """
        return self.prepare_input(x).unsqueeze(1) - self.centres  # (B, N, M)

    def log_firing(self, x: torch.Tensor) -> torch.Tensor:
        """Log firing strengths log u_n = sum_m log mu_nm(x_m): ``(B, M) -> (B, N)``.

        Gaussian: one ``(B, N)`` term per input, summed input by input; a ``(B, N, M)`` broadcast and its sum over
        the last dimension were the slowest steps of a training batch (4x and 10x the cost of the same arithmetic
        on ``(B, N)``)."""
        if self.membership != "gaussian":
            return self.log_firing_from_differences(self.differences(x))
        x, a, b = self.prepare_input(x), self.centres, self.widths
        total = ((x[:, 0:1] - a[:, 0]) / b[:, 0]).square()  # (B, N)
        for m in range(1, x.shape[1]):
            total = total + ((x[:, m : m + 1] - a[:, m]) / b[:, m]).square()
        return -0.5 * total

    def log_firing_from_differences(self, diff: torch.Tensor) -> torch.Tensor:
        """Log firing strengths from :meth:`differences`: ``(B, N, M) -> (B, N)``."""
        if self.membership == "gaussian":
            return -0.5 * (diff / self.widths).square().sum(dim=-1)
        return log_membership(self.membership, diff, self.widths, self.slopes).sum(dim=-1)

    def firing_strengths(self, x: torch.Tensor) -> torch.Tensor:
        """Normalised firing strengths w_n = u_n / sum_n u_n, computed as a softmax of log u (finite for any
        finite input, however many inputs multiply). Shape: ``(B, M) -> (B, N)``; each row sums to 1."""
        return torch.softmax(self.log_firing(x), dim=-1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.prepare_input(x)  # (B, M) in the compute dtype
        w = self.firing_strengths(x)  # (B, N)
        c = self.singletons.to(w.dtype)  # a no-op unless the parameters are float16 / bfloat16
        p = None if self.order == 0 else self.coefficients.to(w.dtype)
        return combine(w, x, c, p).to(self.singletons.dtype)  # order 0: (B, N) @ (N, K) -> (B, K)

    @torch.no_grad()
    def infer(self, x: torch.Tensor) -> torch.Tensor:
        """The same output as :meth:`forward` (to rounding), without autograd and 3-6x faster on CPU.

        For the closed loop, where a few thousand robots take thousands of tiny steps: the rules go along the
        first dimension (``(N, B)`` operations, one per input) instead of ``(B, N, M)`` broadcasts and a softmax
        over 21-wide rows; the softmax is written out (subtract the per-sample maximum, exponentiate,
        normalise). Shape: ``(B, M) -> (B, K)``. Other memberships and orders take :meth:`forward`.
        """
        if self.membership != "gaussian" or self.order != 0:
            return self.forward(x)
        x = self.prepare_input(x)  # (B, M) in the compute dtype
        a, k, c_t = _gaussian_terms(self, x.dtype)
        return _gaussian_rules(x, a, k, c_t).to(self.singletons.dtype)

    @torch.no_grad()
    def frozen_infer(self) -> Callable[[torch.Tensor], torch.Tensor]:
        """:meth:`infer` with the parameter-only terms (centres, ``-1 / (2 b^2)``, the singletons' transpose)
        computed once: the same operations on the same values, hence the same output bit for bit, for a closed
        loop that calls it at every step. Later changes of the parameters are not seen. Shape: ``(B, M) -> (B, K)``.
        """
        if self.membership != "gaussian" or self.order != 0:
            return self.infer
        out_dtype = self.singletons.dtype
        # copies, so that the closure does not follow later in-place updates of the parameters
        a, k, c_t = (t.clone() for t in _gaussian_terms(self, compute_dtype(out_dtype)))

        def infer(x: torch.Tensor) -> torch.Tensor:
            with torch.no_grad():
                return _gaussian_rules(self.prepare_input(x), a, k, c_t).to(out_dtype)

        return infer

    def reset_extra_parameters_(self) -> None:
        """Slopes (gbell) to :data:`GBELL_SLOPE` and linear coefficients (order 1) to 0, where the layer has them."""
        with torch.no_grad():
            for name, p in self.premise_parameters().items():
                if name.endswith("slopes"):
                    p.fill_(GBELL_SLOPE)
            if self.coefficients is not None:
                self.coefficients.zero_()

    def variant_repr(self) -> str:
        """``, membership=..., order=...`` for a layer off the defaults; empty for the paper's layer."""
        if self.membership == "gaussian" and self.order == 0:
            return ""
        return f", membership={self.membership!r}, order={self.order}"


def _gaussian_terms(layer: FuzzyLayerBase, dtype: torch.dtype) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The parameter-only terms of :meth:`FuzzyLayerBase.infer` in ``dtype``: centres ``(N, M, 1)``,
    ``-1 / (2 b^2)`` ``(N, M, 1)`` and the singletons' transpose ``(K, N)``."""
    a = layer.centres.detach().to(dtype).unsqueeze(-1)
    k = (-0.5 / layer.widths.detach().to(dtype).square()).unsqueeze(-1)
    return a, k, layer.singletons.detach().T.to(dtype)


def _gaussian_rules(x: torch.Tensor, a: torch.Tensor, k: torch.Tensor, c_t: torch.Tensor) -> torch.Tensor:
    """Zero-order Gaussian inference, rules along the first dimension: ``x`` ``(B, M)`` (prepared) -> ``(B, K)``
    in ``x``'s dtype, from :func:`_gaussian_terms`; the softmax written out (subtract the per-sample maximum,
    exponentiate, normalise)."""
    cols = x.T.contiguous()  # (M, B): a contiguous column broadcasts against (N, 1) far faster than x[:, m]
    log_u = (cols[0] - a[:, 0]).square_().mul_(k[:, 0])  # (N, B)
    for m in range(1, x.shape[1]):
        log_u.addcmul_((cols[m] - a[:, m]).square_(), k[:, m])
    w = log_u.sub_(log_u.amax(dim=0)).exp_()  # (N, B), unnormalised, max 1 per sample
    return (c_t @ w).div_(w.sum(dim=0)).T  # (K, N) @ (N, B) -> (K, B) -> (B, K)


def require_paper_variant(layer: nn.Module, what: str) -> None:
    """Raise a ValueError naming ``what`` (a file format) unless the layer is Gaussian and zero-order: the
    controller file and the .fis / .fll exports do not hold gbell slopes or linear consequents yet (ONNX does)."""
    if layer.membership != "gaussian" or layer.order != 0:
        raise ValueError(
            f"{what} holds Gaussian, zero-order controllers; this layer has membership={layer.membership!r}, "
            f"order={layer.order} (export it with neurofuzzy.export.onnx.to_onnx, or save its state_dict)"
        )


def singleton_bounds(layer: torch.nn.Module) -> tuple[float, float] | None:
    """The output universe ``(lo, hi)`` (output unit) a zero-order layer's singletons are kept in: its rule
    base's (±135° for Table 1), so that every consequent still reads as one of the output labels; None for a
    layer without a rule base or with linear consequents."""
    rb = getattr(layer, "rulebase", None)
    if rb is None or getattr(layer, "order", 0) != 0:
        return None
    return float(rb.output_universe[0]), float(rb.output_universe[1])


@torch.no_grad()
def clamp_singletons_(layer: torch.nn.Module, singletons: torch.Tensor) -> None:
    """Clip ``singletons`` (any shape; the layer's own or a tuner's candidates) into :func:`singleton_bounds`
    of ``layer``, in place; nothing for a layer without bounds. A non-finite value is left as it is, so that the
    trainers' guard still sees an update that overflowed (clipped, inf would pass as the bound)."""
    bounds = singleton_bounds(layer)
    if bounds is not None:
        singletons.copy_(torch.where(torch.isfinite(singletons), singletons.clamp(*bounds), singletons))
