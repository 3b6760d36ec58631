"""ONNX export: onnxruntime gives the layer's outputs (1e-5, float32), for any batch size, far inputs included."""

import numpy as np
import pytest
import torch

from neurofuzzy import TSFuzzyLayer, paper_controller
from neurofuzzy.export.onnx import to_onnx

ort = pytest.importorskip("onnxruntime")
onnx = pytest.importorskip("onnx")


def _run(path, x):
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    return session.run(["y"], {"x": x})[0]


def test_paper_controller_in_onnxruntime_equals_the_layer(tmp_path):
    layer = paper_controller(dtype=torch.float64)
    path = to_onnx(layer, tmp_path / "controller.onnx")
    onnx.checker.check_model(str(path))
    rng = np.random.default_rng(0)
    for batch in (1, 7, 1000):
        x = np.column_stack([rng.uniform(-120, 120, batch), rng.uniform(-5, 40, batch)]).astype(np.float32)
        expected = layer(torch.from_numpy(x).double()).detach().numpy()
        np.testing.assert_allclose(_run(path, x), expected, atol=1e-4, rtol=1e-5)


def test_multi_output_layer_and_far_inputs(tmp_path):
    torch.manual_seed(0)
    layer = TSFuzzyLayer(3, 5, 2, dtype=torch.float32)
    path = to_onnx(layer, tmp_path / "m.onnx")
    x = np.array([[0.1, -0.2, 0.3], [1e4, -1e4, 5e3], [1e7, 0.0, 0.0]], dtype=np.float32)
    got = _run(path, x)
    assert got.shape == (3, 2)
    assert np.isfinite(got).all()
    np.testing.assert_allclose(got, layer(torch.from_numpy(x)).detach().numpy(), atol=1e-5, rtol=1e-5)


def test_non_finite_controller_is_refused_and_nothing_written(tmp_path):
    layer = paper_controller()
    with torch.no_grad():
        layer.singletons[3, 0] = float("nan")
    with pytest.raises(ValueError, match=r"bad\.onnx: not exported.*singletons"):
        to_onnx(layer, tmp_path / "bad.onnx")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("membership", ["gaussian", "gbell"])
@pytest.mark.parametrize("order", [0, 1])
@pytest.mark.parametrize("layout", ["per-rule", "shared"])
def test_every_layer_variant_in_onnxruntime_equals_the_layer(tmp_path, membership, order, layout):
    from tests.support import make_layer

    layer = make_layer(membership, order, layout, dtype=torch.float32)
    path = to_onnx(layer, tmp_path / "variant.onnx")
    onnx.checker.check_model(str(path))
    rng = np.random.default_rng(1)
    x = np.concatenate([rng.normal(size=(200, 3)) * 1.5, [[0.0, 0.0, 0.0], [40.0, -60.0, 5.0]]]).astype(np.float32)
    x[-2] = layer.centres.detach().numpy()[0]  # exactly on a centre: the gbell's floored log stays finite
    got = _run(path, x)
    np.testing.assert_allclose(got, layer(torch.from_numpy(x)).detach().numpy(), atol=1e-5, rtol=1e-5)


def test_fitted_estimator_exports(tmp_path):
    from neurofuzzy.estimator import ANFISRegressor

    rng = np.random.default_rng(0)
    X = rng.uniform(-3, 3, (300, 2))
    model = ANFISRegressor(n_terms=3, membership="gbell", order=1, epochs=5).fit(X, np.sin(X[:, 0]) + X[:, 1])
    path = to_onnx(model.layer_, tmp_path / "anfis.onnx")
    got = _run(path, X.astype(np.float32))[:, 0]
    np.testing.assert_allclose(got, model.predict(X), atol=1e-4, rtol=1e-5)


def test_command_line_writes_onnx(tmp_path, capsys):
    from neurofuzzy import save_controller
    from neurofuzzy.export.__main__ import main

    layer = paper_controller(dtype=torch.float64)
    save_controller(layer, tmp_path / "controller.json")
    assert main([str(tmp_path / "controller.json"), "--onnx", str(tmp_path / "c.onnx")]) == 0
    assert str(tmp_path / "c.onnx") in capsys.readouterr().out
    x = np.array([[-30.0, 5.0], [80.0, 25.0]], dtype=np.float32)
    np.testing.assert_allclose(_run(tmp_path / "c.onnx", x), layer(torch.from_numpy(x).double()).detach().numpy(),
                               atol=1e-4, rtol=1e-5)  # fmt: skip
    with pytest.raises(SystemExit):
        main([str(tmp_path / "controller.json")])  # neither --to nor --onnx
