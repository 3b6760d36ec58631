"""The Takagi–Sugeno fuzzy layer of the paper (design.md §1): zero order and Gaussians by default, first order
and generalised bells on request (:mod:`neurofuzzy.fuzzy.memberships`, :mod:`neurofuzzy.fuzzy.consequents`)."""

from __future__ import annotations

import math

import torch
from torch import nn

from neurofuzzy.fuzzy.consequents import check_order, combine
from neurofuzzy.fuzzy.memberships import GBELL_SLOPE, check_membership, log_membership

#: Smallest width a Gaussian may have, in the input's own unit (degrees for theta_obs, units for d_obs).
#: :meth:`TSFuzzyLayer.clamp_widths_` applies it; the trainers call it after every update.
WIDTH_FLOOR = 0.1

#: Inputs are clipped to +-INPUT_LIMIT before fuzzification, so that squared distances stay finite even in
#: float32 (1e6 is far beyond any universe; the layer's output there has long reached its limiting value).
INPUT_LIMIT = 1.0e6

#: Floating dtypes a layer may store its parameters in but does not compute in: float16 ends at 65504, so a
#: squared distance over a 0.1 width overflows 25 units from a centre (and the +-1e6 clip is not even
#: representable); bfloat16 keeps 8 bits, too few for a softmax over 21 rules. Such a layer computes in float32
#: (as torch.autocast does for softmax) and returns its output in its own dtype.
LOW_PRECISION = (torch.float16, torch.bfloat16)


def compute_dtype(dtype: torch.dtype) -> torch.dtype:
    """The dtype a layer with parameters in ``dtype`` computes in: float32 for :data:`LOW_PRECISION`, else
    ``dtype``."""
    return torch.float32 if dtype in LOW_PRECISION else dtype

#: Smallest slope b of a generalised bell: below 1/2 its log-membership has an infinite slope at the centre.
SLOPE_FLOOR = 0.5


class TSFuzzyLayer(nn.Module):
    r"""Takagi–Sugeno system with product AND and height defuzzification: by default zero order with Gaussian
    memberships (the paper's layer, described here); ``membership="gbell"`` and ``order=1`` give Jang's ANFIS.

    Rule n fires with strength :math:`u_n = \prod_m \exp(-(x_m - a_{nm})^2 / (2 b_{nm}^2))` and the output is
    :math:`y_k = \sum_n u_n c_{nk} / \sum_n u_n`. Every rule owns its own centres, widths and singletons, as
    the paper counts them (P = 2NM + KN parameters). The normalisation is done in the log domain (a softmax
    of :math:`\log u_n`), so the output is finite for any finite input, however far from every centre.

    Args:
        n_inputs: M, number of input variables.
        n_rules: N, number of rules.
        n_outputs: K, number of outputs.
        width_floor: smallest allowed width, in input units (see :data:`WIDTH_FLOOR`).
        membership: ``"gaussian"`` (the paper's) or ``"gbell"`` (MATLAB's ``gbellmf``, adds ``slopes``).
        order: 0 (singleton consequents, the paper's) or 1 (linear consequents y_n = p_n . x + r_n, adds
            ``coefficients``).
        device, dtype: of the parameters; inputs are moved to them and outputs come back in them. float16 and
            bfloat16 parameters are computed with in float32 (see :data:`LOW_PRECISION`).

    Shape:
        - Input: ``(B, M)``
        - Output: ``(B, K)``

    Attributes:
        centres: ``(N, M)`` Gaussian centres a.
        widths: ``(N, M)`` Gaussian widths (standard deviations) b, always >= ``width_floor``.
        singletons: ``(N, K)`` rule consequents c (order 1: the constant terms r).
        slopes: ``(N, M)`` slopes b of the generalised bells, ``membership="gbell"`` only (>= :data:`SLOPE_FLOOR`).
        coefficients: ``(N, M, K)`` linear consequent coefficients p, ``order=1`` only.
        rulebase: optional description of where the rules came from (a
            :class:`neurofuzzy.fuzzy.controller_file.RuleBase`), carried along for saving; ``None`` for a bare layer.
    """

    def __init__(
        self,
        n_inputs: int,
        n_rules: int,
        n_outputs: int,
        width_floor: float = WIDTH_FLOOR,
        device: torch.device | str | None = None,
        dtype: torch.dtype | None = None,
        membership: str = "gaussian",
        order: int = 0,
    ) -> None:
        super().__init__()
        self.membership, self.order = check_membership(membership), check_order(order)
        if min(n_inputs, n_rules, n_outputs) < 1:
            raise ValueError(f"n_inputs, n_rules and n_outputs must be >= 1, got {n_inputs, n_rules, n_outputs}")
        if not width_floor > 0:
            raise ValueError(f"width_floor must be > 0, got {width_floor}")
        self.n_inputs, self.n_rules, self.n_outputs = n_inputs, n_rules, n_outputs
        self.width_floor = float(width_floor)
        factory = {"device": device, "dtype": dtype}
        self.centres = nn.Parameter(torch.empty(n_rules, n_inputs, **factory))
        self.widths = nn.Parameter(torch.empty(n_rules, n_inputs, **factory))
        self.singletons = nn.Parameter(torch.empty(n_rules, n_outputs, **factory))
        self.slopes = nn.Parameter(torch.empty(n_rules, n_inputs, **factory)) if membership == "gbell" else None
        self.coefficients = nn.Parameter(torch.empty(n_rules, n_inputs, n_outputs, **factory)) if order else None
        self.rulebase = None
        self.reset_parameters()

    def reset_parameters(self) -> None:
        """Centres uniform in [-1, 1], widths 0.5 and singletons standard normal (a generic start); slopes 2 and
        linear coefficients 0 where the layer has them."""
        with torch.no_grad():
            self.centres.uniform_(-1.0, 1.0)
            self.widths.fill_(max(0.5, self.width_floor))
            self.singletons.normal_()
            reset_extra_parameters_(self)

    def extra_repr(self) -> str:
        return (
            f"n_inputs={self.n_inputs}, n_rules={self.n_rules}, n_outputs={self.n_outputs}, "
            f"width_floor={self.width_floor}" + variant_repr(self)
        )

    @torch.no_grad()
    def clamp_widths_(self) -> None:
        """Raise every width below the floor up to it (and every gbell slope below :data:`SLOPE_FLOOR`), in place
        (call after each parameter update)."""
        self.widths.clamp_(min=self.width_floor)
        if self.slopes is not None:
            self.slopes.clamp_(min=SLOPE_FLOOR)

    def differences(self, x: torch.Tensor) -> torch.Tensor:
        """Distances of the inputs from every rule's centres, x_m - a_nm: ``(B, M) -> (B, N, M)``.

        ``x`` is moved to the layer's device and dtype and clipped to +-:data:`INPUT_LIMIT` first.
        """
        return self.prepare_input(x).unsqueeze(1) - self.centres  # (B, N, M)

    def log_firing(self, x: torch.Tensor) -> torch.Tensor:
        """Log firing strengths log u_n = -sum_m (x_m - a_nm)^2 / (2 b_nm^2): ``(B, M) -> (B, N)``."""
        return self.log_firing_from_differences(self.differences(x))

    def log_firing_from_differences(self, diff: torch.Tensor) -> torch.Tensor:
        """Log firing strengths from :meth:`differences`: ``(B, N, M) -> (B, N)``."""
        if self.membership == "gaussian":
            return -0.5 * (diff / self.widths).square().sum(dim=-1)
        return log_membership(self.membership, diff, self.widths, self.slopes).sum(dim=-1)

    def firing_strengths(self, x: torch.Tensor) -> torch.Tensor:
        """Normalised firing strengths w_n = u_n / sum_n u_n, computed as a softmax of log u.

        Shape: ``(B, M) -> (B, N)``; each row sums to 1.
        """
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
        a = self.centres.to(x.dtype).unsqueeze(-1)  # (N, M, 1)
        k = (-0.5 / self.widths.to(x.dtype).square()).unsqueeze(-1)  # (N, M, 1)
        log_u = (x[:, 0] - a[:, 0]).square_().mul_(k[:, 0])  # (N, B)
        for m in range(1, x.shape[1]):
            log_u.addcmul_((x[:, m] - a[:, m]).square_(), k[:, m])
        w = log_u.sub_(log_u.amax(dim=0)).exp_()  # (N, B), unnormalised, max 1 per sample
        y = (self.singletons.T.to(w.dtype) @ w).div_(w.sum(dim=0)).T  # (K, N) @ (N, B) -> (K, B) -> (B, K)
        return y.to(self.singletons.dtype)

    def prepare_input(self, x: torch.Tensor) -> torch.Tensor:
        """Check the shape ``(B, M)``, move to the layer's device and compute dtype (its own, float32 for
        float16 / bfloat16 parameters), clip to +-INPUT_LIMIT."""
        if x.dim() != 2 or x.shape[1] != self.n_inputs:
            raise ValueError(f"expected input of shape (B, {self.n_inputs}), got {tuple(x.shape)}")
        x = x.to(device=self.centres.device, dtype=compute_dtype(self.centres.dtype))
        return x.clamp(-INPUT_LIMIT, INPUT_LIMIT)


def reset_extra_parameters_(layer: nn.Module) -> None:
    """Slopes (gbell) to :data:`GBELL_SLOPE` and linear coefficients (order 1) to 0, where the layer has them;
    per-rule ``slopes`` or shared ``term_slopes``."""
    with torch.no_grad():
        for name in ("slopes", "term_slopes"):
            p = getattr(layer, "_parameters", {}).get(name)
            if p is not None:
                p.fill_(GBELL_SLOPE)
        if getattr(layer, "coefficients", None) is not None:
            layer.coefficients.zero_()


def require_paper_variant(layer: nn.Module, what: str) -> None:
    """Raise a ValueError naming ``what`` (a file format) unless the layer is Gaussian and zero-order: the
    controller file and the .fis / .fll exports do not hold gbell slopes or linear consequents yet (ONNX does)."""
    if layer.membership != "gaussian" or layer.order != 0:
        raise ValueError(
            f"{what} holds Gaussian, zero-order controllers; this layer has membership={layer.membership!r}, "
            f"order={layer.order} (export it with neurofuzzy.export.onnx.to_onnx, or save its state_dict)"
        )


def variant_repr(layer: nn.Module) -> str:
    """``, membership=..., order=...`` for a layer off the defaults; empty for the paper's layer."""
    if layer.membership == "gaussian" and layer.order == 0:
        return ""
    return f", membership={layer.membership!r}, order={layer.order}"


def crossing_width(spacing: float, level: float = 0.5) -> float:
    """Width b at which two Gaussians ``spacing`` apart cross at membership ``level``.

    exp(-(spacing/2)^2 / (2 b^2)) = level  =>  b = (spacing / 2) / sqrt(2 ln(1 / level)).
    """
    return (spacing / 2) / math.sqrt(2 * math.log(1 / level))
