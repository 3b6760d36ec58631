"""The Takagi–Sugeno fuzzy layer of the paper (docs/design.md §1): every rule its own memberships; zero order and
Gaussians by default, first order and generalised bells on request (:mod:`neurofuzzy.fuzzy.memberships`,
:mod:`neurofuzzy.fuzzy.consequents`). The premise and the forward pass are :class:`~neurofuzzy.fuzzy.layer_base.
FuzzyLayerBase`'s."""

from __future__ import annotations

import math

import torch
from torch import nn

from neurofuzzy.fuzzy.consequents import check_order
from neurofuzzy.fuzzy.layer_base import (
    INPUT_LIMIT,
    LOW_PRECISION,
    SLOPE_FLOOR,
    WIDTH_FLOOR,
    FuzzyLayerBase,
    clamp_singletons_,
    compute_dtype,
    require_paper_variant,
)
from neurofuzzy.fuzzy.memberships import check_membership

__all__ = [
    "INPUT_LIMIT",
    "LOW_PRECISION",
    "SLOPE_FLOOR",
    "WIDTH_FLOOR",
    "TSFuzzyLayer",
    "compute_dtype",
    "crossing_width",
    "require_paper_variant",
]


class TSFuzzyLayer(FuzzyLayerBase):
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
            self.reset_extra_parameters_()

    def extra_repr(self) -> str:
        return (
            f"n_inputs={self.n_inputs}, n_rules={self.n_rules}, n_outputs={self.n_outputs}, "
            f"width_floor={self.width_floor}" + self.variant_repr()
        )

    @torch.no_grad()
    def clamp_widths_(self) -> None:
        """Raise every width below the floor up to it (and every gbell slope below :data:`SLOPE_FLOOR`), in place
        (call after each parameter update)."""
        self.widths.clamp_(min=self.width_floor)
        if self.slopes is not None:
            self.slopes.clamp_(min=SLOPE_FLOOR)

    # --- storage: the per-rule views are the parameters themselves ----------------------------------------

    def premise_parameters(self) -> dict[str, nn.Parameter]:
        """``centres``, ``widths`` (and ``slopes`` for gbell), each ``(N, M)``."""
        found = {"centres": self.centres, "widths": self.widths, "slopes": self.slopes}
        return {name: p for name, p in found.items() if p is not None}

    def gather_rule_gradient(self, per_rule: torch.Tensor) -> torch.Tensor:
        """The per-rule gradient is already the parameter's: ``(N, M)`` unchanged."""
        return per_rule

    def constrain_(self) -> None:
        """The width (and slope) floor (:meth:`clamp_widths_`) and the singletons in the output universe
        (:func:`~neurofuzzy.fuzzy.layer_base.clamp_singletons_`), in place."""
        self.clamp_widths_()
        clamp_singletons_(self, self.singletons)


def crossing_width(spacing: float, level: float = 0.5) -> float:
    """Width b at which two Gaussians ``spacing`` apart cross at membership ``level``.

    exp(-(spacing/2)^2 / (2 b^2)) = level  =>  b = (spacing / 2) / sqrt(2 ln(1 / level)).
    """
    return (spacing / 2) / math.sqrt(2 * math.log(1 / level))
