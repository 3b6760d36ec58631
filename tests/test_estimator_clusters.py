"""Rules from clusters: subtractive clustering and FCM against hand cases and an independent minimisation, the
KMeans rules and their missing-extra message, cluster layers (widths, gbell crossing), rules="auto", and
log-domain firing with 64 inputs against the direct product."""

import sys

import numpy as np
import pytest
import torch

from neurofuzzy import ANFISRegressor
from neurofuzzy.anfis.clustering import cluster_layer, fuzzy_c_means, kmeans, subtractive_clustering
from neurofuzzy.fuzzy.layer import TSFuzzyLayer
from neurofuzzy.fuzzy.shared_layer import SharedTermLayer


def test_subtractive_clustering_hand_case():
    # Potentials (r_a = 0.5, alpha = 16): 0.1 and 0.9 tie at 1 + 2 exp(-0.16) = 2.704 (+ far terms); after
    # subtracting 2.704 exp(-10.24 d^2) (r_b = 0.625) 0.9 keeps 2.70 > 0.5 P1 and is accepted; then every other
    # point is left below 0 (< 0.15 P1) and the search ends.
    x = np.array([[0.0], [0.1], [0.2], [0.8], [0.9], [1.0]])
    centres, widths = subtractive_clustering(x, radius=0.5)
    np.testing.assert_allclose(centres[:, 0], [0.1, 0.9])
    np.testing.assert_allclose(widths, np.full((2, 1), 0.5 * 1.0 / np.sqrt(8)))  # subclust: r_a (max - min) / sqrt 8
    assert len(subtractive_clustering(x, radius=0.5, max_clusters=1)[0]) == 1
    assert len(subtractive_clustering(x, radius=0.05)[0]) > 2  # a smaller radius gives more clusters


def test_fuzzy_c_means_minimises_bezdeks_objective():
    scipy_optimize = pytest.importorskip("scipy.optimize")
    x = np.array([[0.0], [2.0], [10.0], [12.0], [5.0]])

    def reduced_objective(c):  # J with the optimal memberships eliminated (m = 2): sum_i 1 / sum_j d_ij^-2
        d2 = (x - np.asarray(c)[None, :]) ** 2
        return float((1.0 / (1.0 / np.maximum(d2, 1e-300)).sum(1)).sum())

    reference = np.sort(scipy_optimize.minimize(reduced_objective, [0.5, 11.5], method="Nelder-Mead",
                                                options={"xatol": 1e-10, "fatol": 1e-14}).x)  # fmt: skip
    centres, widths, u = fuzzy_c_means(x, 2, tol=1e-12, max_iter=1000)
    np.testing.assert_allclose(np.sort(centres[:, 0]), reference, atol=1e-5)
    np.testing.assert_allclose(u.sum(1), 1.0)
    d2 = (x - centres.T) ** 2  # memberships by Bezdek's formula, computed directly
    direct = 1.0 / (d2[:, :, None] / d2[:, None, :]).sum(2)
    np.testing.assert_allclose(u, direct, rtol=1e-10)
    assert (widths > 0).all()


def test_kmeans_rules_and_the_missing_extra(monkeypatch):
    pytest.importorskip("sklearn")
    g = np.random.default_rng(0)
    x = np.concatenate([g.normal(0, 0.1, (50, 2)), g.normal(5, 0.2, (50, 2))])
    centres, widths = kmeans(x, 2)
    np.testing.assert_allclose(np.sort(centres[:, 0]), [x[:50, 0].mean(), x[50:, 0].mean()])
    np.testing.assert_allclose(np.sort(widths[:, 1]), np.sort([x[:50, 1].std(), x[50:, 1].std()]))
    monkeypatch.setitem(sys.modules, "sklearn.cluster", None)
    with pytest.raises(ImportError, match=r"rules='kmeans' needs scikit-learn: pip install 'neurofuzzy\[sklearn\]'"):
        kmeans(x, 2)


@pytest.mark.parametrize("membership", ["gaussian", "gbell"])
def test_a_cluster_layer_has_one_rule_per_cluster_crossing_one_half_at_the_same_place(membership):
    centres, widths = np.array([[0.0, 1.0], [3.0, -1.0]]), np.array([[0.5, 2.0], [1.0, 1e-9]])
    layer = cluster_layer(centres, widths, membership=membership, order=1)
    assert isinstance(layer, TSFuzzyLayer) and layer.n_rules == 2
    torch.testing.assert_close(layer.centres, torch.tensor(centres))
    assert float(layer.widths.detach().min()) == pytest.approx(1e-3)  # floored
    # rule 0, input 0: membership 1/2 at centre + s sqrt(2 ln 2) for both families
    d = torch.zeros(1, 1, 2, dtype=torch.float64)
    d[0, 0, 0] = 0.5 * np.sqrt(2 * np.log(2))
    log_mu = layer.log_firing_from_differences(d.expand(1, 2, 2))[0, 0]
    assert float(log_mu.exp()) == pytest.approx(0.5, rel=1e-12)


def test_rules_auto_keeps_a_small_grid_and_clusters_beyond():
    g = np.random.default_rng(1)
    X4 = g.uniform(size=(150, 4))
    small = ANFISRegressor(epochs=2).fit(X4, X4.sum(1))
    assert isinstance(small.layer_, SharedTermLayer) and small.n_rules_ == 16  # Jang's Mackey-Glass grid
    X10 = g.uniform(size=(150, 10))
    big = ANFISRegressor(epochs=2).fit(X10, X10.sum(1))
    assert isinstance(big.layer_, TSFuzzyLayer) and big.n_rules_ == 3
    assert ANFISRegressor(epochs=1, rules="fcm", n_rules=4).fit(X4, X4.sum(1)).n_rules_ == 4
    assert ANFISRegressor(epochs=1, rules="grid", n_terms=[2, 1, 1, 3]).fit(X4, X4.sum(1)).n_rules_ == 6
    assert ANFISRegressor(epochs=1, rules="subtractive", radius=0.3).fit(X4, X4.sum(1)).n_rules_ >= 2


def test_log_domain_firing_with_64_inputs_is_finite_and_equals_the_direct_product():
    g = torch.Generator().manual_seed(0)
    layer = TSFuzzyLayer(64, 5, 1, dtype=torch.float64)
    with torch.no_grad():
        layer.centres.copy_(torch.randn(5, 64, generator=g, dtype=torch.float64))
        layer.widths.fill_(2.0)
    near = layer.centres.detach()[:3] + 0.3 * torch.randn(3, 64, generator=g, dtype=torch.float64)
    u = torch.exp(-0.5 * ((near[:, None, :] - layer.centres[None]) / layer.widths[None]) ** 2).prod(-1)
    assert (u.sum(1) > 1e-300).all()  # the direct product does not underflow here
    torch.testing.assert_close(layer.firing_strengths(near), u / u.sum(1, keepdim=True), rtol=1e-12, atol=1e-300)
    far = near + 40.0  # 64 memberships of about exp(-200) each: the product underflows to 0
    direct = torch.exp(-0.5 * ((far[:, None, :] - layer.centres[None]) / layer.widths[None]) ** 2).prod(-1)
    assert (direct == 0).all()
    w = layer.firing_strengths(far)
    assert torch.isfinite(w).all() and torch.allclose(w.sum(1), torch.ones(3, dtype=torch.float64))
    assert torch.isfinite(layer(far)).all()
