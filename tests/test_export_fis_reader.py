"""Reading any .fis a TS layer can hold (gbellmf, linear, several outputs), and refusing the rest with every
problem of the file in one line."""

import re

import numpy as np
import pytest
import torch

from neurofuzzy.export.fis import FisFormatError, read_fis, write_layer_fis
from neurofuzzy.fuzzy.layer import TSFuzzyLayer
from neurofuzzy.fuzzy.shared_layer import SharedTermLayer
from neurofuzzy.fuzzy.variables import attach_variables
from tests.support import make_layer, run_octave

VARIANTS = [("gbell", 1, "shared", 2), ("gbell", 0, "per-rule", 1), ("gaussian", 1, "per-rule", 2),
            ("gaussian", 0, "shared", 1), ("gbell", 1, "per-rule", 3)]  # fmt: skip


@pytest.mark.parametrize(("membership", "order", "layout", "n_outputs"), VARIANTS)
def test_generic_fis_round_trip_gives_the_same_layer(tmp_path, membership, order, layout, n_outputs):
    layer = make_layer(membership, order, layout, n_outputs=n_outputs)
    universes = [(-6.0, 6.0), (-5.0, 7.0), (-8.0, 4.0)]
    attach_variables(layer, ["speed", "load", "heat"], universes, [f"out{k}" for k in range(n_outputs)])
    write_layer_fis(layer, tmp_path / "m.fis")
    back = read_fis(tmp_path / "m.fis", dtype=torch.float64)
    assert isinstance(back, SharedTermLayer if layout == "shared" else TSFuzzyLayer)
    assert (back.membership, back.order, back.n_outputs, back.n_rules) == (membership, order, n_outputs, layer.n_rules)
    assert back.variables.input_names == ("speed", "load", "heat") and back.variables.universes == tuple(universes)
    assert back.variables.output_names == tuple(f"out{k}" for k in range(n_outputs))
    x = torch.randn(400, 3, generator=torch.Generator().manual_seed(3), dtype=torch.float64) * 3
    torch.testing.assert_close(back(x), layer(x), rtol=0, atol=1e-12)


HAND_FIS = """[System]
Name='hand'
Type='sugeno'
NumInputs=2
NumOutputs=2
NumRules=3
AndMethod='prod'
DefuzzMethod='wtaver'

[Input1]
Name='a'
Range=[-4 4]
NumMFs=2
MF1='lo':'gbellmf',[2 1.5 -1]
MF2='hi':'gbellmf',[3 2.5 2]

[Input2]
Name='b'
Range=[0 10]
NumMFs=2
MF1='near':'gbellmf',[4 1 2]
MF2='far':'gbellmf',[2.5 3 8]

[Output1]
Name='u'
Range=[-10 10]
NumMFs=2
MF1='c1':'linear',[0.5 -2 1]
MF2='c2':'constant',[3]

[Output2]
Name='v'
Range=[-10 10]
NumMFs=3
MF1='d1':'linear',[1 1 0]
MF2='d2':'linear',[-0.25 0.75 -2]
MF3='d3':'constant',[-1.5]

[Rules]
1 1, 1 1 (1) : 1
2 1, 2 2 (1) : 1
2 2, 1 3 (1) : 1
"""


def _hand_model(x: np.ndarray) -> np.ndarray:
    """The HAND_FIS system written out in numpy (gbellmf = 1 / (1 + |(x - c) / a|^(2b)), product AND, wtaver)."""
    def bell(v, a, b, c):
        return 1 / (1 + np.abs((v - c) / a) ** (2 * b))

    a, b = x[:, 0], x[:, 1]
    w = np.stack([bell(a, 2, 1.5, -1) * bell(b, 4, 1, 2), bell(a, 3, 2.5, 2) * bell(b, 4, 1, 2),
                  bell(a, 3, 2.5, 2) * bell(b, 2.5, 3, 8)], axis=1)  # fmt: skip
    u = np.stack([0.5 * a - 2 * b + 1, np.full_like(a, 3.0), 0.5 * a - 2 * b + 1], axis=1)
    v = np.stack([a + b, -0.25 * a + 0.75 * b - 2, np.full_like(a, -1.5)], axis=1)
    return np.stack([(w * u).sum(1), (w * v).sum(1)], axis=1) / w.sum(1, keepdims=True)


def test_a_hand_written_gbell_linear_two_output_file_equals_a_numpy_model(tmp_path):
    (tmp_path / "hand.fis").write_text(HAND_FIS)
    layer = read_fis(tmp_path / "hand.fis", dtype=torch.float64)
    assert isinstance(layer, SharedTermLayer) and layer.term_counts == (2, 2) and layer.n_rules == 3
    assert (layer.membership, layer.order, layer.n_outputs) == ("gbell", 1, 2)
    assert layer.variables.term_names == (("lo", "hi"), ("near", "far"))
    x = np.random.default_rng(0).uniform([-4, 0], [4, 10], size=(500, 2))
    np.testing.assert_allclose(layer(torch.tensor(x)).detach().numpy(), _hand_model(x), rtol=0, atol=1e-12)


OCTAVE_BUILD = """
fis = newfis('oct', 'sugeno', 'prod', 'probor', 'prod', 'sum', 'wtaver');
fis = addvar(fis, 'input', 'speed', [-5 5]);
fis = addmf(fis, 'input', 1, 'slow', 'gbellmf', [3 2 -4]);
fis = addmf(fis, 'input', 1, 'mid', 'gbellmf', [2.5 1 0.5]);
fis = addmf(fis, 'input', 1, 'fast', 'gbellmf', [4 3 3]);
fis = addvar(fis, 'input', 'load', [0 10]);
fis = addmf(fis, 'input', 2, 'low', 'gbellmf', [5 2 1]);
fis = addmf(fis, 'input', 2, 'high', 'gbellmf', [4.5 3 9]);
fis = addvar(fis, 'output', 'power', [-50 50]);
fis = addmf(fis, 'output', 1, 'p1', 'linear', [1.5 -0.25 2]);
fis = addmf(fis, 'output', 1, 'p2', 'linear', [-2 0.5 -1]);
fis = addmf(fis, 'output', 1, 'p3', 'constant', [7]);
fis = addvar(fis, 'output', 'heat', [-50 50]);
fis = addmf(fis, 'output', 2, 'h1', 'linear', [0.3 0.1 -4]);
fis = addmf(fis, 'output', 2, 'h2', 'linear', [-1 2 0.5]);
fis = addrule(fis, [1 1 1 1 1 1; 1 2 2 2 1 1; 2 1 3 1 1 1; 2 2 1 2 1 1; 3 1 2 1 1 1; 3 2 3 2 1 1]);
writefis(fis, 'octave.fis');
X = dlmread('inputs.txt'); y = evalfis(X, fis);
dlmwrite('out.txt', y, 'precision', '%.17g');
"""


def test_a_gbell_first_order_two_output_fis_written_by_octave_evaluates_as_octave_does(tmp_path):
    """Octave's newfis/addmf/addrule/writefis build the file (integer gbell slopes: the toolkit 0.4.6 reads no
    other), Octave's evalfis evaluates it; our reading of the file agrees to 1e-6."""
    x = np.random.default_rng(1).uniform([-5, 0], [5, 10], size=(300, 2))
    np.savetxt(tmp_path / "inputs.txt", x, fmt="%.17g")
    run_octave(tmp_path, OCTAVE_BUILD)
    y_octave = np.loadtxt(tmp_path / "out.txt", delimiter=",")
    layer = read_fis(tmp_path / "octave.fis", dtype=torch.float64)
    assert isinstance(layer, SharedTermLayer) and layer.term_counts == (3, 2)
    assert (layer.membership, layer.order, layer.n_outputs) == ("gbell", 1, 2)
    assert layer.variables.input_names == ("speed", "load") and layer.variables.output_names == ("power", "heat")
    y = layer(torch.tensor(x)).detach().numpy()
    assert y_octave.shape == y.shape == (300, 2)
    np.testing.assert_allclose(y, y_octave, rtol=0, atol=1e-6)


# --- refusals: every problem, with its line, in one line ------------------------------------------------


def test_every_problem_of_a_file_is_listed_with_its_line(tmp_path):
    text = (HAND_FIS.replace("Type='sugeno'", "Type='mamdani'")
            .replace("MF2='hi':'gbellmf',[3 2.5 2]", "MF2='hi':'trimf',[0 2 4]")
            .replace("MF1='near':'gbellmf',[4 1 2]", "MF1='near':'gbellmf',[4 x 2]")
            .replace("MF2='d2':'linear',[-0.25 0.75 -2]", "MF2='d2':'linear',[-0.25 -2]")
            .replace("1 1, 1 1 (1) : 1", "1 1, 1 1 (0.5) : 1")
            .replace("2 1, 2 2 (1) : 1", "-2 1, 2 2 (1) : 2"))  # fmt: skip
    (tmp_path / "bad.fis").write_text(text)
    with pytest.raises(FisFormatError) as info:
        read_fis(tmp_path / "bad.fis")
    message = str(info.value)
    lines = text.splitlines()

    def at(fragment):
        return next(i for i, ln in enumerate(lines, start=1) if fragment in ln)

    expected = [
        (at("Type="), "Type: expected 'sugeno'"), (at("'trimf'"), "expected 'gaussmf' with [sigma centre] or"),
        (at("[4 x 2]"), "MF1 parameters: expected a number, got 'x'"), (at("'d2'"), "'linear' takes 3 values"),
        (at("(0.5)"), "weight must be 1"), (at("-2 1, 2 2"), "0 = any and negative = NOT are not supported"),
        (at("-2 1, 2 2"), "connection must be 1 (AND)"),
    ]  # fmt: skip
    assert "\n" not in message and message.startswith(f"{tmp_path / 'bad.fis'}: {len(info.value.problems)} problems: ")
    for line, fragment in expected:
        assert any(n == line and fragment in p for n, p in info.value.problems), (line, fragment, message)
        assert re.search(rf"line {line}: [^;]*{re.escape(fragment)}", message)


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        ("MF1='lo':'gbellmf',[2 1.5 -1]", "MF1='lo':'gaussmf',[2 -1]", "mix gaussmf and gbellmf"),
        ("MF1='lo':'gbellmf',[2 1.5 -1]", "MF1='lo':'gbellmf',[2 -1]", r"'gbellmf' takes \[a b c\], got 2 values"),
        ("MF1='lo':'gbellmf',[2 1.5 -1]", "MF1='lo':'gbellmf',[2 0 -1]", "slope b must be > 0"),
        ("MF1='lo':'gbellmf',[2 1.5 -1]", "MF1='lo':'gbellmf',[-2 1.5 -1]", "width a must be > 0"),
        ("MF3='d3':'constant',[-1.5]", "MF3='d3':'trapmf',[1 2 3 4]", "expected a 'constant' \\[r\\] or 'linear'"),
        ("1 1, 1 1 (1) : 1", "1 1, 1 (1) : 1", "expected 2 output MF indices, got 1"),
        ("1 1, 1 1 (1) : 1", "1 1, 1 4 (1) : 1", "output 2 index 4 is not an MF of 'v'"),
        ("1 1, 1 1 (1) : 1", "0 1, 1 1 (1) : 1", "0 = any"),
        ("1 1, 1 1 (1) : 1", "1 1, 1 1 (1) : 2", r"connection must be 1 \(AND\)"),
        ("NumOutputs=2", "NumOutputs=3", r"NumOutputs=3 but there is no \[Output3\] section"),
        ("MF2='far':'gbellmf',[2.5 3 8]", "MF2='far':'gbellmf',[2.5 3 8e308]", "expected a finite number"),
    ],
)
def test_generic_refusals_name_the_line(tmp_path, old, new, match):
    assert old in HAND_FIS
    text = HAND_FIS.replace(old, new, 1)
    (tmp_path / "bad.fis").write_text(text)
    number = next(i for i, ln in enumerate(text.splitlines(), start=1) if ln == new)
    with pytest.raises(FisFormatError, match=match) as info:
        read_fis(tmp_path / "bad.fis")
    assert info.value.line == number and f"line {number}: " in str(info.value)


def test_degenerate_numbers_and_binary_files_are_refused(tmp_path):
    (tmp_path / "thin.fis").write_text(HAND_FIS.replace("[4 1 2]", "[1e-300 1 2]"))
    with pytest.raises(FisFormatError, match=r"thin\.fis: \(file\): a degenerate controller: input 'b' term 'near': "
                                             r"width 1e-300: expected at least 1e-06"):  # fmt: skip
        read_fis(tmp_path / "thin.fis")
    (tmp_path / "binary.fis").write_bytes(b"\x80\x02\xff\x00 not text")
    with pytest.raises(FisFormatError, match=r"binary\.fis: \(file\): not a \.fis text file: byte 0 is not UTF-8"):
        read_fis(tmp_path / "binary.fis")


@pytest.mark.parametrize("newline", [b"\n", b"\r\n"], ids=["LF", "CRLF"])
def test_a_fis_saved_with_a_byte_order_mark_reads_as_without(tmp_path, capsys, newline):
    """Windows Notepad saves UTF-8 with a byte-order mark (and CRLF); MATLAB reads such a file, so do we."""
    from neurofuzzy import evaluate as evaluate_cli
    from neurofuzzy.export.__main__ import main as export_main
    from neurofuzzy.fuzzy.controller_file import PAPER_CONTROLLER_PATH, paper_controller
    from neurofuzzy.world.scenarios import CANONICAL_PATH

    assert export_main([str(PAPER_CONTROLLER_PATH), "--to", str(tmp_path / "x")]) == 0
    plain = (tmp_path / "x" / "controller.fis").read_bytes()
    (tmp_path / "bom.fis").write_bytes(b"\xef\xbb\xbf" + plain.replace(b"\n", newline))
    layer = read_fis(tmp_path / "bom.fis", dtype=torch.float64)
    without = read_fis(tmp_path / "x" / "controller.fis", dtype=torch.float64)
    for key, value in without.state_dict().items():
        assert torch.equal(layer.state_dict()[key], value), key
    x = torch.tensor([[-30.0, 4.0], [10.0, 20.0], [0.0, 1.0]], dtype=torch.float64)
    torch.testing.assert_close(layer(x), paper_controller(dtype=torch.float64)(x), rtol=1e-6, atol=1e-4)
    capsys.readouterr()
    assert export_main([str(tmp_path / "bom.fis"), "--to", str(tmp_path / "y")]) == 0
    assert (tmp_path / "y" / "controller.fis").read_bytes() == plain  # written back without the mark
    argv = ["--controller", str(tmp_path / "bom.fis"), "--scenarios", str(CANONICAL_PATH)]
    assert evaluate_cli.main(argv) == 0 and "bom.fis" in capsys.readouterr().out


def test_a_controller_json_with_a_byte_order_mark_reads(tmp_path):
    from neurofuzzy.fuzzy.controller_file import PAPER_CONTROLLER_PATH, load_controller

    (tmp_path / "bom.json").write_bytes(b"\xef\xbb\xbf" + PAPER_CONTROLLER_PATH.read_bytes().replace(b"\n", b"\r\n"))
    back, paper = load_controller(tmp_path / "bom.json"), load_controller(PAPER_CONTROLLER_PATH)
    for key, value in paper.state_dict().items():
        assert torch.equal(back.state_dict()[key], value), key
