import json

import pytest
import torch

from neurofuzzy.fuzzy.controller_file import (
    PAPER_CONTROLLER_PATH,
    ControllerFileError,
    load_controller,
    paper_controller,
    save_controller,
)

TABLE_1 = [
    ["APP", "MP", "AGP", "TGN", "AGN", "MN", "APN"],
    ["TPP", "APP", "MP", "GN", "MN", "APN", "TPN"],
    ["EZ", "TPP", "APP", "PN", "APN", "TPN", "EZ"],
]
LABELS = ["TGN", "GN", "AGN", "MN", "APN", "PN", "TPN", "EZ", "TPP", "PP", "APP", "MP", "AGP", "GP", "TGP"]


def test_paper_controller_is_table_1():
    layer = paper_controller(dtype=torch.float64)
    assert (layer.n_inputs, layer.n_rules, layer.n_outputs) == (2, 21, 1)
    assert sum(p.numel() for p in layer.parameters()) == 105
    theta_centres = [-90, -60, -30, 0, 30, 60, 90]
    d_centres = [0, 15, 30]
    for n in range(21):
        row, col = divmod(n, 7)
        assert layer.centres[n].tolist() == [theta_centres[col], d_centres[row]]
        k = LABELS.index(TABLE_1[row][col]) - 7
        assert layer.singletons[n].item() == pytest.approx(k * 135 / 7)
    assert [list(r) for r in layer.rulebase.table] == TABLE_1


def test_preset_terms_cross_near_one_half():
    import math

    layer = paper_controller(dtype=torch.float64)
    for n_a, n_b, m in ((0, 1, 0), (3, 4, 0), (0, 7, 1), (7, 14, 1)):
        a0, a1 = layer.centres[n_a, m].item(), layer.centres[n_b, m].item()
        b = layer.widths[n_a, m].item()
        mid = (a0 + a1) / 2
        assert math.exp(-((mid - a0) ** 2) / (2 * b * b)) == pytest.approx(0.5, abs=0.002)


def test_table_is_antisymmetric():
    """Mirror pairs: the label of column j is the negative of the label of column 6 - j (EZ with itself)."""
    for row in TABLE_1:
        for j in range(7):
            assert LABELS.index(row[j]) - 7 == -(LABELS.index(row[6 - j]) - 7) or j == 3


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_save_load_round_trip_is_bit_identical(tmp_path, dtype):
    layer = paper_controller(dtype=dtype)
    g = torch.Generator().manual_seed(0)
    with torch.no_grad():
        layer.centres.add_(torch.randn(layer.centres.shape, generator=g, dtype=dtype) * 3.7)
        layer.widths.mul_(torch.rand(layer.widths.shape, generator=g, dtype=dtype) + 0.5)
        layer.singletons.add_(torch.randn(layer.singletons.shape, generator=g, dtype=dtype) * 11.1)
    path = tmp_path / "tuned.json"
    save_controller(layer, path)
    back = load_controller(path)
    assert back.centres.dtype == dtype
    for p, q in zip(layer.parameters(), back.parameters(), strict=True):
        assert torch.equal(p, q)
    x = torch.stack([torch.rand(1000, generator=g) * 180 - 90, torch.rand(1000, generator=g) * 30], 1).to(dtype)
    assert torch.equal(layer(x), back(x))
    doc = json.loads(path.read_text())
    assert doc["rules"][6] | {"centres": 0, "widths": 0, "singleton": 0} == {
        "rule": "r07", "if": {"d_obs": "S", "theta_obs": "LR"}, "then": "APN",
        "centres": 0, "widths": 0, "singleton": 0,
    }
    assert not list(tmp_path.glob(".*tmp*")), "no temporary file left behind"


def paper_doc():
    return json.loads(PAPER_CONTROLLER_PATH.read_text())


def tuned_doc(tmp_path):
    path = tmp_path / "tuned.json"
    save_controller(paper_controller(), path)
    return json.loads(path.read_text())


def unknown_label(doc):
    doc["table"]["grid"]["M"][2] = "XX"


def short_row(doc):
    doc["table"]["grid"]["S"].pop()


def missing_row(doc):
    del doc["table"]["grid"]["L"]


def zero_width(doc):
    doc["inputs"][1]["terms"][2]["width"] = 0


def negative_width(doc):
    doc["inputs"][0]["terms"][0]["width"] = -3.0


def missing_key(doc):
    del doc["inputs"][0]["terms"][4]["centre"]


def wrong_type(doc):
    doc["inputs"][0]["terms"][1]["centre"] = "minus sixty"


def wrong_type_bool(doc):
    doc["output"]["labels"]["EZ"] = True


@pytest.mark.parametrize(
    "corrupt, entry, problem",
    [
        (unknown_label, r"table\.grid\.M\[2\] \(SL\)", "unknown output label 'XX'"),
        (short_row, r"table\.grid\.S", "expected 7 entries, got 6"),
        (missing_row, r"table\.grid", r"expected one row per term of d_obs"),
        (zero_width, r"inputs\[1\]\.terms\[2\]\.width", "expected a positive width"),
        (negative_width, r"inputs\[0\]\.terms\[0\]\.width", "expected a positive width"),
        (missing_key, r"inputs\[0\]\.terms\[4\]\.centre", "missing key"),
        (wrong_type, r"inputs\[0\]\.terms\[1\]\.centre", "expected a number, got str"),
        (wrong_type_bool, r"output\.labels\.EZ", "expected a number, got bool"),
    ],
)
def test_malformed_file_names_file_and_entry(tmp_path, corrupt, entry, problem):
    doc = paper_doc()
    corrupt(doc)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(ControllerFileError, match=rf"bad\.json: {entry}: {problem}"):
        load_controller(path)


@pytest.mark.parametrize(
    "corrupt, entry",
    [
        (lambda d: d["rules"][3]["widths"].__setitem__(1, -1.0), r"rules\[3\]\.widths\[1\]"),
        (lambda d: d["rules"][5].pop("singleton"), r"rules\[5\]\.singleton"),
        (lambda d: d["rules"].pop(), r"rules"),
        (lambda d: d["rules"][0].__setitem__("then", "TGP"), r"rules\[0\]\.then"),
    ],
)
def test_malformed_tuned_rules(tmp_path, corrupt, entry):
    doc = tuned_doc(tmp_path)
    corrupt(doc)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(ControllerFileError, match=rf"bad\.json: {entry}: "):
        load_controller(path)


def test_invalid_json_names_line(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text('{\n  "format": "neurofuzzy.controller/1",\n  "inputs": [\n}')
    with pytest.raises(ControllerFileError, match=r"broken\.json: line 4"):
        load_controller(path)


def test_a_bare_layer_saves_as_a_generic_controller(tmp_path):
    """A layer without a rule base is saved in the generic layout (tests/test_generic_file.py has the details)."""
    from neurofuzzy.fuzzy.layer import TSFuzzyLayer

    layer = TSFuzzyLayer(2, 21, 1, dtype=torch.float64)
    save_controller(layer, tmp_path / "x.json")
    back = load_controller(tmp_path / "x.json")
    assert json.loads((tmp_path / "x.json").read_text())["layout"] == "generic"
    assert torch.equal(back.centres, layer.centres) and back.variables.input_names == ("x1", "x2")


def test_editing_a_cell_changes_that_rule(tmp_path):
    doc = paper_doc()
    doc["table"]["grid"]["L"][0] = "TGP"
    path = tmp_path / "edited.json"
    path.write_text(json.dumps(doc))
    edited, paper = load_controller(path), paper_controller()
    changed = (edited.singletons != paper.singletons).view(-1).nonzero().view(-1).tolist()
    assert changed == [14]
    assert edited.singletons[14].item() == 135.0
