"""The .fis of any layer variant (gbell / Gaussian, constant / linear, several outputs, both layouts) evaluates in
Octave's evalfis as the layer does (1e-6)."""

import numpy as np
import pytest
import torch

from neurofuzzy.export.fis import layer_fis_text, write_layer_fis
from tests.support import make_layer, octave_evalfis, run_octave


@pytest.mark.parametrize(("membership", "order", "layout", "n_outputs"),
                         [("gbell", 1, "shared", 2), ("gbell", 0, "per-rule", 1), ("gaussian", 1, "per-rule", 2),
                          ("gaussian", 0, "shared", 1)])  # fmt: skip
def test_octave_evalfis_equals_the_layer(tmp_path, membership, order, layout, n_outputs):
    layer = make_layer(membership, order, layout, n_outputs=n_outputs)
    for name in ("slopes", "term_slopes"):  # Octave's toolkit (0.4.6) takes only integer gbell slopes; MATLAB any
        if layer._parameters.get(name) is not None:
            with torch.no_grad():
                layer._parameters[name].round_()
    universes = [(-10.0, 10.0)] * 3  # Octave's evalfis refuses inputs outside an input's Range
    write_layer_fis(layer, tmp_path / "model.fis", input_names=["a", "b", "c"], universes=universes)
    x = np.random.default_rng(2).normal(size=(300, 3)) * 1.5
    expected = layer(torch.tensor(x)).detach().numpy()
    got = octave_evalfis(tmp_path, "model.fis", x).reshape(300, -1) if n_outputs == 1 else _evalfis_k(tmp_path, x)
    np.testing.assert_allclose(got.reshape(expected.shape), expected, rtol=0, atol=1e-6)


def _evalfis_k(tmp_path, x):
    np.savetxt(tmp_path / "inputs.txt", x, fmt="%.17g")
    run_octave(tmp_path, "fis = readfis('model.fis'); y = evalfis(dlmread('inputs.txt'), fis); "
                         "dlmwrite('out.txt', y, 'precision', '%.17g');")  # fmt: skip
    return np.loadtxt(tmp_path / "out.txt", delimiter=",")


def test_text_names_terms_once_per_shared_input_and_refuses_bad_names():
    text = layer_fis_text(make_layer("gbell", 1, "shared"))
    assert "NumMFs=3" in text and "'gbellmf'" in text and "'linear'" in text and "NumOutputs=2" in text
    with pytest.raises(ValueError, match="names"):
        layer_fis_text(make_layer("gbell", 1, "shared"), input_names=["a b", "c", "d"])


def test_a_fitted_estimator_in_octave(tmp_path):
    from neurofuzzy import ANFISRegressor

    rng = np.random.default_rng(0)
    X = rng.uniform(-3, 3, (300, 2))
    model = ANFISRegressor(n_terms=3, membership="gbell", order=1, epochs=5).fit(X, np.sin(X[:, 0]) * X[:, 1])
    with torch.no_grad():
        model.layer_.term_slopes.round_()  # Octave's toolkit: integer slopes only
    write_layer_fis(model.layer_, tmp_path / "model.fis", universes=model.feature_ranges_)
    np.testing.assert_allclose(octave_evalfis(tmp_path, "model.fis", X), model.predict(X), rtol=0, atol=1e-6)
