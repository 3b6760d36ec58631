"""ANFISRegressor: scikit-learn's estimator checks (where installed), numpy and torch in / numpy out, the fitted
layer in the data's units, cross_val_score, and the API without scikit-learn (a subprocess)."""

import subprocess
import sys
import textwrap

import numpy as np
import pytest
import torch

from neurofuzzy import ANFISRegressor
from tests.support import WEIGHTS_NOT_REPEATS


def data(n=400, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.uniform([-3, 100], [3, 300], (n, 2))  # inputs on very different scales
    return X, 1000 + 50 * np.sin(X[:, 0]) * np.cos(X[:, 1] / 30)


def test_fit_returns_self_and_predicts_numpy_from_numpy_or_torch():
    X, y = data()
    model = ANFISRegressor(n_terms=4, membership="gbell", epochs=30, validation_fraction=0)
    assert model.fit(X, y) is model
    pred = model.predict(X)
    assert isinstance(pred, np.ndarray) and pred.shape == (400,) and pred.dtype == np.float64
    np.testing.assert_allclose(model.predict(torch.tensor(X)), pred)
    model_torch = ANFISRegressor(n_terms=4, membership="gbell", epochs=30, validation_fraction=0)
    model_torch.fit(torch.tensor(X), torch.tensor(y))
    np.testing.assert_allclose(model_torch.predict(X), pred, rtol=1e-10)
    assert model.score(X, y) > 0.95
    # the fitted nn.Module reads the raw data and gives the predictions
    np.testing.assert_allclose(model.layer_(torch.tensor(X)).detach().numpy()[:, 0], pred, rtol=1e-12)
    assert model.history_[-1]["rmse"] == pytest.approx(np.sqrt(np.mean((pred - y) ** 2)), rel=1e-9)


@pytest.mark.parametrize("shared_terms", [True, False])
@pytest.mark.parametrize("method", ["hybrid", "autograd", "manual"])
def test_every_method_and_layout_fits(method, shared_terms):
    X, y = data(300)
    model = ANFISRegressor(n_terms=3, method=method, shared_terms=shared_terms, epochs=60, lr=0.05).fit(X, y)
    assert model.score(X, y) > 0.6
    expected_type = "SharedTermLayer" if shared_terms else "TSFuzzyLayer"
    assert type(model.layer_).__name__ == expected_type


def test_manual_and_autograd_give_the_same_fit():
    X, y = data(200)
    a = ANFISRegressor(n_terms=3, membership="gbell", method="manual", epochs=20, lr=0.05).fit(X, y)
    b = ANFISRegressor(n_terms=3, membership="gbell", method="autograd", epochs=20, lr=0.05).fit(X, y)
    np.testing.assert_allclose(a.predict(X), b.predict(X), rtol=1e-8)


def test_validation_fraction_keeps_the_best_epoch_and_multi_output():
    X, y = data()
    model = ANFISRegressor(n_terms=3, epochs=20, validation_fraction=0.25, random_state=1).fit(X, y)
    val = [h["val_rmse"] for h in model.history_]
    assert model.best_epoch_ == int(np.argmin(val))
    Y = np.column_stack([y, -y / 100])
    multi = ANFISRegressor(n_terms=3, epochs=5).fit(X, Y)
    assert multi.predict(X).shape == (400, 2)


def test_bad_input_and_parameters_are_refused_clearly():
    X, y = data(50)
    with pytest.raises(ValueError, match="NaN|infinity"):
        ANFISRegressor(epochs=1).fit(np.where(X > 200, np.nan, X), y)
    with pytest.raises(ValueError, match="membership"):
        ANFISRegressor(membership="tri").fit(X, y)
    with pytest.raises(ValueError, match="method"):
        ANFISRegressor(method="sgd").fit(X, y)
    model = ANFISRegressor(epochs=1).fit(X, y)
    with pytest.raises(ValueError, match="3 features"):
        model.predict(np.zeros((2, 3)))


@pytest.mark.parametrize("lr", [0, -1.0, float("inf"), float("nan")])
def test_a_step_size_that_is_no_step_is_refused(lr):
    with pytest.raises(ValueError, match="lr must be a finite number > 0"):
        ANFISRegressor(lr=lr, epochs=1).fit(*data(30))


def test_a_device_this_machine_lacks_is_refused_before_fitting():
    with pytest.raises(ValueError, match="device: not a torch device: 'nonsense'"):
        ANFISRegressor(device="nonsense").fit(*data(30))
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match="device: cuda: CUDA is not available on this machine"):
            ANFISRegressor(device="cuda").fit(*data(30))


#: The one trainer's stop: the step that overflows names its parameter group (or the loss, or the regressors).
DIVERGED = r"epoch [12]: the (\w+ became (inf|nan) after an optimiser step|loss became inf|least-squares regressors)"


@pytest.mark.parametrize("method", ["hybrid", "autograd", "manual"])
def test_a_diverging_fit_stops_naming_the_epoch(method):
    with pytest.raises(FloatingPointError, match=DIVERGED + r".*lr 1e\+300 too large"):
        ANFISRegressor(method=method, lr=1e300, epochs=5).fit(*data(60))


def test_cross_val_score():
    model_selection = pytest.importorskip("sklearn.model_selection")
    X, y = data(300)
    scores = model_selection.cross_val_score(ANFISRegressor(n_terms=3, epochs=20), X, y, cv=3)
    assert scores.shape == (3,) and scores.min() > 0.8


@pytest.mark.slow
def test_scikit_learn_estimator_checks():
    checks = pytest.importorskip("sklearn.utils.estimator_checks")
    failures = [
        f"{r['check_name']}: {r['exception']!r}"
        for r in checks.check_estimator(
            ANFISRegressor(epochs=5), on_fail=None, expected_failed_checks=WEIGHTS_NOT_REPEATS
        )
        if r["status"] == "failed"
    ]
    assert not failures, "\n".join(failures)


def test_the_api_works_without_scikit_learn():
    code = textwrap.dedent(
        """
        import sys
        sys.modules["sklearn"] = None  # import sklearn now raises ImportError
        import numpy as np
        from neurofuzzy.estimator import HAVE_SKLEARN, ANFISRegressor
        assert not HAVE_SKLEARN
        X = np.random.default_rng(0).uniform(-2, 2, (200, 2)); y = X[:, 0] ** 2 + X[:, 1]
        m = ANFISRegressor(n_terms=3, epochs=10)
        assert m.fit(X, y) is m and m.predict(X).shape == (200,) and m.score(X, y) > 0.9
        assert m.get_params()["n_terms"] == 3 and m.set_params(order=0).order == 0
        try:
            m.set_params(bogus=1)
        except ValueError as e:
            assert "bogus" in str(e)
        else:
            raise AssertionError("set_params accepted an unknown parameter")
        try:
            ANFISRegressor().predict(X)
        except AttributeError as e:
            assert "not fitted" in str(e)
        print("ok")
        """
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr
