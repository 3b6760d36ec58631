import contextlib
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
import torch

from neurofuzzy.export.fll import fll_text, write_fll
from neurofuzzy.export.system import describe
from neurofuzzy.fuzzy.controller_file import paper_controller
from tests.support import (
    fuzzylite_cpp,
    fuzzylite_cpp_model,
    layer_output,
    missing_tool,
    random_inputs,
    trained_like,
    trained_on_demos,
)

PYFUZZYLITE = "pyfuzzylite==8.0.6"
CONTROLLERS = pytest.mark.parametrize(
    "make", [lambda: paper_controller(dtype=torch.float64), trained_like, trained_on_demos],
    ids=["paper", "perturbed", "trained"],
)


def test_paper_table_text():
    text = fll_text(describe(paper_controller(dtype=torch.float64)))
    lines = text.splitlines()
    assert lines[0] == "Engine: neurofuzzy"
    assert lines[1:5] == ["InputVariable: theta_obs", "  enabled: true", "  range: -90.0 90.0", "  lock-range: false"]
    assert "  term: LL Gaussian -90.0 12.74" in lines and "  term: S Gaussian 0.0 6.37" in lines
    for line in ("OutputVariable: theta_rep", "  aggregation: none", "  defuzzifier: WeightedAverage TakagiSugeno",
                 "  term: APP Constant 57.857142857142854", "  conjunction: AlgebraicProduct",
                 "  activation: General"):
        assert line in lines
    rules = [ln for ln in lines if ln.startswith("  rule: ")]
    assert len(rules) == 21
    assert rules[0] == "  rule: if theta_obs is LL and d_obs is S then theta_rep is APP"
    assert rules[20] == "  rule: if theta_obs is LR and d_obs is L then theta_rep is EZ"
    assert text.count("lock-range: false") == 3  # nothing is clipped, inputs or output


def test_trained_text_is_per_rule(tmp_path):
    layer = trained_like()
    write_fll(layer, tmp_path / "a.fll")
    write_fll(layer, tmp_path / "b.fll")
    text = (tmp_path / "a.fll").read_text()
    assert text == (tmp_path / "b.fll").read_text()
    assert "  term: r01_TGP Constant 200.0" in text
    assert text.count(" Gaussian ") == 42 and text.count(" Constant ") == 21
    assert "  rule: if theta_obs is r07_" in text
    c = layer.centres[0, 0].item()
    assert f" Gaussian {c!r} " in text  # repr: every digit of the float64


@CONTROLLERS
def test_fuzzylite_cpp_matches_the_layer(tmp_path, make):
    """The fuzzylite 6.0 command-line tool agrees with the float64 layer only to ~2e-4 deg, so it is matched to
    1e-3. It looks like single precision but is not: the inputs are echoed back with all their float64
    digits, and its outputs agree to 1e-9 with a float64 model that drops every rule whose firing strength is
    below 1e-6 (fuzzylite's ``Rule::trigger`` fires a rule only if ``Op::isGt(degree, 0.0)``, which compares
    with macheps = 1e-6). Those dropped rules' weights are what the 2e-4 deg are made of."""
    layer = make()
    write_fll(layer, tmp_path / "controller.fll")
    x = random_inputs()
    y_fl = fuzzylite_cpp(tmp_path, tmp_path / "controller.fll", x)
    y_layer = layer_output(layer, x)
    np.testing.assert_allclose(y_fl, y_layer, rtol=0, atol=1e-3)
    np.testing.assert_allclose(y_fl, fuzzylite_cpp_model(layer, x), rtol=0, atol=1e-9)
    assert np.abs(y_fl - y_layer).max() > 1e-6  # the threshold really is what makes the difference
    if make is trained_like:
        assert y_fl[0] > 135.0  # not clipped to the output range


def test_fuzzylite_cpp_gives_nan_when_no_rule_fires(tmp_path):
    """Far outside the universes every firing strength is below 1e-6: fuzzylite returns the output's
    ``default: nan``, while the layer (softmax in the log domain) still returns a finite value."""
    layer = paper_controller(dtype=torch.float64)
    write_fll(layer, tmp_path / "controller.fll")
    x = np.array([[2000.0, 500.0], [95.0, 35.0]])
    y_fl = fuzzylite_cpp(tmp_path, tmp_path / "controller.fll", x)
    assert np.isnan(y_fl[0]) and np.isfinite(layer_output(layer, x)).all()
    assert y_fl[1] == pytest.approx(layer_output(layer, x)[1], abs=1e-3)


# --- pyfuzzylite 8.0.6, in an environment of its own --------------------------------------------------------

EVALUATE = """
import sys
import fuzzylite as fl
import numpy as np
engine = fl.FllImporter().from_file(sys.argv[1])
x = np.loadtxt(sys.argv[2], ndmin=2)
out = []
for row in x:
    for variable, value in zip(engine.input_variables, row):
        variable.value = float(value)
    engine.process()
    out.append(engine.output_variables[0].value)
np.savetxt(sys.argv[3], np.array(out), fmt="%.17g")
"""


@pytest.fixture(scope="session")
def pyfuzzylite_python() -> Path:
    """A Python with pyfuzzylite 8.0.6 and numpy < 2, in a virtual environment of its own under the user's cache
    (pyfuzzylite 8.0.6 requires numpy < 2, which the project's pandas does not accept). Built once, reused."""
    cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "neurofuzzy"
    root = cache / "pyfuzzylite-8.0.6-venv"
    python = root / "bin" / "python"
    probe = [str(python), "-c", "import fuzzylite; assert fuzzylite.__version__ == '8.0.6'"]
    if python.exists() and subprocess.run(probe, capture_output=True).returncode == 0:
        return python
    shutil.rmtree(root, ignore_errors=True)  # absent or broken
    cache.mkdir(parents=True, exist_ok=True)
    build = Path(tempfile.mkdtemp(prefix="pyfuzzylite-build-", dir=cache))
    try:
        steps = [
            [sys.executable, "-m", "venv", str(build)],
            [str(build / "bin" / "python"), "-m", "pip", "install", "-q", PYFUZZYLITE, "numpy<2"],
        ]
        for step in steps:
            proc = subprocess.run(step, capture_output=True, text=True, timeout=900)
            if proc.returncode != 0:
                missing_tool(f"{PYFUZZYLITE} (`{' '.join(step[-4:])}` failed: {proc.stderr.strip()[-500:]})")
        # The venv finds itself from bin/python, so it may move; if another session built it meanwhile, use that.
        with contextlib.suppress(OSError):
            build.rename(root)
    finally:
        shutil.rmtree(build, ignore_errors=True)
    if subprocess.run(probe, capture_output=True).returncode != 0:
        missing_tool(f"{PYFUZZYLITE} in {root}")
    return python


@pytest.mark.slow
@CONTROLLERS
def test_pyfuzzylite_matches_the_layer(tmp_path, make, pyfuzzylite_python):
    """pyfuzzylite 8.0.6 agrees with the float64 layer to 1e-9 deg on 1,000 random inputs in the universes."""
    layer = make()
    write_fll(layer, tmp_path / "controller.fll")
    x = random_inputs()
    np.savetxt(tmp_path / "inputs.txt", x, fmt="%.17g")
    (tmp_path / "evaluate.py").write_text(EVALUATE)
    proc = subprocess.run(
        [str(pyfuzzylite_python), "evaluate.py", "controller.fll", "inputs.txt", "out.txt"],
        cwd=tmp_path, capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    y_py = np.loadtxt(tmp_path / "out.txt")
    assert y_py.shape == (1000,)
    np.testing.assert_allclose(y_py, layer_output(layer, x), rtol=0, atol=1e-9)
    if make is trained_like:
        assert y_py[0] > 135.0
