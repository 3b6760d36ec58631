"""ANFISRegressor's fits: the over-parameterisation warning, ridge alpha and its validation choice, refused scales
and n_terms, rules_ and prune (the bound on the change), sample_weight, random_state, n_threads, pickling."""

import pickle
import warnings

import numpy as np
import pytest
import torch

from neurofuzzy import ANFISRegressor
from neurofuzzy.anfis.base import ScaleError
from neurofuzzy.fuzzy.consequents import rule_outputs


def data(n=200, m=2, seed=0):
    g = np.random.default_rng(seed)
    X = g.uniform(-2, 2, (n, m))
    return X, np.sin(X[:, 0]) + 0.5 * X[:, -1] + 0.05 * g.normal(size=n)


def test_the_warning_fires_for_an_unregularised_fit_with_more_parameters_than_rows():
    X, y = data(40, 3)  # a 4 x 4 x 4 grid, first order: 64 rules x 4 coefficients >> 36 training rows
    big = {"n_terms": 4, "rules": "grid", "epochs": 1}
    with pytest.warns(UserWarning, match=r"parameters \(64 rules\) for 36 training rows without regularisation"):
        ANFISRegressor(alpha=0, **big).fit(X, y)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ANFISRegressor(alpha=1e-3, **big).fit(X, y)  # regularised: no warning
        ANFISRegressor(alpha=0, n_terms=2, epochs=1).fit(*data(200, 2))  # 8 + 12 parameters, 180 rows


def test_alpha_shrinks_the_consequents_and_auto_picks_one_of_the_grid():
    X, y = data(150, 4)
    norms = []
    for alpha in (1e-8, 1.0, 100.0):
        model = ANFISRegressor(alpha=alpha, epochs=0, validation_fraction=0).fit(X, y)
        norms.append(float(model.layer_.coefficients.detach().abs().sum()))
    assert norms[0] > norms[1] > norms[2]
    auto = ANFISRegressor(alpha="auto", epochs=3).fit(X, y)
    assert auto.alpha_ in (1e-10, 1e-8, 1e-6, 1e-4, 1e-3, 1e-2, 1e-1, 1.0)


CLIPPED = r"X column \d reaches 1\.\d+e\+200 in magnitude, but the fuzzy layer clips inputs"


@pytest.mark.parametrize("scale_x, scale_y, match", [(1e200, 1, CLIPPED), (1e7, 1, "X column"),
                                                     (1, 1e200, "y reaches")])  # fmt: skip
def test_a_scale_the_fit_cannot_hold_is_refused(scale_x, scale_y, match):
    X, y = data(50)
    with pytest.raises(ScaleError, match=match):
        ANFISRegressor(epochs=1).fit(X * scale_x, y * scale_y)
    model = ANFISRegressor(epochs=3).fit(X * 1e5, y * 1e150)  # large but representable: fits, predicts finite
    assert np.isfinite(model.predict(X * 1e5)).all() and model.score(X * 1e5, y * 1e150) > 0.5


@pytest.mark.parametrize("n_terms, error, match", [
    ([2, 3, 4], ValueError, "n_terms has 3 entries but X has 2 columns"),
    ([2], ValueError, "n_terms has 1 entries but X has 2 columns"),
    (2.5, TypeError, "n_terms must be .auto., an int or a sequence of ints"),
    ([2, 2.5], TypeError, "n_terms must be an int or a sequence of ints"),
    (0, ValueError, "n_terms must be >= 1"),
])  # fmt: skip
def test_bad_n_terms_are_named(n_terms, error, match):
    with pytest.raises(error, match=match):
        ANFISRegressor(n_terms=n_terms, epochs=1).fit(*data(30))


def test_rules_read_in_the_data_units_and_prune_changes_predictions_within_the_bound():
    g = np.random.default_rng(2)
    t = g.uniform(0, 10, 300)
    X = np.column_stack([t, t + g.normal(0, 0.2, 300)])  # on the diagonal: the off-diagonal cells barely fire
    y = np.sin(t)
    model = ANFISRegressor(n_terms=4, rules="grid", epochs=20, alpha=1e-6).fit(X, y)
    rules = model.rules_
    assert len(rules) == 16 and sum(r["share"] for r in rules) == pytest.approx(1.0)
    lo, hi = X.min(0), X.max(0)
    assert all(lo[0] - 1e-9 <= r["terms"]["x0"]["centre"] <= hi[0] + 1e-9 for r in rules)
    assert set(rules[0]) == {"rule", "terms", "share", "constant", "linear"}
    eps = 0.02
    pruned_rules = np.flatnonzero(model.max_firing_ < eps)
    assert len(pruned_rules) >= 4
    layer = model.layer_
    x = torch.tensor(X)
    with torch.no_grad():
        w = layer.firing_strengths(x)
        f = rule_outputs(x, layer.singletons, layer.coefficients)[:, :, 0]  # (B, N): each rule's own output
    before = model.predict(X)
    model.prune(eps, X, y)
    after = model.predict(X)
    assert model.n_rules_ == 16 - len(pruned_rules) and model.prune_report_["removed"] == len(pruned_rules)
    assert np.all(w[:, pruned_rules].numpy() < eps)
    bound = w[:, pruned_rules].sum(1).numpy() * np.abs(f[:, pruned_rules].numpy() - after[:, None]).max(1)
    assert np.all(np.abs(after - before) <= bound * (1 + 1e-9) + 1e-12)
    assert abs(model.prune_report_["score_after"] - model.prune_report_["score_before"]) < 0.01


def test_sample_weight_pulls_the_fit_towards_the_heavy_rows():
    X, y = data(200, 1)
    y = np.where(X[:, 0] > 0, y + 1.0, y)  # two regimes an order-0 single rule cannot both follow
    heavy = X[:, 0] > 0
    kw = {"n_terms": 1, "order": 0, "epochs": 0, "validation_fraction": 0, "alpha": 0}
    plain = ANFISRegressor(**kw).fit(X, y)
    weighted = ANFISRegressor(**kw).fit(X, y, sample_weight=np.where(heavy, 10.0, 1.0))
    # one constant rule: the weighted mean is its least-squares solution
    assert weighted.predict(X[:1])[0] == pytest.approx(np.average(y, weights=np.where(heavy, 10.0, 1.0)), rel=1e-6)
    assert plain.predict(X[:1])[0] == pytest.approx(y.mean(), rel=1e-6)
    with pytest.raises(ValueError, match="weight.*zero"):
        ANFISRegressor(epochs=1).fit(X, y, sample_weight=np.zeros(len(y)))


def test_random_state_threads_and_pickling():
    X, y = data(150, 5)
    threads = torch.get_num_threads()
    a = ANFISRegressor(epochs=5, random_state=3, n_threads=2 if threads == 1 else 1)  # not the current count
    a.fit(X, y)
    assert torch.get_num_threads() == threads  # restored after the fit
    b = ANFISRegressor(epochs=5, random_state=3).fit(X, y)
    np.testing.assert_allclose(a.predict(X), b.predict(X), rtol=1e-9)
    c = pickle.loads(pickle.dumps(a))
    np.testing.assert_allclose(c.predict(X), a.predict(X), rtol=1e-12)
    assert c.get_params() == a.get_params()
