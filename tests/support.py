"""Helpers shared by several test modules, in one place: a test module imports from here, never from another
test module (fixtures shared by several modules are in conftest.py).

- command lines run in-process and what they leave: ``run_cli``, ``assert_one_line``, ``error_line``, ``tree``,
  ``snapshot``, ``strict_json``; a ``bench/`` script as a module: ``bench_script``;
- data files: ``DEMO``, ``demo_frame``, ``SCENARIO_HEADER`` and ``ID_HEADER`` (with the id column),
  ``GOOD_ROW``, ``write_text``, ``bad_scenario_files``;
- the six-drive training run (the ``small_world`` fixture): ``small_config``, ``quick_args``, ``InterruptAt``;
- layers: ``random_layer``, ``make_layer`` / ``VARIANTS``, ``central_difference``, ``mapping_samples``;
- exports checked by external tools: ``missing_tool``, ``trained_like``, ``trained_on_demos``, ``random_inputs``,
  ``layer_output``, ``run_octave``, ``octave_evalfis``, ``fuzzylite_cpp``, ``fuzzylite_cpp_model``;
- scikit-learn's estimator checks: ``WEIGHTS_NOT_REPEATS``.
"""

from __future__ import annotations

import functools
import importlib.util
import itertools
import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

from neurofuzzy.fuzzy.controller_file import paper_controller
from neurofuzzy.fuzzy.equations import weighted_loss
from neurofuzzy.fuzzy.gradients import named_parameter_groups
from neurofuzzy.fuzzy.layer import TSFuzzyLayer
from neurofuzzy.fuzzy.shared_layer import SharedTermLayer
from neurofuzzy.learn.config import AggregationConfig, DataConfig, RunConfig, ValidationConfig
from neurofuzzy.learn.training import TrainConfig
from neurofuzzy.world.scenarios import COLUMNS

REPO = Path(__file__).resolve().parents[1]
DEMO = sorted((REPO / "data" / "demos").glob("train-*.csv"))[0]

# --- command lines and what they leave on disk ------------------------------------------------------------------


def bench_script(name: str):
    """``bench/<name>.py`` loaded as a module (the bench folder is not a package)."""
    spec = importlib.util.spec_from_file_location(name, REPO / "bench" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run_cli(main, argv, capsys) -> tuple[int, str, str]:
    """Run a command line in-process: (exit code, stdout, stderr)."""
    try:
        code = main([str(a) for a in argv])
    except SystemExit as e:
        code = e.code
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line(err: str, *words: str) -> None:
    """stderr is exactly one line, no traceback, holding every word."""
    assert err.endswith("\n") and err.count("\n") == 1, err
    assert "Traceback" not in err and "np.float64" not in err
    for word in words:
        assert word in err, (word, err)


def error_line(capsys) -> str:
    """The one error line of a failed train.py (stderr may hold the run's log lines before it)."""
    err = capsys.readouterr().err
    assert "Traceback" not in err
    errors = [line for line in err.splitlines() if ": error: " in line]
    assert len(errors) == 1, err
    assert err.strip().splitlines()[-1] == errors[0]
    return errors[0]


def tree(root: Path) -> dict[str, bytes]:
    """Every regular file under ``root`` with its bytes (FIFOs are listed by name, never opened)."""
    out = {}
    for p in sorted(root.rglob("*")):
        if p.is_fifo():
            out[str(p.relative_to(root))] = b"<fifo>"
        elif p.is_file():
            out[str(p.relative_to(root))] = p.read_bytes()
    return out


def snapshot(folder: Path) -> dict[str, bytes]:
    """Name -> bytes of every file in ``folder`` (recursively)."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def strict_json(path: Path):
    """The JSON document in ``path``; NaN or Infinity in it fails the test (they are not JSON)."""

    def refuse(name):
        raise AssertionError(f"{path} holds {name}: not JSON")

    return json.loads(path.read_text(), parse_constant=refuse)


# --- data files -------------------------------------------------------------------------------------------------

#: A scenario file's header without and with the optional ``id`` column, and the canonical scenario's row.
SCENARIO_HEADER = ",".join(COLUMNS)
ID_HEADER = "id," + SCENARIO_HEADER
GOOD_ROW = "0,0,0,100,0,50,2,10"


def demo_frame() -> pd.DataFrame:
    """The first shipped training drive as read by pandas."""
    return pd.read_csv(DEMO)


def write_text(tmp_path: Path, text: str, name: str = "s.csv") -> Path:
    """``text`` written to ``tmp_path / name``; returns that path."""
    path = tmp_path / name
    path.write_text(text)
    return path


def bad_scenario_files(tmp_path: Path) -> dict[str, tuple[Path, tuple[str, ...]]]:
    """name -> (path, words its one-line message must hold)."""
    (tmp_path / "folder.csv").mkdir()
    os.mkfifo(tmp_path / "fifo.csv")
    (tmp_path / "binary.csv").write_bytes(bytes(range(256)) * 4)
    (tmp_path / "checkpoint.pt").write_bytes(b"PK\x03\x04" + bytes(200))
    files = {
        "missing": (tmp_path / "missing.csv", ("missing.csv", "does not exist")),
        "folder": (tmp_path / "folder.csv", ("folder.csv", "is a folder")),
        "fifo": (tmp_path / "fifo.csv", ("fifo.csv", "FIFO")),
        "binary": (tmp_path / "binary.csv", ("binary.csv", "not a UTF-8 text file")),
        "columns": (write_text(tmp_path, "id,start_x\na,0\n", "cols.csv"), ("cols.csv", "missing column")),
        "number": (write_text(tmp_path, f"{ID_HEADER}\na,0,zero,0,100,0,50,2,10\n", "num.csv"),
                   ("num.csv", "row 1", "'start_y'", "expected a number")),
        "semicolon": (write_text(tmp_path, ID_HEADER.replace(",", ";") + "\n", "semi.csv"),
                      ("semi.csv", "read as one field")),
        "huge": (write_text(tmp_path, f"{ID_HEADER}\na,1e300,0,0,100,0,50,2,10\n", "huge.csv"),
                 ("huge.csv", "'start_x'", "beyond any workspace")),
        "degrees": (write_text(tmp_path, f"{ID_HEADER}\na,0,0,45,100,0,50,2,10\n", "deg.csv"),
                    ("deg.csv", "'start_theta'", "degrees")),
        "duplicate": (write_text(tmp_path, f"{ID_HEADER}\na,{GOOD_ROW}\na,{GOOD_ROW}\n", "dup.csv"),
                      ("dup.csv", "row 2", "row 1")),
        "start at goal": (write_text(tmp_path, f"{ID_HEADER}\na,5,5,0,5,5,50,2,10\n", "sg.csv"),
                          ("sg.csv", "row 1", "the goal is the start")),
        "header only": (write_text(tmp_path, ID_HEADER + "\n", "empty.csv"), ("empty.csv", "no scenarios")),
        "checkpoint": (tmp_path / "checkpoint.pt", ("checkpoint.pt",)),
    }  # fmt: skip
    return files


# --- the six-drive training run (conftest.small_world) -----------------------------------------------------------


def small_config(world: Path, out, method: str = "autograd") -> RunConfig:
    """Three epochs and one aggregation round on the small world: a run of seconds."""
    return RunConfig(
        out=str(out), tensorboard=False, data=DataConfig(demos=str(world / "demos")),
        train=TrainConfig(method=method, epochs=3),
        aggregation=AggregationConfig(rounds=1, scenarios=str(world / "agg.csv")),
        validation=ValidationConfig(scenarios=str(world / "val.csv")),
    )  # fmt: skip


def quick_args(world: Path, out, *extra, data=None) -> list[str]:
    """One epoch, no aggregation, no TensorBoard: train.py's cheapest full run on the small world."""
    return [
        "--data", str(data or world / "demos"), "--out", str(out), "--epochs", "1", "--aggregate", "0",
        "--validation-scenarios", str(world / "val.csv"), "--no-tensorboard", "--threads", "1", *extra,
    ]  # fmt: skip


class InterruptAt:
    """A run callback that raises KeyboardInterrupt (what Ctrl-C does) after a given global epoch."""

    def __init__(self, epoch):
        self.epoch = epoch

    def on_epoch_end(self, epoch, layer, scalars):
        if epoch == self.epoch:
            raise KeyboardInterrupt


# --- layers -----------------------------------------------------------------------------------------------------


def random_layer(n_inputs=2, n_rules=21, n_outputs=1, seed=0, dtype=torch.float64) -> TSFuzzyLayer:
    """A per-rule Gaussian layer with centres in [-50, 50], widths in [2, 20], singletons in [-135, 135]."""
    torch.manual_seed(seed)
    layer = TSFuzzyLayer(n_inputs, n_rules, n_outputs, dtype=dtype)
    with torch.no_grad():
        layer.centres.uniform_(-50, 50)
        layer.widths.uniform_(2, 20)
        layer.singletons.uniform_(-135, 135)
    return layer


#: (membership, order, layout) of every layer variant.
VARIANTS = list(itertools.product(["gaussian", "gbell"], [0, 1], ["per-rule", "shared"]))


def make_layer(membership, order, layout, n_outputs=2, seed=0, dtype=torch.float64):
    """A 3-input layer with randomised parameters: 12 per-rule rules, or a 3 x 2 x 2 shared grid."""
    torch.manual_seed(seed)
    if layout == "shared":
        table = list(itertools.product(range(3), range(2), range(2)))
        layer = SharedTermLayer([3, 2, 2], table, n_outputs, constrained=False, dtype=dtype,
                                membership=membership, order=order)  # fmt: skip
    else:
        layer = TSFuzzyLayer(3, 12, n_outputs, dtype=dtype, membership=membership, order=order)
    with torch.no_grad():
        for name, p in named_parameter_groups(layer).items():
            if "centres" in name:
                p.uniform_(-2, 2)
            elif "widths" in name:
                p.uniform_(0.4, 1.5)
            elif "slopes" in name:
                p.uniform_(0.8, 3.0)
            else:
                p.normal_()
    return layer


def central_difference(layer, flat: torch.Tensor, i: int, x: torch.Tensor, y: torch.Tensor, h: float) -> float:
    """d weighted_loss(layer(x), y) / d flat[i] by central differences of step ``h``; ``flat[i]`` is restored.

    ``flat`` is a flat view of one of the layer's parameters (``param.data.view(-1)``).
    """
    old = flat[i].item()
    flat[i] = old + h
    up = weighted_loss(layer(x), y).item()
    flat[i] = old - h
    down = weighted_loss(layer(x), y).item()
    flat[i] = old
    return (up - down) / (2 * h)


def smooth_mapping(x: torch.Tensor) -> torch.Tensor:
    """A smooth avoidance-like surface over the universes: turn away from the obstacle, less when far."""
    theta, d = x[:, 0], x[:, 1]
    return (-90.0 * torch.tanh(theta / 35.0 + 0.3) * torch.exp(-d / 20.0)).unsqueeze(1)


def mapping_samples(n: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(n, 2) inputs over the universes and their (n, 1) ``smooth_mapping`` targets."""
    g = torch.Generator().manual_seed(seed)
    x = torch.stack([torch.rand(n, generator=g, dtype=torch.float64) * 180 - 90,
                     torch.rand(n, generator=g, dtype=torch.float64) * 30], dim=1)  # fmt: skip
    return x, smooth_mapping(x)


# --- exports checked by external tools ----------------------------------------------------------------------------


def missing_tool(what: str) -> None:
    """A missing external tool skips the test locally but fails it in CI (where a skip counts as a failure)."""
    if os.environ.get("CI"):
        pytest.fail(f"{what} is required in CI")
    pytest.skip(f"{what} is not available")


def trained_like(seed: int = 6) -> torch.nn.Module:
    """The paper's controller with every centre, width and singleton moved (a stand-in for a trained one).

    One singleton is pushed beyond the output universe (200 deg > 135) to show that nothing is clipped.
    """
    layer = paper_controller(dtype=torch.float64)
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        layer.centres += torch.randn(21, 2, generator=g, dtype=torch.float64) * torch.tensor([6.0, 2.0])
        layer.widths *= torch.exp(0.3 * (2 * torch.rand(21, 2, generator=g, dtype=torch.float64) - 1))
        layer.singletons += 10 * torch.randn(21, 1, generator=g, dtype=torch.float64)
        layer.singletons[0, 0] = 200.0  # r01 (S, LL), a corner of the input space
    return layer


@functools.cache
def _trained_parameters() -> dict:
    from neurofuzzy.learn.training import Trainer, TrainingData
    from neurofuzzy.shipped import shipped_path
    from neurofuzzy.world.drives import load_demonstrations

    data = load_demonstrations(shipped_path("demos"))
    cfg = TrainConfig(method="autograd", epochs=8, batch_size=512, lr=0.5, patience=20)
    trainer = Trainer(paper_controller(dtype=torch.float64), cfg)
    trainer.fit(TrainingData(data.inputs, data.targets))
    return {k: v.clone() for k, v in trainer.layer.state_dict().items()}


def trained_on_demos() -> torch.nn.Module:
    """The paper's controller really trained (8 epochs of Adam on the shipped drives), not just perturbed."""
    layer = paper_controller(dtype=torch.float64)
    layer.load_state_dict(_trained_parameters())
    return layer


def random_inputs(n: int = 1000, seed: int = 6) -> np.ndarray:
    """(n, 2) inputs in the universes, theta_obs in [-90, 90] deg and d_obs in [0, 30] units; the first row is
    the trained-like r01's centre (clipped to the universes), where that controller goes above 135 deg."""
    rng = np.random.default_rng(seed)
    x = np.column_stack([rng.uniform(-90, 90, n), rng.uniform(0, 30, n)])
    x[0] = np.clip(trained_like().centres[0].detach().numpy(), [-90, 0], [90, 30])
    return x


def layer_output(layer, x: np.ndarray) -> np.ndarray:
    """(B,) the layer's first output at the (B, M) inputs ``x``, in float64."""
    return layer(torch.tensor(x, dtype=torch.float64)).detach().numpy()[:, 0]


def run_octave(tmp_path, script: str) -> subprocess.CompletedProcess:
    """``script`` run by octave-cli in ``tmp_path`` with the fuzzy-logic toolkit loaded; it must succeed."""
    if shutil.which("octave-cli") is None:
        missing_tool("octave-cli (Debian packages octave, octave-fuzzy-logic-toolkit)")
    proc = subprocess.run(
        ["octave-cli", "--no-gui", "--norc", "--quiet", "--eval", "pkg load fuzzy-logic-toolkit; " + script],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    if "package fuzzy-logic-toolkit is not installed" in proc.stderr:
        missing_tool("Octave's fuzzy-logic-toolkit (Debian package octave-fuzzy-logic-toolkit)")
    assert proc.returncode == 0, proc.stderr
    return proc


def octave_evalfis(tmp_path, fis_path, x: np.ndarray) -> np.ndarray:
    """evalfis of every row of x in one Octave process."""
    np.savetxt(tmp_path / "inputs.txt", x, fmt="%.17g")
    run_octave(
        tmp_path,
        f"fis = readfis('{fis_path}'); X = dlmread('inputs.txt'); y = evalfis(X, fis); "
        "fid = fopen('out.txt', 'w'); fprintf(fid, '%.17g\\n', y); fclose(fid);",
    )
    return np.loadtxt(tmp_path / "out.txt")


def fuzzylite_cpp_model(layer, x: np.ndarray, threshold: float = 1e-6) -> np.ndarray:
    """An independent NumPy model of fuzzylite 6.0's evaluation: a rule fires only when its activation degree
    is greater than 0 by more than fuzzylite's macheps 1e-6 (``Rule::trigger``: ``Op::isGt(degree, 0.0)``);
    the others are left out of the weighted average."""
    c, w = layer.centres.detach().numpy(), layer.widths.detach().numpy()
    s = layer.singletons.detach().numpy()[:, 0]
    u = np.exp(-np.square(x[:, None, :] - c) / (2 * np.square(w))).prod(axis=-1)  # (B, N)
    u = np.where(u >= threshold, u, 0.0)
    return (u * s).sum(axis=1) / u.sum(axis=1)


def write_fld(path: Path, x: np.ndarray) -> None:
    """The (B, 2) inputs as a fuzzylite data file (a header of the input names, every digit of each float)."""
    lines = ["theta_obs d_obs"] + [" ".join(repr(float(v)) for v in row) for row in x]
    path.write_text("\n".join(lines) + "\n")


def fuzzylite_cpp(tmp_path: Path, fll: Path, x: np.ndarray) -> np.ndarray:
    """(B,) the fuzzylite command-line tool's output for the engine ``fll`` at the (B, 2) inputs ``x``."""
    if shutil.which("fuzzylite") is None:
        missing_tool("fuzzylite (Debian package fuzzylite)")
    write_fld(tmp_path / "inputs.fld", x)
    proc = subprocess.run(
        ["fuzzylite", "-i", str(fll), "-of", "fld", "-d", "inputs.fld", "-o", "out.fld", "-decimals", "17"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0 and "error" not in proc.stdout + proc.stderr, proc.stdout + proc.stderr
    out = np.loadtxt(tmp_path / "out.fld", skiprows=1, ndmin=2)
    # Inputs are echoed back with 17 decimals, equal to ~1e-16: they were read and kept in double precision.
    np.testing.assert_allclose(out[:, :2], x, rtol=1e-15, atol=1e-17)
    return out[:, 2]


# --- scikit-learn ---------------------------------------------------------------------------------------------------

#: The validation split, the standardisation and the clusters count rows, not weights, so a weight of 2 is not the
#: same fit as a repeated row (as for scikit-learn's own estimators with early stopping).
WEIGHTS_NOT_REPEATS = {
    "check_sample_weight_equivalence_on_dense_data": "the validation split and standardisation count rows"
}
