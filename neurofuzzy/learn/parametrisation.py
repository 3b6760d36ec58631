"""What a black-box tuner optimises: a flat vector θ per candidate, mapped to a controller's parameters.

The tuner (:mod:`neurofuzzy.learn.tuning`) knows nothing about fuzzy layers. It asks a
:class:`Parametrisation` for five things:

==========================  ======================================================================================
member                      job
==========================  ======================================================================================
``dim``                     D, the length of θ
``initial()``               θ ``(D,)`` of the controller as it is now (the search starts there)
``project(theta)``          ``(P, D) -> (P, D)``: the nearest feasible θ of every candidate (width floor, the
                            strong-partition constraints of shared terms, ...); idempotent. Every candidate is
                            projected before it is simulated, so the constraints hold for every controller driven
``population(theta)``       ``(P, D)`` -> a controller callable ``(P*S, M) -> (P*S, K)`` for P candidates, each on
                            its own block of S robots (:mod:`neurofuzzy.learn.population`)
``load(theta)``             write one θ ``(D,)`` into the controller (in place)
==========================  ======================================================================================

For a Takagi–Sugeno system it is enough to subclass :class:`RuleParametrisation` and give ``dim``,
``initial``, ``project``, ``load`` and ``to_rules`` (θ ``(P, D)`` -> centres ``(P, N, M)``, widths
``(P, N, M)``, singletons ``(P, N, K)``); ``population`` is then the batched TS forward of
:class:`~neurofuzzy.learn.population.TSPopulation`. :class:`PerRuleParametrisation` does this for the paper's
per-rule :class:`~neurofuzzy.fuzzy.layer.TSFuzzyLayer` (105 parameters), :class:`SharedTermParametrisation` for
the shared-term :class:`~neurofuzzy.fuzzy.shared_layer.SharedTermLayer` (41: one set of terms per input, tied
across the rules), with its strong partition as ``project``.
:class:`ModuleParametrisation` takes any other ``nn.Module`` controller (all of its parameters, evaluated with
``torch.func.vmap``).

θ is in *scaled* units, parameter = scale · θ, so that one step size σ means a comparable move of every
parameter (CMA-ES starts isotropic): see :class:`PerRuleParametrisation`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Protocol, runtime_checkable

import torch
from torch import nn

from neurofuzzy.fuzzy.layer import TSFuzzyLayer
from neurofuzzy.fuzzy.shared_layer import FuzzyLayer, SharedTermLayer, singleton_bounds
from neurofuzzy.learn.population import PopulationController, TSPopulation


@runtime_checkable
class Parametrisation(Protocol):
    """The interface the tuner uses (see the module docstring). θ tensors are float64 on the CPU."""

    @property
    def dim(self) -> int: ...

    def initial(self) -> torch.Tensor: ...

    def project(self, theta: torch.Tensor) -> torch.Tensor: ...

    def population(self, theta: torch.Tensor, dtype: torch.dtype | None = None) -> PopulationController: ...

    def load(self, theta: torch.Tensor) -> None: ...


class RuleParametrisation(ABC):
    """Base of the parametrisations of a TS system: ``population`` through :meth:`to_rules`."""

    @property
    @abstractmethod
    def dim(self) -> int: ...

    @abstractmethod
    def initial(self) -> torch.Tensor:
        """θ ``(D,)`` float64 of the controller as it is."""

    @abstractmethod
    def project(self, theta: torch.Tensor) -> torch.Tensor:
        """``(P, D) -> (P, D)``: the nearest feasible θ of every row (idempotent)."""

    @abstractmethod
    def to_rules(self, theta: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """θ ``(P, D)`` -> centres ``(P, N, M)``, widths ``(P, N, M)``, singletons ``(P, N, K)``."""

    @abstractmethod
    def load(self, theta: torch.Tensor) -> None:
        """Write θ ``(D,)`` into the controller, in place."""

    def population(self, theta: torch.Tensor, dtype: torch.dtype | None = None) -> PopulationController:
        """The P candidates of ``theta`` ``(P, D)`` as one controller callable (in ``dtype``, default float64)."""
        centres, widths, singletons = (t.to(dtype=dtype) for t in self.to_rules(theta))
        return TSPopulation(centres, widths, singletons)


def _power_of_two(scale: torch.Tensor) -> torch.Tensor:
    """The power of two nearest to each ``scale`` in log: multiplying and dividing by it is exact."""
    return torch.exp2(torch.round(torch.log2(scale)))


def _check_theta(theta: torch.Tensor, dim: int) -> torch.Tensor:
    if theta.dim() != 2 or theta.shape[1] != dim:
        raise ValueError(f"expected theta of shape (P, {dim}), got {tuple(theta.shape)}")
    return theta.to(torch.float64)


def _default_input_scales(layer: FuzzyLayer) -> torch.Tensor:
    """``(M,)``: input m's mean preset width (from ``layer.rulebase``), else the layer's mean width now."""
    rb = layer.rulebase
    if rb is not None:
        _, widths, _ = rb.preset_parameters()
        return torch.tensor(widths, dtype=torch.float64).mean(0)
    return layer.widths.detach().to("cpu", torch.float64).mean(0)


def _default_singleton_scale(layer: FuzzyLayer) -> float:
    """The spacing of the output labels, else the standard deviation of the singletons now (1 if that is 0)."""
    rb = layer.rulebase
    if rb is not None and len(rb.labels) > 1:
        values = sorted(rb.labels.values())
        return (values[-1] - values[0]) / (len(values) - 1)
    std = float(layer.singletons.detach().to("cpu", torch.float64).std()) if layer.n_rules > 1 else 0.0
    return std if std > 0 else 1.0


def _scales(
    layer: FuzzyLayer, input_scales: torch.Tensor | None, singleton_scale: float | None
) -> tuple[torch.Tensor, float]:
    """The per-input scale ``(M,)`` and the singleton scale, defaulted and rounded to powers of two."""
    f64 = torch.float64
    if input_scales is None:
        input_scales = _default_input_scales(layer)
    input_scales = torch.as_tensor(input_scales, dtype=f64).reshape(layer.n_inputs)
    if singleton_scale is None:
        singleton_scale = _default_singleton_scale(layer)
    if not bool((input_scales > 0).all()) or not singleton_scale > 0:
        raise ValueError(f"scales must be > 0, got {input_scales.tolist()} and {singleton_scale}")
    return _power_of_two(input_scales), float(_power_of_two(torch.tensor(float(singleton_scale), dtype=f64)))


class PerRuleParametrisation(RuleParametrisation):
    """Every centre, width and singleton of a per-rule :class:`TSFuzzyLayer` (D = 2NM + NK, 105 for the paper).

    θ = [centres (N·M), widths (N·M), singletons (N·K)], each divided by its scale, a power of two (so that
    θ ↔ parameters is exact in floating point: the start θ loads back into the very same layer, bit for bit):

    =============  =========================================================================================
    group          scale (default): the power of two nearest (in log) to
    =============  =========================================================================================
    centres        input m's mean preset width (from ``layer.rulebase``: 12.74 deg for theta_obs -> 16,
                   6.37 units for d_obs -> 8 in the paper's table), else the layer's mean width of input m now
    widths         the same per-input scale
    singletons     the spacing of the output labels (135/7 = 19.29 deg for the paper's 15 labels -> 16), else
                   the standard deviation of the layer's singletons now (1 if that is 0)
    =============  =========================================================================================

    So σ = 0.1 moves a theta_obs centre by about 1.6°, a d_obs centre by 0.8 units and a singleton by 1.6°.
    ``project`` raises every width to the layer's ``width_floor`` and clips every singleton into the output
    universe (:func:`~neurofuzzy.fuzzy.shared_layer.singleton_bounds`), as the gradient trainers do.

    Args:
        layer: the layer to tune; :meth:`load` writes into it.
        input_scales: ``(M,)`` override of the per-input scale (input units; rounded to a power of two).
        singleton_scale: override of the singleton scale (output units; rounded to a power of two).
    """

    def __init__(
        self, layer: TSFuzzyLayer, input_scales: torch.Tensor | None = None, singleton_scale: float | None = None
    ) -> None:
        self.layer = layer
        n, m, k = layer.n_rules, layer.n_inputs, layer.n_outputs
        self.shape = (n, m, k)
        f64 = torch.float64
        input_scales, singleton_scale = _scales(layer, input_scales, singleton_scale)
        per_input = input_scales.expand(n, m).reshape(-1)  # (N*M,), rule-major like centres.reshape(-1)
        self.scale = torch.cat([per_input, per_input, torch.full((n * k,), float(singleton_scale), dtype=f64)])
        self.width_floor = layer.width_floor

    @property
    def dim(self) -> int:
        n, m, k = self.shape
        return 2 * n * m + n * k

    def initial(self) -> torch.Tensor:
        lay = self.layer
        flat = torch.cat([p.detach().to("cpu", torch.float64).reshape(-1) for p in (lay.centres, lay.widths,
                                                                                      lay.singletons)])  # fmt: skip
        return flat / self.scale

    def _split(self, theta: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        n, m, k = self.shape
        values = _check_theta(theta, self.dim) * self.scale  # (P, D), parameter units
        p = values.shape[0]
        c, w, s = values.split([n * m, n * m, n * k], dim=1)
        return c.reshape(p, n, m), w.reshape(p, n, m), s.reshape(p, n, k)

    def project(self, theta: torch.Tensor) -> torch.Tensor:
        theta = _check_theta(theta, self.dim).clone()
        n, m, _ = self.shape
        widths = theta[:, n * m : 2 * n * m]  # a view: scaled widths
        floor = self.width_floor / self.scale[n * m : 2 * n * m]
        widths.copy_(torch.maximum(widths, floor))
        bounds = singleton_bounds(self.layer)
        if bounds is not None:  # the output universe, as the gradient trainers keep it (constrain_)
            singletons = theta[:, 2 * n * m :]  # a view: scaled singletons
            scale = self.scale[2 * n * m :]
            singletons.copy_(torch.minimum(torch.maximum(singletons, bounds[0] / scale), bounds[1] / scale))
        return theta

    def to_rules(self, theta: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        return self._split(theta)

    @torch.no_grad()
    def load(self, theta: torch.Tensor) -> None:
        c, w, s = self._split(theta.reshape(1, -1))
        lay = self.layer
        for param, value in zip((lay.centres, lay.widths, lay.singletons), (c[0], w[0], s[0]), strict=True):
            param.copy_(value.to(param))


class SharedTermParametrisation(RuleParametrisation):
    """The terms and singletons of a :class:`~neurofuzzy.fuzzy.shared_layer.SharedTermLayer` (D = 2T + NK: 41
    for the paper's 7 + 3 terms and 21 rules), through the layer's flat API.

    θ = ``layer.flat_parameters()`` = [term centres (T), term widths (T), singletons (N·K)], each divided by its
    scale, chosen as in :class:`PerRuleParametrisation` (a term of input m has input m's scale), so that one σ
    means the same move in either layout. ``project`` is ``layer.project_``: the width floor, the singletons in
    the output universe and, for a
    constrained layer, the strong partition of every input (end terms at the universe edges, ordered centres,
    neighbours crossing), so every candidate driven is a controller the layer itself could hold.
    ``to_rules`` is ``layer.expand`` (the shared terms gathered per rule).

    Args:
        layer: the layer to tune (Gaussian, zero order); :meth:`load` writes into it.
        input_scales, singleton_scale: as for :class:`PerRuleParametrisation`.
    """

    def __init__(
        self, layer: SharedTermLayer, input_scales: torch.Tensor | None = None, singleton_scale: float | None = None
    ) -> None:
        self.layer = layer
        input_scales, singleton_scale = _scales(layer, input_scales, singleton_scale)
        per_term = torch.cat([input_scales[m].expand(t) for m, t in enumerate(layer.term_counts)])  # (T,)
        singletons = torch.full((layer.n_rules * layer.n_outputs,), singleton_scale, dtype=torch.float64)
        self.scale = torch.cat([per_term, per_term, singletons])

    @property
    def dim(self) -> int:
        return self.layer.n_flat

    def initial(self) -> torch.Tensor:
        return self.layer.flat_parameters().to("cpu", torch.float64) / self.scale

    def project(self, theta: torch.Tensor) -> torch.Tensor:
        values = _check_theta(theta, self.dim) * self.scale  # a new tensor: the caller's θ is left as it is
        return self.layer.project_(values) / self.scale

    def to_rules(self, theta: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        return self.layer.expand(_check_theta(theta, self.dim) * self.scale)

    def load(self, theta: torch.Tensor) -> None:
        self.layer.load_flat_(theta.reshape(-1).to(torch.float64) * self.scale)


class ModuleParametrisation:
    """Any ``nn.Module`` controller ``(B, M) -> (B, K)``: θ is all of its parameters, flattened, unscaled.

    Candidates run together with ``torch.func.vmap`` over ``torch.func.functional_call``. ``project`` is the
    identity unless a ``projection`` ``(P, D) -> (P, D)`` is given. Slower than a :class:`RuleParametrisation`
    for a TS layer, but it takes anything (a small network, a first-order TS layer ...).
    """

    def __init__(self, module: nn.Module, projection=None) -> None:
        self.module = module
        self.names = [name for name, _ in module.named_parameters()]
        self.shapes = [p.shape for _, p in module.named_parameters()]
        self.sizes = [p.numel() for _, p in module.named_parameters()]
        self.projection = projection

    @property
    def dim(self) -> int:
        return sum(self.sizes)

    def initial(self) -> torch.Tensor:
        return torch.cat([p.detach().to("cpu", torch.float64).reshape(-1) for p in self.module.parameters()])

    def project(self, theta: torch.Tensor) -> torch.Tensor:
        theta = _check_theta(theta, self.dim)
        return theta if self.projection is None else self.projection(theta)

    def _params(self, theta: torch.Tensor, dtype: torch.dtype | None) -> dict[str, torch.Tensor]:
        p = theta.shape[0]
        ref = next(iter(self.module.parameters()))
        parts = _check_theta(theta, self.dim).to(device=ref.device, dtype=dtype or ref.dtype).split(self.sizes, 1)
        return {n: t.reshape(p, *s) for n, t, s in zip(self.names, parts, self.shapes, strict=True)}

    def population(self, theta: torch.Tensor, dtype: torch.dtype | None = None) -> PopulationController:
        params = self._params(theta, dtype)
        p = theta.shape[0]
        module = self.module

        def one(par: dict[str, torch.Tensor], x: torch.Tensor) -> torch.Tensor:
            return torch.func.functional_call(module, par, (x,))

        batched = torch.func.vmap(one)

        @torch.no_grad()
        def controller(x: torch.Tensor) -> torch.Tensor:
            x = x.to(next(iter(params.values())).dtype)
            y = batched(params, x.reshape(p, -1, x.shape[-1]))  # (P, S, K)
            return y.reshape(-1, y.shape[-1])

        return controller

    @torch.no_grad()
    def load(self, theta: torch.Tensor) -> None:
        values = self._params(theta.reshape(1, -1), None)
        for name, param in self.module.named_parameters():
            param.copy_(values[name][0])


def _paper_variant(layer: nn.Module) -> bool:
    return getattr(layer, "membership", "gaussian") == "gaussian" and getattr(layer, "order", 0) == 0


def parametrisation_for(controller: nn.Module) -> Parametrisation:
    """The default parametrisation of a controller: per-rule for a plain ``TSFuzzyLayer``, the shared terms for a
    ``SharedTermLayer`` (both Gaussian, zero order), else every parameter."""
    if type(controller) is TSFuzzyLayer and _paper_variant(controller):
        return PerRuleParametrisation(controller)
    if type(controller) is SharedTermLayer and _paper_variant(controller):
        return SharedTermParametrisation(controller)
    return ModuleParametrisation(controller)
