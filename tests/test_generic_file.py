"""controller.json of a generic layer (issue 14, item 3): names, universes, membership, order and outputs saved and
loaded back bit for bit; the robot's files keep their layout."""

import json

import numpy as np
import pytest
import torch

from neurofuzzy import ANFISRegressor
from neurofuzzy.fuzzy.controller_file import (
    PAPER_CONTROLLER_PATH,
    ControllerFileError,
    build_controller,
    load_controller,
    paper_controller,
    save_controller,
)
from neurofuzzy.fuzzy.grid import grid_layer
from neurofuzzy.fuzzy.shared_layer import SharedTermLayer
from neurofuzzy.fuzzy.variables import variables_of


def data(n=200, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.uniform([-3, 0, 10], [3, 5, 20], size=(n, 3))
    y = np.column_stack([np.sin(X[:, 0]) * X[:, 1], X[:, 2] - X[:, 0]])
    return X, y


@pytest.mark.parametrize(("membership", "order", "shared"), [("gbell", 1, True), ("gaussian", 0, False),
                                                              ("gaussian", 1, True), ("gbell", 0, False)])  # fmt: skip
def test_a_fitted_estimator_saves_and_loads_back(tmp_path, membership, order, shared):
    X, y = data()
    model = ANFISRegressor(n_terms=2, membership=membership, order=order, shared_terms=shared, epochs=3).fit(X, y)
    layer = model.layer_
    v = variables_of(layer)
    np.testing.assert_allclose(v.universes, model.feature_ranges_, rtol=1e-14)  # the data's ranges, raw units
    assert v.input_names == ("x1", "x2", "x3") and v.output_names == ("y1", "y2")
    save_controller(layer, tmp_path / "controller.json")
    back = load_controller(tmp_path / "controller.json")
    assert type(back) is type(layer) and (back.membership, back.order) == (membership, order)
    assert back.singletons.dtype == torch.float64 and back.n_outputs == 2
    w = variables_of(back)
    assert (w.input_names, w.universes, w.output_names) == (v.input_names, v.universes, v.output_names)
    for (name, p), (name_back, q) in zip(layer.named_parameters(), back.named_parameters(), strict=True):
        assert name == name_back and torch.equal(p, q), name
    np.testing.assert_allclose(back(torch.tensor(X)).detach().numpy(), model.predict(X), rtol=0, atol=1e-12)
    doc = json.loads((tmp_path / "controller.json").read_text())
    assert doc["layout"] == "generic" and doc["terms"] == ("shared" if shared else "per-rule")


def test_feature_names_of_a_dataframe_are_the_input_names(tmp_path):
    pd = pytest.importorskip("pandas")
    pytest.importorskip("sklearn")
    X, y = data()
    frame = pd.DataFrame(X, columns=["speed", "load", "temp"])
    layer = ANFISRegressor(n_terms=2, epochs=1).fit(frame, y[:, 0]).layer_
    save_controller(layer, tmp_path / "c.json")
    assert load_controller(tmp_path / "c.json").variables.input_names == ("speed", "load", "temp")


def test_a_grid_layer_keeps_its_box_as_universes(tmp_path):
    layer = grid_layer([0.0, -2.0], [10.0, 2.0], [3, 2], 1, membership="gbell", order=1, dtype=torch.float64)
    assert variables_of(layer).universes == ((0.0, 10.0), (-2.0, 2.0))
    save_controller(layer, tmp_path / "g.json")
    back = load_controller(tmp_path / "g.json")
    assert isinstance(back, SharedTermLayer) and back.variables.term_names == (("mf1", "mf2", "mf3"), ("mf1", "mf2"))
    assert torch.equal(back.term_slopes, layer.term_slopes) and torch.equal(back.coefficients, layer.coefficients)


def test_the_robots_controllers_keep_their_table_layout(tmp_path):
    text = PAPER_CONTROLLER_PATH.read_text()
    for layer in (paper_controller(dtype=torch.float64), build_controller(dtype=torch.float64)):
        save_controller(layer, tmp_path / "c.json")
        doc = json.loads((tmp_path / "c.json").read_text())
        assert "table" in doc and doc.get("layout") != "generic"
        assert torch.equal(load_controller(tmp_path / "c.json").singletons, layer.singletons)
    assert PAPER_CONTROLLER_PATH.read_text() == text


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda d: d.update(membership="triangle"), r"g\.json: membership: expected one of \['gaussian', 'gbell'\]"),
        (lambda d: d.update(order=2), r"g\.json: order: expected 0 or 1, got 2"),
        (lambda d: d["rules"][1].update({"if": ["mf9", "mf1"]}), r"rules\[1\]\.if\[0\]: expected a term of 'x1'"),
        (lambda d: d["inputs"][0]["terms"][0].pop("slope"), r"inputs\[0\]\.terms\[0\]\.slope: missing key"),
        (lambda d: d["rules"][0].update(coefficients=[[1.0]]), r"rules\[0\]\.coefficients\[0\]: expected 2 entries"),
        (lambda d: d["inputs"][1].update(universe=[2.0, -2.0]), r"inputs\[1\]\.universe: expected lo < hi"),
    ],
)
def test_a_bad_generic_file_names_the_entry(tmp_path, edit, match):
    layer = grid_layer([0.0, -2.0], [10.0, 2.0], [3, 2], 1, membership="gbell", order=1, dtype=torch.float64)
    save_controller(layer, tmp_path / "g.json")
    doc = json.loads((tmp_path / "g.json").read_text())
    edit(doc)
    (tmp_path / "g.json").write_text(json.dumps(doc))
    with pytest.raises(ControllerFileError, match=match) as info:
        load_controller(tmp_path / "g.json")
    assert "\n" not in str(info.value)
