"""Exports of shared-term controllers: 7 + 3 named terms and 21 rules in .fis / .fll, Octave and fuzzylite agree,
and a shared .fis or controller.json comes back as a shared-term controller.

``tests/data/trained_shared.json`` and ``tests/data/trained_per_rule.json`` are the ``controller.json`` of real
``train.py`` runs (seed 0, ``--terms shared`` and ``--terms per-rule``)."""

from pathlib import Path

import numpy as np
import pytest
import torch

from neurofuzzy.export import export_all
from neurofuzzy.export.__main__ import main as export_main
from neurofuzzy.export.fis import fis_text, read_fis, write_fis
from neurofuzzy.export.fll import fll_text, write_fll
from neurofuzzy.export.system import describe
from neurofuzzy.fuzzy.controller_file import build_controller, load_controller, save_controller
from neurofuzzy.fuzzy.interpretability import interpretability_report
from neurofuzzy.fuzzy.layer import TSFuzzyLayer
from neurofuzzy.fuzzy.shared_layer import SharedTermLayer
from tests.support import fuzzylite_cpp, fuzzylite_cpp_model, layer_output, octave_evalfis, random_inputs, run_octave

DATA = Path(__file__).parent / "data"
TRAINED_SHARED = DATA / "trained_shared.json"
TRAINED_PER_RULE = DATA / "trained_per_rule.json"


def trained_shared() -> SharedTermLayer:
    layer = load_controller(TRAINED_SHARED, dtype=torch.float64)
    assert isinstance(layer, SharedTermLayer)
    return layer


def trained_per_rule() -> TSFuzzyLayer:
    layer = load_controller(TRAINED_PER_RULE, dtype=torch.float64)
    assert type(layer) is TSFuzzyLayer
    return layer


def test_fis_has_seven_and_three_named_terms_and_21_rules():
    layer = trained_shared()
    text = fis_text(describe(layer))
    assert text.count("NumMFs=7") == 1 and text.count("NumMFs=3") == 1 and "NumRules=21" in text
    names = [ln.split("'")[1] for ln in text.splitlines() if "gaussmf" in ln]
    assert names == ["LL", "ML", "SL", "EZ", "SR", "MR", "LR", "S", "M", "L"]
    c = layer.term_centres[3].item()
    assert f"MF4='EZ':'gaussmf',[{layer.term_widths[3].item()!r} {c!r}]" in text
    rules = text.split("[Rules]")[1].split()
    assert text.splitlines()[-21:][0] == "1 1, 1 (1) : 1" and text.splitlines()[-1] == "7 3, 21 (1) : 1"
    assert len(rules) > 0


def test_fll_has_named_terms_and_table_rules():
    text = fll_text(describe(trained_shared()))
    assert text.count(" Gaussian ") == 10 and text.count(" Constant ") == 21
    assert "  rule: if theta_obs is LL and d_obs is S then theta_rep is r01_" in text
    assert "  rule: if theta_obs is LR and d_obs is L then theta_rep is r21_" in text


def test_controller_file_round_trip_is_bit_exact(tmp_path):
    layer = trained_shared()
    save_controller(layer, tmp_path / "c.json")
    back = load_controller(tmp_path / "c.json")
    assert isinstance(back, SharedTermLayer) and back.constrained == layer.constrained
    for name in ("term_centres", "term_widths", "singletons"):
        assert torch.equal(getattr(back, name), getattr(layer, name)), name
    assert (tmp_path / "c.json").read_text() == TRAINED_SHARED.read_text()  # the shipped file is ours, unedited


def test_fis_round_trip_gives_a_shared_layer(tmp_path):
    layer = trained_shared()
    write_fis(layer, tmp_path / "c.fis")
    back = read_fis(tmp_path / "c.fis", dtype=torch.float64)
    assert isinstance(back, SharedTermLayer) and back.constrained  # its terms are a strong partition
    assert torch.equal(back.term_centres, layer.term_centres) and torch.equal(back.singletons, layer.singletons)
    x = torch.tensor(random_inputs(300))
    assert torch.equal(back(x), layer(x))


def test_untrained_shared_and_unconstrained_import(tmp_path):
    layer = build_controller("shared", constraints=False, dtype=torch.float64)
    with torch.no_grad():
        layer.term_centres[0] = -120.0  # off the universe's edge: not a strong partition any more
    write_fis(layer, tmp_path / "c.fis")
    back = read_fis(tmp_path / "c.fis", dtype=torch.float64)
    assert isinstance(back, SharedTermLayer) and not back.constrained


def test_python_dash_m_reads_its_own_fis_back(tmp_path, capsys):
    assert export_main([str(TRAINED_SHARED), "--to", str(tmp_path / "a")]) == 0
    assert export_main([str(tmp_path / "a" / "controller.fis"), "--to", str(tmp_path / "b")]) == 0
    assert (tmp_path / "b" / "controller.fis").read_text() == (tmp_path / "a" / "controller.fis").read_text()
    assert "Layout: **shared**" in (tmp_path / "b" / "rules.md").read_text()


def test_python_dash_m_exports_a_per_rule_fis_without_the_rule_tables(tmp_path, capsys):
    """A per-rule .fis has no preset terms to name rules by: .fis and .fll are written, the tables are not (a note
    says why)."""
    write_fis(trained_per_rule(), tmp_path / "per_rule.fis")
    assert export_main([str(tmp_path / "per_rule.fis"), "--to", str(tmp_path / "out")]) == 0
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["controller.fis", "controller.fll"]
    assert "rules.md, rules.csv: not written" in capsys.readouterr().err


def test_rules_md_and_report_of_both_layouts(tmp_path):
    export_all(trained_shared(), tmp_path / "s")
    text = (tmp_path / "s" / "rules.md").read_text()
    assert "## Interpretability" in text and "Strong partition: kept" in text
    report = interpretability_report(trained_per_rule())
    assert report["layout"] == "per-rule" and report["parameters"] == 105
    assert {"moved_rules", "empty_cells", "spikes", "widths_at_floor"} <= set(report)


@pytest.mark.slow
@pytest.mark.parametrize("which", ["shared", "per-rule"])
def test_octave_evalfis_of_controllers_trained_by_train_py(tmp_path, which):
    """Octave's evalfis agrees with the float64 layer to 1e-6 deg (on 250 inputs: evalfis costs ~17 ms each)."""
    layer = trained_shared() if which == "shared" else trained_per_rule()
    write_fis(layer, tmp_path / "controller.fis")
    x = random_inputs(250)
    np.testing.assert_allclose(octave_evalfis(tmp_path, "controller.fis", x), layer_output(layer, x), rtol=0, atol=1e-6)


@pytest.mark.slow
def test_octave_showrule_of_a_shared_controller_reads_like_table_1(tmp_path):
    write_fis(trained_shared(), tmp_path / "controller.fis")
    shown = run_octave(tmp_path, "fis = readfis('controller.fis'); showrule(fis);").stdout
    assert "1. If (theta_obs is LL) and (d_obs is S), then (theta_rep is r01_" in shown
    assert "21. If (theta_obs is LR) and (d_obs is L), then (theta_rep is r21_" in shown


#: |fuzzylite C++ - layer| on 1,000 random inputs for the two controllers trained by train.py: measured 9.5e-4 deg
#: (shared) and 1.2e-2 deg (per rule; its narrow, shifted Gaussians leave more rules below fuzzylite's 1e-6
#: firing threshold); the tolerances are twice that. The exact check is the 1e-9 one against the model.
FUZZYLITE_TOLERANCE = {"shared": 2e-3, "per-rule": 2.5e-2}


@pytest.mark.parametrize("which", ["shared", "per-rule"])
def test_fuzzylite_cpp_on_controllers_trained_by_train_py(tmp_path, which):
    layer = trained_shared() if which == "shared" else trained_per_rule()
    write_fll(layer, tmp_path / "controller.fll")
    x = random_inputs()
    y_fl = fuzzylite_cpp(tmp_path, tmp_path / "controller.fll", x)
    np.testing.assert_allclose(y_fl, fuzzylite_cpp_model(layer, x), rtol=0, atol=1e-9)
    gap = np.abs(y_fl - layer_output(layer, x)).max()
    assert 1e-6 < gap < FUZZYLITE_TOLERANCE[which]  # the dropped rules are what makes the difference


def test_a_bad_shared_file_names_the_entry(tmp_path):
    import json

    from neurofuzzy.fuzzy.controller_file import ControllerFileError

    doc = json.loads(TRAINED_SHARED.read_text())
    doc["inputs"][0]["tuned_terms"][1]["name"] = "SL"
    (tmp_path / "bad.json").write_text(json.dumps(doc))
    with pytest.raises(ControllerFileError, match=r"bad.json: inputs\[0\].tuned_terms\[1\].name: expected 'ML'"):
        load_controller(tmp_path / "bad.json")
    doc = json.loads(TRAINED_SHARED.read_text())
    doc["table"]["singletons"]["M"] = doc["table"]["singletons"]["M"][:6]
    (tmp_path / "short.json").write_text(json.dumps(doc))
    with pytest.raises(ControllerFileError, match=r"table.singletons.M: expected 7 entries"):
        load_controller(tmp_path / "short.json")
