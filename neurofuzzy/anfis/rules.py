"""Reading and pruning the fitted rules of an estimator's layer (per-rule or shared terms, any variant)."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from neurofuzzy.fuzzy.layer import TSFuzzyLayer
from neurofuzzy.fuzzy.shared_layer import FuzzyLayer, SharedTermLayer
from neurofuzzy.fuzzy.variables import attach_variables


@torch.no_grad()
def firing_summary(layer: FuzzyLayer, x: torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
    """For rows ``x`` ``(B, M)``: each rule's largest normalised firing strength ``(N,)`` and the share of rows on
    which it fires most ``(N,)`` (shares sum to 1)."""
    w = layer.firing_strengths(x)
    top = torch.bincount(w.argmax(1), minlength=layer.n_rules).to(torch.float64) / max(len(x), 1)
    return w.amax(0).cpu().numpy(), top.cpu().numpy()


def rule_table(layer: FuzzyLayer, share: np.ndarray, names: list[str], outputs: list[str]) -> list[dict[str, Any]]:
    """One dict per rule: ``terms`` (per input: centre, width, and slope for gbell, in the data's units),
    ``constant`` (per output) and ``linear`` (per output, per input; order 1), ``share`` (of the training rows on
    which the rule fires most). ``pandas.DataFrame(rules)`` tabulates them."""
    centres, widths = layer.centres.detach().cpu().numpy(), layer.widths.detach().cpu().numpy()
    slopes = None if layer.membership != "gbell" else layer.slopes.detach().cpu().numpy()
    singletons = layer.singletons.detach().cpu().numpy()
    coefficients = None if layer.coefficients is None else layer.coefficients.detach().cpu().numpy()
    table = []
    for n in range(layer.n_rules):
        terms = {}
        for m, name in enumerate(names):
            term = {"centre": float(centres[n, m]), "width": float(widths[n, m])}
            if slopes is not None:
                term["slope"] = float(slopes[n, m])
            terms[name] = term
        rule: dict[str, Any] = {"rule": n, "terms": terms, "share": float(share[n])}
        rule["constant"] = {o: float(singletons[n, k]) for k, o in enumerate(outputs)}
        if coefficients is not None:
            rule["linear"] = {o: {nm: float(coefficients[n, m, k]) for m, nm in enumerate(names)}
                              for k, o in enumerate(outputs)}  # fmt: skip
        table.append(rule)
    return table


@torch.no_grad()
def keep_rules(layer: FuzzyLayer, keep: np.ndarray) -> FuzzyLayer:
    """A new layer of the same kind with only the rules ``keep`` (indices), parameters copied."""
    index = torch.as_tensor(np.asarray(keep, dtype=np.int64), device=layer.singletons.device)
    factory = {"dtype": layer.singletons.dtype, "device": layer.singletons.device}
    common = {"width_floor": layer.width_floor, "membership": layer.membership, "order": layer.order, **factory}
    if layer.shares_terms:
        table = (layer.rule_index - torch.tensor(layer.offsets[:-1], device=index.device))[index]
        new = SharedTermLayer(layer.term_counts, table.cpu(), layer.n_outputs, constrained=False, **common)
        for name in ("term_centres", "term_widths", "term_slopes"):
            if getattr(new, name, None) is not None:
                getattr(new, name).copy_(getattr(layer, name))
    else:
        new = TSFuzzyLayer(layer.n_inputs, len(index), layer.n_outputs, **common)
        for name in ("centres", "widths", "slopes"):
            if getattr(new, name, None) is not None:
                getattr(new, name).copy_(getattr(layer, name)[index])
    new.singletons.copy_(layer.singletons[index])
    if layer.coefficients is not None:
        new.coefficients.copy_(layer.coefficients[index])
    v = getattr(layer, "variables", None)
    if v is not None:
        attach_variables(new, input_names=v.input_names, universes=v.universes, output_names=v.output_names)
    return new
