"""ANFISClassifier: scikit-learn's check_estimator, probabilities, labels, pipelines and searches; and the exports
(ONNX, .fis, .fll, controller.json) of a cluster-based layer."""

import numpy as np
import pytest
import torch

from neurofuzzy import ANFISClassifier, ANFISRegressor
from tests.support import WEIGHTS_NOT_REPEATS


def blobs(n=150, seed=0):
    g = np.random.default_rng(seed)
    labels = g.integers(0, 3, n)
    X = g.normal(size=(n, 4)) * 0.6 + np.array([[0, 0, 0, 0], [2, 2, 0, 0], [0, 2, 2, 1]])[labels]
    return X, np.array(["setosa", "versicolor", "virginica"])[labels]


@pytest.mark.slow
def test_scikit_learn_estimator_checks():
    checks = pytest.importorskip("sklearn.utils.estimator_checks")
    results = checks.check_estimator(ANFISClassifier(epochs=3), on_fail=None,
                                     expected_failed_checks=WEIGHTS_NOT_REPEATS)  # fmt: skip
    failures = [f"{r['check_name']}: {r['exception']!r}" for r in results if r["status"] == "failed"]
    assert not failures, "\n".join(failures)


def test_probabilities_labels_and_scores():
    X, y = blobs()
    model = ANFISClassifier(epochs=30).fit(X, y)
    assert list(model.classes_) == ["setosa", "versicolor", "virginica"]
    proba = model.predict_proba(X)
    assert proba.shape == (150, 3) and np.allclose(proba.sum(1), 1.0)
    assert (model.predict(X) == model.classes_[proba.argmax(1)]).all()
    assert model.score(X, y) > 0.9
    z = model.decision_function(X)
    np.testing.assert_allclose(torch.softmax(torch.tensor(z), 1).numpy(), proba, rtol=1e-9)
    binary = ANFISClassifier(epochs=10).fit(X, y == "setosa")
    assert binary.decision_function(X).shape == (150,)
    with pytest.raises(ValueError, match="at least 2 classes"):
        ANFISClassifier(epochs=1).fit(X, np.zeros(len(X)))


def test_pipeline_cross_validation_and_grid_search():
    sk = pytest.importorskip("sklearn")
    from sklearn.model_selection import GridSearchCV, cross_val_score
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    X, y = blobs(120)
    pipe = make_pipeline(StandardScaler(), ANFISClassifier(epochs=10))
    assert cross_val_score(pipe, X, y, cv=3).min() > 0.8
    search = GridSearchCV(ANFISClassifier(epochs=5), {"n_rules": [2, 3], "rules": ["fcm"]}, cv=2).fit(X, y)
    assert search.best_params_["n_rules"] in (2, 3)
    assert sk is not None


def test_a_cluster_layer_exports_to_onnx_fis_fll_and_the_controller_file(tmp_path):
    pytest.importorskip("onnxruntime")
    import onnxruntime

    from neurofuzzy.export.fis import read_fis, write_layer_fis
    from neurofuzzy.export.fll import write_layer_fll
    from neurofuzzy.export.onnx import to_onnx
    from neurofuzzy.fuzzy.controller_file import load_controller, save_controller

    g = np.random.default_rng(0)
    X = g.uniform(-1, 1, (200, 7))
    model = ANFISRegressor(epochs=5, membership="gaussian").fit(X, X[:, 0] * X[:, 1] + X[:, 2])
    assert model.rule_kind(7, 1, 180) == "fcm" and model.n_rules_ == 3
    layer, x = model.layer_, torch.tensor(X[:20])
    expected = layer(x).detach().numpy()
    to_onnx(layer, tmp_path / "m.onnx")
    session = onnxruntime.InferenceSession(str(tmp_path / "m.onnx"))
    got = session.run(None, {session.get_inputs()[0].name: X[:20].astype(np.float32)})[0]
    np.testing.assert_allclose(got, expected, rtol=1e-4, atol=1e-4)
    save_controller(layer, tmp_path / "m.json")
    np.testing.assert_allclose(load_controller(tmp_path / "m.json", dtype=torch.float64)(x).detach().numpy(),
                               expected, rtol=1e-12)  # fmt: skip
    write_layer_fis(layer, tmp_path / "m.fis", universes=model.feature_ranges_)
    np.testing.assert_allclose(read_fis(tmp_path / "m.fis", dtype=torch.float64)(x).detach().numpy(), expected,
                               rtol=1e-6, atol=1e-9)  # fmt: skip
    write_layer_fll(layer, tmp_path / "m.fll")
    text = (tmp_path / "m.fll").read_text()
    assert text.count("Gaussian") == 3 * 7 and "Linear" in text
