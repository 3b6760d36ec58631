"""Rules from clusters (MATLAB ``genfis`` with subtractive clustering or FCM): one rule per cluster in the joint
input space, each rule with its own Gaussian (or gbell) per input, centred on the cluster's centre, as wide as the
cluster's spread — so the rule count no longer grows as n_terms^inputs.

- :func:`subtractive_clustering` (Chiu 1994, as MATLAB's ``subclust``): the data's density picks the centres and
  their number (``radius``, the range of influence as a share of each input's range).
- :func:`fuzzy_c_means` (Bezdek 1981, as MATLAB's ``fcm``): ``n_clusters`` centres and soft memberships.
- :func:`kmeans` (scikit-learn's ``KMeans``; the optional ``sklearn`` extra).

All take standardised or raw ``X`` ``(B, M)`` float64 numpy arrays and return centres ``(N, M)`` and widths
``(N, M)`` (standard deviations of a Gaussian, in X's units). :func:`cluster_layer` turns them into a per-rule
:class:`~neurofuzzy.fuzzy.layer.TSFuzzyLayer`.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from neurofuzzy.fuzzy.layer import TSFuzzyLayer
from neurofuzzy.fuzzy.variables import attach_variables

CLUSTERINGS = ("subtractive", "fcm", "kmeans")

#: A half width at membership 0.5 of a generalised bell with the same 0.5-crossing as a Gaussian of width s:
#: a = s sqrt(2 ln 2).
GBELL_PER_SIGMA = math.sqrt(2 * math.log(2))


def _square_distances(x: np.ndarray, c: np.ndarray) -> np.ndarray:
    """||x_i - c_j||^2: ``(B, M), (N, M) -> (B, N)``, never negative."""
    d = (x * x).sum(1)[:, None] - 2 * x @ c.T + (c * c).sum(1)[None, :]
    return np.maximum(d, 0.0)


def subtractive_clustering(
    x: np.ndarray,
    radius: float = 0.5,
    squash: float = 1.25,
    accept: float = 0.5,
    reject: float = 0.15,
    max_clusters: int | None = None,
    chunk: int = 2048,
) -> tuple[np.ndarray, np.ndarray]:
    """Chiu's subtractive clustering, MATLAB ``subclust``'s algorithm and defaults.

    The data are scaled to the unit box; each row's potential is P_i = sum_j exp(-4 ||x_i - x_j||^2 / r_a^2).
    The row of highest potential P* becomes a centre and every potential drops by P* exp(-4 ||x_i - c||^2 / r_b^2)
    (r_b = ``squash`` r_a). The next highest is accepted above ``accept`` x P_1*, ends the search below
    ``reject`` x P_1*, and in between is accepted only if d_min / r_a + P / P_1* >= 1 (d_min: its distance to the
    nearest centre), else its potential is set to 0 and the next is tried. Widths, as ``subclust``:
    sigma_m = r_a (max_m - min_m) / sqrt(8), the same for every cluster.

    Args:
        radius: r_a, a share of each input's range (MATLAB's default 0.5; smaller gives more clusters).
        max_clusters: stop after this many centres (None: no limit).
        chunk: rows per block of the (B, B) potential computation (memory ``chunk x B``).

    Returns:
        centres ``(N, M)`` (rows of x) and widths ``(N, M)``, in x's units.
    """
    if not radius > 0:
        raise ValueError(f"radius must be > 0, got {radius!r}")
    lo, hi = x.min(0), x.max(0)
    span = np.where(hi > lo, hi - lo, 1.0)
    u = (x - lo) / span
    alpha, beta = 4.0 / radius**2, 4.0 / (squash * radius) ** 2
    potential = np.concatenate(
        [np.exp(-alpha * _square_distances(u[s : s + chunk], u)).sum(1) for s in range(0, len(u), chunk)]
    )
    first = float(potential.max())
    chosen: list[int] = []
    while max_clusters is None or len(chosen) < max_clusters:
        k = int(np.argmax(potential))
        p = float(potential[k])
        if chosen and p <= reject * first:
            break
        if chosen and p < accept * first:
            d_min = math.sqrt(float(_square_distances(u[k : k + 1], u[chosen]).min()))
            if d_min / radius + p / first < 1.0:
                potential[k] = 0.0
                if float(potential.max()) <= 0.0:
                    break
                continue
        chosen.append(k)
        potential = potential - p * np.exp(-beta * _square_distances(u, u[k : k + 1])[:, 0])
    centres = x[chosen]
    widths = np.broadcast_to(radius * span / math.sqrt(8.0), centres.shape).copy()
    return centres, widths


def fuzzy_c_means(
    x: np.ndarray,
    n_clusters: int,
    m: float = 2.0,
    max_iter: int = 100,
    tol: float = 1e-6,
    random_state: int | None = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bezdek's fuzzy c-means (MATLAB ``fcm``): minimise J = sum_ij u_ij^m ||x_i - c_j||^2 with sum_j u_ij = 1.

    Alternates u_ij = 1 / sum_k (d_ij^2 / d_ik^2)^(1 / (m - 1)) (computed as a softmax of -log d^2 / (m - 1), finite
    for any distance) and c_j = sum_i u_ij^m x_i / sum_i u_ij^m, from ``n_clusters`` distinct rows drawn with
    ``random_state``, until no centre moves by more than ``tol`` (in x's units) or ``max_iter``.

    Returns:
        centres ``(N, M)``, widths ``(N, M)`` (the u^m-weighted standard deviation of each input around each
        centre) and memberships ``(B, N)``.
    """
    if not m > 1:
        raise ValueError(f"the fuzzifier m must be > 1, got {m!r}")
    n_clusters = min(int(n_clusters), len(x))
    rng = np.random.default_rng(random_state)
    _, first_rows = np.unique(x, axis=0, return_index=True)
    pick = rng.choice(np.sort(first_rows), size=min(n_clusters, len(first_rows)), replace=False)
    centres = x[np.sort(pick)].copy()
    u = _fcm_memberships(x, centres, m)
    for _ in range(max_iter):
        um = u**m
        new = (um.T @ x) / um.sum(0)[:, None]
        moved = float(np.abs(new - centres).max())
        centres = new
        u = _fcm_memberships(x, centres, m)
        if moved < tol:
            break
    um = u**m
    var = np.stack([(um[:, j : j + 1] * (x - centres[j]) ** 2).sum(0) for j in range(len(centres))])
    widths = np.sqrt(var / um.sum(0)[:, None])
    return centres, widths, u


def _fcm_memberships(x: np.ndarray, centres: np.ndarray, m: float) -> np.ndarray:
    d2 = np.maximum(_square_distances(x, centres), 1e-300)
    logits = -np.log(d2) / (m - 1)
    logits -= logits.max(1, keepdims=True)
    e = np.exp(logits)
    return e / e.sum(1, keepdims=True)


def kmeans(x: np.ndarray, n_clusters: int, random_state: int | None = 0) -> tuple[np.ndarray, np.ndarray]:
    """scikit-learn's ``KMeans`` (k-means++, 3 restarts): centres ``(N, M)`` and the standard deviation of each
    input over each cluster's rows ``(N, M)`` (0 for a cluster of one row: the caller floors it)."""
    try:
        from sklearn.cluster import KMeans
    except ImportError:
        raise ImportError("rules='kmeans' needs scikit-learn: pip install 'neurofuzzy[sklearn]'") from None
    n_clusters = min(int(n_clusters), len(np.unique(x, axis=0)))
    fit = KMeans(n_clusters=n_clusters, n_init=3, random_state=random_state).fit(x)
    centres, labels = fit.cluster_centers_, fit.labels_
    widths = np.stack(
        [x[labels == j].std(0) if (labels == j).any() else np.zeros(x.shape[1]) for j in range(n_clusters)]
    )
    return centres, widths


def cluster_layer(
    centres: np.ndarray,
    widths: np.ndarray,
    n_outputs: int = 1,
    *,
    membership: str = "gaussian",
    order: int = 1,
    width_floor: float = 1e-3,
    universes: list[tuple[float, float]] | None = None,
    device: torch.device | str | None = None,
    dtype: torch.dtype | None = torch.float64,
) -> TSFuzzyLayer:
    """A per-rule layer with one rule per cluster: rule n's term on input m is centred on ``centres[n, m]`` with
    Gaussian width ``widths[n, m]`` (gbell: half width a = s sqrt(2 ln 2), the same 0.5-crossing, slope 2);
    consequents 0. Shapes ``(N, M)``; widths floored at ``width_floor``."""
    n_rules, n_inputs = centres.shape
    layer = TSFuzzyLayer(n_inputs, n_rules, n_outputs, width_floor=width_floor, membership=membership,
                         order=order, device=device, dtype=dtype)  # fmt: skip
    scale = GBELL_PER_SIGMA if membership == "gbell" else 1.0
    with torch.no_grad():
        layer.centres.copy_(torch.as_tensor(centres))
        layer.widths.copy_(torch.as_tensor(widths * scale).clamp_min(width_floor))
        layer.singletons.zero_()
    if universes is None:
        lo, hi = centres.min(0), centres.max(0)
        universes = [(float(a), float(b) if b > a else float(a) + 1.0) for a, b in zip(lo, hi, strict=True)]
    return attach_variables(layer, universes=universes)
