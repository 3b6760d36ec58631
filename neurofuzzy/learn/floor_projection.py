"""``--final-min-crossing``: a kept controller moved onto a coverage floor, keeping its control surface.

The floor (:meth:`~neurofuzzy.fuzzy.shared_layer.SharedTermLayer.set_min_crossing`) is a box on the term widths,
so projecting onto it widens terms, and a wider SL or ML term changes the steering wherever the obstacle is
near the heading. The consequents then no longer fit the premises they were tuned for. So after the premises
are projected the consequents are solved again, by weighted ridge least squares
(:func:`~neurofuzzy.learn.least_squares.least_squares_consequents`), so that the projected controller reproduces
the controller *before* the projection on the run's training states (demonstrations and aggregated samples, with
their sample weights). The safety phase then repairs, on the safety suites, what is left.

On the default run's training states the projection alone changes the steering by a weighted rms of 4.44°, and
the re-solved consequents bring that to 3.30°. On the human-like demonstrator's drives (seed 0, docs/safety.md)
the kept controller's validation collisions right after the projection drop from 49 to 21 of 900, and the safety
phase ends with none instead of 4.
"""

from __future__ import annotations

import math

import torch

from neurofuzzy.fuzzy.equations import weighted_loss
from neurofuzzy.fuzzy.shared_layer import SharedTermLayer
from neurofuzzy.learn.least_squares import least_squares_consequents, set_consequents_

#: The ridge of the re-solve, relative (:mod:`neurofuzzy.learn.least_squares`): only enough that a rule no training
#: state fires keeps its consequent.
RIDGE = 1e-6


def _rms(a: torch.Tensor, b: torch.Tensor, weights: torch.Tensor | None) -> float:
    """The weighted rms of ``a - b`` ``(B, K)`` over B rows, sqrt(2 V / mean(w)) from the fit's own loss V
    (:func:`~neurofuzzy.fuzzy.equations.weighted_loss`): the quantity the re-solve minimises."""
    w = None if weights is None else weights.to(a)
    mean_weight = 1.0 if w is None else float(w.mean())
    return math.sqrt(2 * float(weighted_loss(a, b, w)) / mean_weight)


@torch.no_grad()
def project_onto_crossing_floor_(
    layer: SharedTermLayer, floor: float, states: torch.Tensor, weights: torch.Tensor | None, ridge: float = RIDGE
) -> dict[str, float] | None:
    """Project ``layer`` onto a crossing ``floor`` on every input, in place, then re-solve its consequents so it
    reproduces its outputs before the projection on ``states`` ``(B, M)`` (sample ``weights`` ``(B,)`` or None;
    ``ridge`` relative, :mod:`neurofuzzy.learn.least_squares`), then apply the layer's constraints again (the
    singletons' universe).

    Returns the rms change of the outputs over ``states``, weighted by ``weights`` as the re-solve is (output
    units, degrees for the robot), after the projection alone (``"projected_rms"``) and after the consequents
    are re-solved (``"resolved_rms"``); or None when the layer already satisfies the floor: it is then left
    exactly as it was, so a resumed run that projects its already projected controller again changes nothing.
    """
    before = {k: v.clone() for k, v in layer.state_dict().items()}
    surface = layer(states)
    layer.set_min_crossing(floor)
    layer.constrain_()
    if all(torch.equal(before[k], v) for k, v in layer.state_dict().items()):
        return None
    projected_rms = _rms(layer(states), surface, weights)
    set_consequents_(layer, *least_squares_consequents(layer, states, surface, weights, ridge))
    layer.constrain_()
    return {"projected_rms": projected_rms, "resolved_rms": _rms(layer(states), surface, weights)}
