"""The one optimiser factory of the trainer: any ``torch.optim`` class by name, or ``"jang"`` (Jang's normalised
step), with one parameter group per named parameter of the layer (centres, widths, slopes, singletons,
coefficients) so that each group has its own step size and Jang's step-size rule scales them all.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping

import torch

JANG = "jang"


class NormalisedStep(torch.optim.Optimizer):
    """Jang's premise step: the parameters move against the gradient by their group's ``lr`` times the unit
    vector of the whole gradient, Delta theta = -k g / ||g|| (k = ``lr``, the "step size" of MATLAB's ``anfis``;
    with one ``lr`` for every group the step has length k). ||g|| is taken over the groups that move (``lr`` > 0),
    so a group held still (the hybrid rule's least-squares consequents) does not shorten the others' step."""

    def __init__(self, params: Iterable, lr: float = 0.01) -> None:
        if not lr > 0:
            raise ValueError(f"lr must be > 0, got {lr}")
        super().__init__(params, {"lr": lr})

    @torch.no_grad()
    def step(self, closure: Callable | None = None) -> None:
        moving = [g for g in self.param_groups if g["lr"] > 0]
        grads = [p.grad for g in moving for p in g["params"] if p.grad is not None]
        if not grads:
            return None
        norm = torch.sqrt(sum(g.square().sum() for g in grads))
        if not norm > 0:
            return None
        for group in moving:
            for p in group["params"]:
                if p.grad is not None:
                    p.sub_(p.grad * (group["lr"] / norm))
        return None


def optimizer_problem(name: str) -> str | None:
    """None when ``name`` is ``"jang"`` or a ``torch.optim`` optimiser class, else what is wrong (one line)."""
    if name.lower() == JANG:
        return None
    cls = getattr(torch.optim, name, None)
    if isinstance(cls, type) and issubclass(cls, torch.optim.Optimizer):
        return None
    return f"unknown torch.optim optimiser {name!r} (Adam, SGD, AdamW, RMSprop, ..., or jang)"


def make_optimizer(
    params: Mapping[str, torch.nn.Parameter], name: str, lrs: Mapping[str, float]
) -> torch.optim.Optimizer:
    """``name`` (``"jang"``: :class:`NormalisedStep`, else ``torch.optim.<name>``) over one group per parameter:
    ``{"params": [p], "name": n, "lr": lrs[n], "base_lr": lrs[n]}`` (``base_lr``: the step before Jang's rule
    scales it). A group with lr 0 is kept still (its parameter is solved elsewhere).

    Raises:
        ValueError: an unknown optimiser name (:func:`optimizer_problem`).
    """
    problem = optimizer_problem(name)
    if problem:
        raise ValueError(problem)
    groups = [{"params": [p], "name": n, "lr": lrs[n], "base_lr": lrs[n]} for n, p in params.items()]
    default = max(lrs[n] for n in params)
    cls = NormalisedStep if name.lower() == JANG else getattr(torch.optim, name)
    return cls(groups, lr=default)
