"""A Takagi–Sugeno layer whose rules share each input's linguistic terms (a grid partition, as in Table 1).

Every input m has its own T_m terms (a centre and a width each); rule n uses one term per input, given by an
``(N, M)`` table of term indices (its cell of the rule table). Only the terms and the singletons are
parameters: P = 2 sum_m T_m + N K (41 for the paper's 7 + 3 terms and 21 rules, instead of 2NM + NK = 105).
The forward pass is :class:`~neurofuzzy.fuzzy.layer_base.FuzzyLayerBase`'s, shared with
:class:`~neurofuzzy.fuzzy.layer.TSFuzzyLayer` and applied to the per-rule centres and widths the table expands
the terms into, so both layers give the same output for tied parameters.

With ``constrained=True`` the terms of every input are kept a *strong partition* of its universe
(:class:`PartitionConstraints`, :func:`project_partition_`): call :meth:`SharedTermLayer.constrain_` after
every update (the trainers do).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import torch
from torch import nn

from neurofuzzy.fuzzy.consequents import check_order
from neurofuzzy.fuzzy.gradients import eq17_gradients
from neurofuzzy.fuzzy.layer import crossing_width
from neurofuzzy.fuzzy.layer_base import SLOPE_FLOOR, WIDTH_FLOOR, FuzzyLayerBase, clamp_singletons_, singleton_bounds
from neurofuzzy.fuzzy.memberships import check_membership

#: Smallest distance between neighbouring centres, as a fraction of the preset spacing (hi - lo) / (T - 1).
MIN_GAP_FRACTION = 0.25
#: Bounds of a term's width, as multiples of the width at which two equal neighbours cross at 0.5
#: (:func:`crossing_width` of the gap): the lower one applies to the term's farther neighbour, the upper one to
#: its nearer. Two neighbours inside these bounds cross between 0.0625 and 0.735 (equal widths; see
#: :class:`PartitionConstraints`). A lower bound of 0.76 (crossing 0.3) was tried and lost closed-loop safety on
#: the validation suite (docs/interpretability.md).
WIDTH_FACTORS = (0.5, 1.5)
#: The default floor of every neighbouring pair's crossing (``SharedTermLayer(min_crossing=...)``, ``train.py
#: --min-crossing``): the sum of their widths is kept >= d / sqrt(2 ln(1/c)), the shortfall given to the term with
#: the farther far neighbour (so a narrow term, d_obs's S, is not widened by it;
#: :meth:`PartitionConstraints.width_bounds`), hence the coverage (the smallest largest membership over the
#: universe) is at least c. 0: none beyond the 0.0625 the width factors guarantee. 0.25 on theta_obs was tried on
#: the validation suites and cost closed-loop safety (docs/interpretability.md), so it is not the default.
MIN_CROSSING = 0.0


@dataclass(frozen=True)
class PartitionConstraints:
    """Strong-partition constraints of one input's T terms on its universe ``[lo, hi]`` (input unit).

    - the first centre is ``lo``, the last ``hi``;
    - centres are ordered with at least ``min_gap`` between neighbours;
    - the width of term i lies in ``[k_lo * max(d_left, d_right), k_hi * min(d_left, d_right)]``, d the distances to
      its neighbouring centres (an end term has one), ``k = factor * crossing_width(1, 0.5)`` for the two
      :data:`WIDTH_FACTORS`; where that interval is empty (neighbouring gaps differ more than 3 times) the lower
      bound wins, so the partition never opens a hole;
    - every width is at least the layer's ``width_floor``;
    - every pair of neighbours d apart has widths summing to at least ``pair_sum * d`` (``pair_sum`` =
      1 / sqrt(2 ln(1 / min_crossing))): where the two lower bounds above sum to less, the lower bound of the
      term whose farther neighbour is farther is raised by the shortfall (half each on a tie; this wins over
      the upper bound), so every pair crosses at ``min_crossing`` or higher and a narrow term beside a wide one
      (d_obs's S beside M) is not widened.

    - with ``anchors`` (the T centres the terms started from, Table 1's), every interior centre stays within
      ``[anchors[i-1], anchors[i+1]]``: a term never passes the place its neighbour started from, so it keeps
      its name and side (theta_obs's SL stays left of 0 deg, where EZ started).

    Two neighbours d apart cross at exp(-d^2 / (2 (b_i + b_j)^2)): at least ``min_crossing`` always, at most
    0.735 wherever the upper bounds hold.
    """

    lo: float
    hi: float
    min_gap: float
    k_lo: float
    k_hi: float
    pair_sum: float = 0.0
    anchors: tuple[float, ...] | None = None

    @staticmethod
    def for_universe(
        lo: float,
        hi: float,
        n_terms: int,
        min_crossing: float = MIN_CROSSING,
        anchors: Sequence[float] | None = None,
    ) -> PartitionConstraints:
        """The constraints of T = ``n_terms`` terms on ``[lo, hi]`` with this module's constants; ``anchors``:
        the T centres the terms started from, ordered from ``lo`` to ``hi`` and at least the smallest gap apart
        (else ``ValueError``), or None for no anchoring."""
        spacing = (hi - lo) / max(n_terms - 1, 1)
        k_lo, k_hi = (f * crossing_width(1.0, 0.5) for f in WIDTH_FACTORS)
        pair_sum = 1.0 / math.sqrt(2.0 * math.log(1.0 / min_crossing)) if min_crossing > 0 else 0.0
        min_gap = MIN_GAP_FRACTION * spacing
        if anchors is not None:
            anchors = tuple(float(a) for a in anchors)
            gaps = [b - a for a, b in itertools.pairwise(anchors)]
            spans = len(anchors) == n_terms and (
                n_terms < 2 or (math.isclose(anchors[0], lo) and math.isclose(anchors[-1], hi))
            )
            if not spans or any(g < min_gap * (1 - 1e-9) for g in gaps):
                raise ValueError(f"anchors must be {n_terms} centres from {lo:g} to {hi:g}, ordered and at least "
                                 f"{min_gap:g} apart, got {list(anchors)}")  # fmt: skip
        return PartitionConstraints(float(lo), float(hi), min_gap, k_lo, k_hi, pair_sum, anchors)

    def width_bounds(self, centres: torch.Tensor, width_floor: float) -> tuple[torch.Tensor, torch.Tensor]:
        """Lowest and highest allowed width of each of ``(..., T)`` ordered centres' terms, ``(..., T)`` each."""
        gaps = centres[..., 1:] - centres[..., :-1]  # (..., T-1)
        inf = torch.full_like(gaps[..., :1], math.inf)
        left, right = torch.cat([inf, gaps], dim=-1), torch.cat([gaps, inf], dim=-1)
        near = torch.minimum(left, right)
        farther = torch.maximum(left, right)
        far = torch.where(torch.isinf(farther), near, farther)  # an end term has one neighbour
        lower = (self.k_lo * far).clamp(min=width_floor)
        if self.pair_sum > 0:
            # The pair floor as box bounds (so that the projection stays a clip): a pair's shortfall below
            # pair_sum * gap, counted on the two lower bounds, raises the lower bound of the term with the farther
            # far neighbour (half each on a tie); a term in two pairs keeps the larger requirement.
            deficit = (self.pair_sum * gaps - lower[..., :-1] - lower[..., 1:]).clamp(min=0)  # (..., T-1)
            f_left, f_right = far[..., :-1], far[..., 1:]
            share = torch.where(f_left > f_right, 1.0, torch.where(f_left < f_right, 0.0, 0.5)).to(deficit)
            zero = torch.zeros_like(deficit[..., :1])
            to_left = torch.cat([deficit * share, zero], dim=-1)  # (..., T): raise of term i from pair (i, i+1)
            to_right = torch.cat([zero, deficit * (1 - share)], dim=-1)  # ... from pair (i-1, i)
            lower = lower + torch.maximum(to_left, to_right)
        return lower, torch.maximum(self.k_hi * near, lower)


@torch.no_grad()
def project_partition_(
    centres: torch.Tensor, widths: torch.Tensor, c: PartitionConstraints, width_floor: float = WIDTH_FLOOR
) -> None:
    """Map ``(P, T)`` centres and widths of P candidates (terms in order) onto the constraints, in place.

    Feasible points are left unchanged; others are moved by clipping (not the Euclidean projection, which
    would need an isotonic regression, but cheap, batched and idempotent): the end centres are set to the
    universe's edges, each interior centre is clipped to the box its gaps leave and then pushed right of its
    left neighbour by ``min_gap`` (one left-to-right pass suffices, because the box keeps room for the gaps to
    its right; the anchors' box, where there are anchors, is applied before the push, which cannot leave it
    since neighbouring anchors are at least ``min_gap`` apart); then each width is clipped to the bounds its new
    neighbours give (:class:`PartitionConstraints`; the pair floor is part of those bounds, so the whole
    projection is a clip and idempotent).
    """
    n = centres.shape[-1]
    widths.clamp_(min=width_floor)
    if n < 2:
        return
    centres[..., 0] = c.lo
    centres[..., -1] = c.hi
    for i in range(1, n - 1):
        centres[..., i].clamp_(c.lo + i * c.min_gap, c.hi - (n - 1 - i) * c.min_gap)
        if c.anchors is not None:  # inside the box first: the push below keeps it (anchor gaps >= min_gap)
            centres[..., i].clamp_(c.anchors[i - 1], c.anchors[i + 1])
        centres[..., i] = torch.maximum(centres[..., i], centres[..., i - 1] + c.min_gap)
    lower, upper = c.width_bounds(centres, width_floor)
    widths.copy_(torch.minimum(torch.maximum(widths, lower), upper))


def crossing_memberships(centres: torch.Tensor, widths: torch.Tensor) -> torch.Tensor:
    """Membership at which each pair of neighbouring Gaussians crosses between their centres.

    ``(..., T)`` ordered centres and widths -> ``(..., T-1)``: exp(-d^2 / (2 (b_i + b_{i+1})^2)), d the distance.
    """
    d = centres[..., 1:] - centres[..., :-1]
    return torch.exp(-0.5 * (d / (widths[..., 1:] + widths[..., :-1])).square())


class SharedTermLayer(FuzzyLayerBase):
    r"""Zero-order Takagi–Sugeno system whose rules share the terms of each input.

    Args:
        term_counts: T_m, number of terms of each input (length M).
        rule_terms: ``(N, M)`` integer table: ``rule_terms[n, m]`` is the index (0..T_m-1) of the term of input m
            that rule n uses.
        n_outputs: K.
        universes: ``[(lo, hi)]`` per input (input units); required when ``constrained``.
        constrained: keep every input's terms a strong partition (see :class:`PartitionConstraints`).
        width_floor: smallest allowed width, input units.
        device, dtype: of the parameters; inputs are moved to them.
        membership, order: as for :class:`TSFuzzyLayer` (``"gbell"`` adds ``term_slopes`` ``(T,)``, order 1 adds
            the rules' ``coefficients`` ``(N, M, K)``); the strong-partition constraints are Gaussian-only.
        min_crossing: floor of every neighbouring pair's crossing, for all inputs or per input
            (:meth:`set_min_crossing`).

    Attributes:
        term_centres, term_widths: ``(T,)`` parameters, T = sum_m T_m; the terms of input m are
            ``term_slice(m)``, in their linguistic order.
        singletons: ``(N, K)`` parameters.
        centres, widths: ``(N, M)`` per-rule views (differentiable), as :class:`TSFuzzyLayer` has them.
        rule_index: ``(N, M)`` buffer of indices into ``term_centres``.
        rulebase: optional :class:`~neurofuzzy.fuzzy.controller_file.RuleBase`, for saving and naming.
    """

    def __init__(
        self,
        term_counts: Sequence[int],
        rule_terms: torch.Tensor | Sequence[Sequence[int]],
        n_outputs: int = 1,
        universes: Sequence[tuple[float, float]] | None = None,
        constrained: bool = True,
        width_floor: float = WIDTH_FLOOR,
        device: torch.device | str | None = None,
        dtype: torch.dtype | None = None,
        membership: str = "gaussian",
        order: int = 0,
        min_crossing: float | Sequence[float] = MIN_CROSSING,
    ) -> None:
        super().__init__()
        self.membership, self.order = check_membership(membership), check_order(order)
        if constrained and membership != "gaussian":
            raise ValueError(f"the strong-partition constraints are defined for Gaussian terms, not {membership!r}")
        counts = [int(t) for t in term_counts]
        table = torch.as_tensor(rule_terms, dtype=torch.long)
        if table.dim() != 2 or table.shape[1] != len(counts) or table.shape[0] < 1 or n_outputs < 1:
            raise ValueError(f"rule_terms must be (N, {len(counts)}) with N >= 1, got {tuple(table.shape)}")
        for m, t in enumerate(counts):
            if t < 1 or table[:, m].min() < 0 or table[:, m].max() >= t:
                raise ValueError(f"input {m}: term indices must lie in 0..{t - 1}, got {table[:, m].tolist()}")
        if not width_floor > 0:
            raise ValueError(f"width_floor must be > 0, got {width_floor}")
        if constrained and (universes is None or len(universes) != len(counts)):
            raise ValueError("constrained=True needs one universe (lo, hi) per input")
        self.term_counts = tuple(counts)
        self.offsets = tuple(int(sum(counts[:m])) for m in range(len(counts) + 1))
        self.n_inputs, self.n_rules, self.n_outputs = len(counts), table.shape[0], n_outputs
        self.width_floor = float(width_floor)
        self.universes = None if universes is None else tuple((float(lo), float(hi)) for lo, hi in universes)
        self.constrained = bool(constrained)
        self.constraints = None
        self.anchors: tuple[tuple[float, ...], ...] | None = None
        self.min_crossings: tuple[float, ...] = ()
        if self.universes is not None:
            self.set_min_crossing(min_crossing)
        factory = {"device": device, "dtype": dtype}
        self.term_centres = nn.Parameter(torch.empty(self.offsets[-1], **factory))
        self.term_widths = nn.Parameter(torch.empty(self.offsets[-1], **factory))
        self.singletons = nn.Parameter(torch.empty(self.n_rules, n_outputs, **factory))
        self.term_slopes = nn.Parameter(torch.empty(self.offsets[-1], **factory)) if membership == "gbell" else None
        shape = (self.n_rules, self.n_inputs, n_outputs)
        self.coefficients = nn.Parameter(torch.empty(shape, **factory)) if order else None
        offsets = torch.tensor(self.offsets[:-1], dtype=torch.long)
        self.register_buffer("rule_index", (table + offsets).to(device), persistent=False)
        self.rulebase = None
        self.reset_parameters()

    def reset_parameters(self) -> None:
        """Terms evenly spread over each universe (crossing at 0.5), singletons standard normal."""
        with torch.no_grad():
            for m, t in enumerate(self.term_counts):
                lo, hi = self.universes[m] if self.universes is not None else (-1.0, 1.0)
                s = self.term_slice(m)
                self.term_centres[s] = torch.linspace(lo, hi, t) if t > 1 else (lo + hi) / 2
                self.term_widths[s] = max(crossing_width((hi - lo) / max(t - 1, 1)), self.width_floor)
            self.singletons.normal_()
        self.reset_extra_parameters_()

    def extra_repr(self) -> str:
        return (
            f"term_counts={self.term_counts}, n_rules={self.n_rules}, n_outputs={self.n_outputs}, "
            f"constrained={self.constrained}, width_floor={self.width_floor}" + self.variant_repr()
        )

    def set_min_crossing(self, min_crossing: float | Sequence[float]) -> None:
        """Set the floor of every neighbouring pair's crossing, one for all inputs or one per input (the
        coverage floor; :data:`MIN_CROSSING`), rebuilding :attr:`constraints`; call :meth:`constrain_` after."""
        floors = [float(min_crossing)] * self.n_inputs if isinstance(min_crossing, int | float) else list(min_crossing)
        if len(floors) != self.n_inputs or not all(0 <= f < 1 for f in floors):
            raise ValueError(f"min_crossing must be in [0, 1) for each of the {self.n_inputs} inputs, got {floors}")
        self.min_crossings = tuple(floors)
        self._build_constraints()

    def anchor_terms_(self, anchors: Sequence[Sequence[float]] | None = None) -> None:
        """Anchor every input's terms (:class:`PartitionConstraints` ``anchors``) at ``anchors`` (one sequence of
        T_m centres per input) or, by default, at the centres they have now (call it on the untrained Table 1);
        ``[]`` removes the anchoring. Rebuilds :attr:`constraints` with the same crossing floors; call
        :meth:`constrain_` after.

        Raises:
            ValueError: an input's anchors are not its T_m ordered centres from one edge of its universe to the
                other, at least the smallest gap apart.
        """
        if self.universes is None:
            raise ValueError("anchoring needs the universes of the inputs")
        if anchors is None:
            current = self.term_centres.detach().double().cpu()
            anchors = [current[self.term_slice(m)].tolist() for m in range(self.n_inputs)]
        if len(anchors) == 0:
            self.anchors = None
        elif len(anchors) != self.n_inputs:
            raise ValueError(f"anchors: one sequence per input ({self.n_inputs}), got {len(anchors)}")
        else:
            self.anchors = tuple(tuple(float(a) for a in row) for row in anchors)
        self._build_constraints()

    def _build_constraints(self) -> None:
        """:attr:`constraints` from the universes, term counts, :attr:`min_crossings` and :attr:`anchors`."""
        anchors = self.anchors if self.anchors is not None else (None,) * self.n_inputs
        rows = zip(self.universes, self.term_counts, self.min_crossings, anchors, strict=True)
        self.constraints = tuple(PartitionConstraints.for_universe(lo, hi, t, f, a) for (lo, hi), t, f, a in rows)

    def term_slice(self, m: int) -> slice:
        """Where input m's terms sit in ``term_centres`` / ``term_widths``."""
        return slice(self.offsets[m], self.offsets[m + 1])

    def sum_over_terms(self, per_rule: torch.Tensor) -> torch.Tensor:
        """``(N, M)`` per-rule gradient -> ``(T,)``: each term gets the sum over the (rule, input) pairs that use it
        (the chain rule through the gather of :attr:`centres` / :attr:`widths`)."""
        zeros = torch.zeros_like(self.term_centres, dtype=per_rule.dtype)  # summed in the gradient's own dtype
        return zeros.index_add(0, self.rule_index.reshape(-1), per_rule.reshape(-1))

    # --- the per-rule view: TSFuzzyLayer's forward reads these ---------------------------------------------

    @property
    def centres(self) -> torch.Tensor:
        """``(N, M)`` centre of the term each rule uses on each input."""
        return self.term_centres[self.rule_index]

    @property
    def widths(self) -> torch.Tensor:
        """``(N, M)`` width of the term each rule uses on each input."""
        return self.term_widths[self.rule_index]

    @property
    def slopes(self) -> torch.Tensor | None:
        """``(N, M)`` slope of the gbell term each rule uses on each input (``None`` for Gaussians)."""
        return None if self.term_slopes is None else self.term_slopes[self.rule_index]

    # --- storage -----------------------------------------------------------------------------------------

    shares_terms = True

    def premise_parameters(self) -> dict[str, nn.Parameter]:
        """``term_centres``, ``term_widths`` (and ``term_slopes`` for gbell), each ``(T,)``."""
        found = {"term_centres": self.term_centres, "term_widths": self.term_widths, "term_slopes": self.term_slopes}
        return {name: p for name, p in found.items() if p is not None}

    def gather_rule_gradient(self, per_rule: torch.Tensor) -> torch.Tensor:
        """``(N, M) -> (T,)``: :meth:`sum_over_terms`."""
        return self.sum_over_terms(per_rule)

    # --- constraints -------------------------------------------------------------------------------------

    @torch.no_grad()
    def constrain_(self) -> None:
        """Width floor, singletons inside the output universe (:func:`singleton_bounds`), and
        (``constrained``) the strong partition of every input, in place."""
        clamp_singletons_(self, self.singletons)
        self.term_widths.clamp_(min=self.width_floor)
        if self.term_slopes is not None:
            self.term_slopes.clamp_(min=SLOPE_FLOOR)
        if self.constrained:
            self.project_terms_(self.term_centres.unsqueeze(0), self.term_widths.unsqueeze(0))

    def project_terms_(self, centres: torch.Tensor, widths: torch.Tensor) -> None:
        """Apply every input's constraints to ``(P, T)`` term centres and widths of P candidates, in place."""
        for m, c in enumerate(self.constraints or ()):
            s = self.term_slice(m)
            block_c, block_w = centres[:, s].clone(), widths[:, s].clone()
            project_partition_(block_c, block_w, c, self.width_floor)
            centres[:, s], widths[:, s] = block_c, block_w

    def constraint_violations(self, tol: float = 1e-9) -> list[str]:
        """What breaks the strong partition now, every constraint of :class:`PartitionConstraints` checked as
        stated (empty when all hold, to ``tol``); measured also for an unconstrained layer (then it says how far
        training left the partition)."""
        problems = []
        for m, c in enumerate(self.constraints or ()):
            s = self.term_slice(m)
            a = self.term_centres.detach()[s].double()
            b = self.term_widths.detach()[s].double()
            where = f"input {m}"
            if len(a) > 1 and (abs(a[0] - c.lo) > tol or abs(a[-1] - c.hi) > tol):
                problems.append(f"{where}: end centres {a[0]:.6g}, {a[-1]:.6g} are not at the universe's edges")
            gaps = a[1:] - a[:-1]
            if len(gaps) and gaps.min() < c.min_gap - tol:
                problems.append(f"{where}: centres {a.tolist()} closer than {c.min_gap:.6g} or out of order")
            if c.anchors is not None and len(a) > 2:
                lo_box, hi_box = torch.tensor(c.anchors[:-2]).to(a), torch.tensor(c.anchors[2:]).to(a)
                inner = a[1:-1]
                if ((inner < lo_box - tol) | (inner > hi_box + tol)).any():
                    problems.append(f"{where}: centres {a.tolist()} past their anchors' boxes {list(c.anchors)}")
            if b.min() < self.width_floor - tol:
                problems.append(f"{where}: a width below the floor {self.width_floor}")
            if len(a) > 1:
                lower, upper = c.width_bounds(a, self.width_floor)
                if ((b < lower - tol) | (b > upper + tol)).any():
                    pairs = zip(lower.tolist(), upper.tolist(), strict=True)
                    bounds = [(round(lo, 4), round(hi, 4)) for lo, hi in pairs]
                    widths = [round(x, 4) for x in b.tolist()]
                    problems.append(f"{where}: widths {widths} outside their bounds {bounds}")
        return problems

    # --- flat parameter vectors (for black-box tuners: P candidates at once) ------------------------------
    # flat_parameters / load_flat_ / n_flat are the base's: [term_centres (T), term_widths (T), singletons (N*K)].

    def expand(self, theta: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Per-rule parameters of P candidates: ``(P, D) -> (P, N, M), (P, N, M), (P, N, K)``.

        Centres and widths are gathered through ``rule_index``; a :class:`TSFuzzyLayer` loaded with candidate
        p's three blocks computes the same output as this layer loaded with ``theta[p]``.
        """
        t = self.offsets[-1]
        index = self.rule_index.to(theta.device)
        centres, widths = theta[:, :t][:, index], theta[:, t : 2 * t][:, index]
        return centres, widths, theta[:, 2 * t :].reshape(-1, self.n_rules, self.n_outputs)

    @torch.no_grad()
    def project_(self, theta: torch.Tensor) -> torch.Tensor:
        """Map ``(P, D)`` candidates onto the constraints (width floor always, partition when ``constrained``),
        in place; returns ``theta``."""
        t = self.offsets[-1]
        centres, widths = theta[:, :t].clone(), theta[:, t : 2 * t].clone()
        widths.clamp_(min=self.width_floor)
        if self.order == 0:
            clamp_singletons_(self, theta[:, 2 * t :])
        if self.constrained:
            self.project_terms_(centres, widths)
        theta[:, :t], theta[:, t : 2 * t] = centres, widths
        return theta


__all__ = [
    "FuzzyLayer",
    "PartitionConstraints",
    "SharedTermLayer",
    "constrain_",
    "crossing_memberships",
    "eq17_gradients",
    "parameter_groups",
    "project_partition_",
    "clamp_singletons_",
    "singleton_bounds",
]

#: Any of the layers: what the trainers, the controller file, the exports and the views accept.
FuzzyLayer = FuzzyLayerBase


def parameter_groups(layer: FuzzyLayer) -> tuple[nn.Parameter, nn.Parameter, nn.Parameter]:
    """The layer's (centres, widths, singletons) parameters: :meth:`FuzzyLayerBase.parameter_groups`."""
    return layer.parameter_groups()


def constrain_(layer: FuzzyLayer) -> None:
    """After an update: :meth:`FuzzyLayerBase.constrain_` (the width floor, the singletons in the output universe,
    and the partition of shared terms)."""
    layer.constrain_()

