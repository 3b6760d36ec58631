"""The .fll of any layer variant (gbell / Gaussian, constant / linear, several outputs, both layouts) evaluates in
the fuzzylite 6 binary as the layer does (1e-6), and ``python -m neurofuzzy.export`` writes .fis and .fll of any
controller it reads."""

import itertools
import shutil
import subprocess

import numpy as np
import pytest
import torch

from neurofuzzy.export.__main__ import main as export_main
from neurofuzzy.export.fis import read_fis
from neurofuzzy.export.fll import layer_fll_text, write_layer_fll
from neurofuzzy.fuzzy.controller_file import save_controller
from neurofuzzy.fuzzy.layer import TSFuzzyLayer
from neurofuzzy.fuzzy.shared_layer import SharedTermLayer
from neurofuzzy.fuzzy.variables import attach_variables
from tests.support import missing_tool

VARIANTS = [("gbell", 1, "shared", 2), ("gbell", 0, "per-rule", 1), ("gaussian", 1, "per-rule", 2),
            ("gaussian", 0, "shared", 1), ("gbell", 1, "per-rule", 3)]  # fmt: skip


def wide_layer(membership, order, layout, n_outputs, seed=0):
    """A 3-input layer whose every rule fires above 1e-6 on [-1, 1]^3 (terms at least 1 wide, centres in
    [-1, 1]): the fuzzylite binary drops rules below 1e-6 (tests/test_export_fll.py), so only there do both agree
    to 1e-6."""
    g = torch.Generator().manual_seed(seed)
    kwargs = {"dtype": torch.float64, "membership": membership, "order": order}
    if layout == "shared":
        table = list(itertools.product(range(3), range(2), range(2)))
        layer = SharedTermLayer([3, 2, 2], table, n_outputs, constrained=False, **kwargs)
    else:
        layer = TSFuzzyLayer(3, 12, n_outputs, **kwargs)
    with torch.no_grad():
        for name, p in layer.named_parameters():
            if "centres" in name:
                p.copy_(torch.rand(p.shape, generator=g, dtype=torch.float64) * 2 - 1)
            elif "widths" in name:
                p.copy_(1 + torch.rand(p.shape, generator=g, dtype=torch.float64))
            elif "slopes" in name:
                p.copy_(0.6 + 1.4 * torch.rand(p.shape, generator=g, dtype=torch.float64))
            else:
                p.copy_(torch.randn(p.shape, generator=g, dtype=torch.float64))
    return layer


def fuzzylite(tmp_path, fll_name, names, x):
    if shutil.which("fuzzylite") is None:
        missing_tool("fuzzylite (Debian package fuzzylite)")
    lines = [" ".join(names)] + [" ".join(repr(float(v)) for v in row) for row in x]
    (tmp_path / "inputs.fld").write_text("\n".join(lines) + "\n")
    proc = subprocess.run(
        ["fuzzylite", "-i", fll_name, "-of", "fld", "-d", "inputs.fld", "-o", "out.fld", "-decimals", "17"],
        cwd=tmp_path, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 0 and "error" not in proc.stdout + proc.stderr, proc.stdout + proc.stderr
    out = np.loadtxt(tmp_path / "out.fld", skiprows=1, ndmin=2)
    np.testing.assert_allclose(out[:, : x.shape[1]], x, rtol=1e-15, atol=1e-17)  # inputs echoed: read as float64
    return out[:, x.shape[1] :]


@pytest.mark.parametrize(("membership", "order", "layout", "n_outputs"), VARIANTS)
def test_fuzzylite_binary_equals_the_layer(tmp_path, membership, order, layout, n_outputs):
    layer = wide_layer(membership, order, layout, n_outputs)
    attach_variables(layer, ["a", "b", "c"], [(-1.0, 1.0)] * 3, [f"y{k}" for k in range(n_outputs)])
    write_layer_fll(layer, tmp_path / "model.fll")
    x = np.random.default_rng(4).uniform(-1, 1, size=(300, 3))
    xt = torch.tensor(x)
    assert torch.exp(layer.log_firing(xt)).min() > 1e-6  # every rule fires in fuzzylite too
    y = fuzzylite(tmp_path, "model.fll", ["a", "b", "c"], x)
    expected = layer(xt).detach().numpy()
    assert y.shape == expected.shape == (300, n_outputs)
    np.testing.assert_allclose(y, expected, rtol=0, atol=1e-6)


def test_text_holds_bell_linear_and_one_conclusion_per_output():
    layer = wide_layer("gbell", 1, "shared", 2)
    text = layer_fll_text(layer)
    c, w, s = (float(t[0].detach()) for t in (layer.term_centres, layer.term_widths, layer.term_slopes))
    assert f"  term: mf1 Bell {c!r} {w!r} {s!r}" in text.splitlines()  # repr: the shortest exact text
    p, r = layer.coefficients[0, :, 1].tolist(), float(layer.singletons[0, 1].detach())
    assert f"  term: rule1 Linear {' '.join(repr(float(v)) for v in [*p, r])}" in text  # of OutputVariable y2
    assert text.count("OutputVariable:") == 2 and text.count("  term: rule1 Linear") == 2
    assert "  rule: if x1 is mf1 and x2 is mf1 and x3 is mf1 then y1 is rule1 and y2 is rule1" in text
    with pytest.raises(ValueError, match="names"):
        layer_fll_text(layer, input_names=["a b", "c", "d"])


def test_python_dash_m_writes_fis_and_fll_of_a_generic_controller(tmp_path, capsys):
    """A generic controller.json (an ANFIS-style layer) -> controller.fis + controller.fll; the .fis reads back
    into the same layer, the .fll evaluates in fuzzylite as the layer."""
    layer = wide_layer("gbell", 1, "shared", 2)
    attach_variables(layer, ["a", "b", "c"], [(-1.0, 1.0)] * 3, ["u", "v"])
    save_controller(layer, tmp_path / "controller.json")
    assert export_main([str(tmp_path / "controller.json"), "--to", str(tmp_path / "out")]) == 0
    assert "rules.md, rules.csv: not written" in capsys.readouterr().err
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["controller.fis", "controller.fll"]
    x = np.random.default_rng(5).uniform(-1, 1, size=(100, 3))
    back = read_fis(tmp_path / "out" / "controller.fis", dtype=torch.float64)
    expected = layer(torch.tensor(x)).detach().numpy()
    np.testing.assert_allclose(back(torch.tensor(x)).detach().numpy(), expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fuzzylite(tmp_path / "out", "controller.fll", ["a", "b", "c"], x), expected, atol=1e-6)


def test_python_dash_m_refuses_a_table_variant_for_a_generic_layer(tmp_path, capsys):
    save_controller(wide_layer("gaussian", 0, "shared", 1), tmp_path / "c.json")
    assert export_main([str(tmp_path / "c.json"), "--to", str(tmp_path / "out"), "--variant", "shared"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "c.json: variant 'shared' applies to Table-1 controllers" in err
    assert not (tmp_path / "out").exists()
