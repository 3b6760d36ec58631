import re

import numpy as np
import pytest
import torch

from neurofuzzy.export.fis import FisFormatError, fis_text, parse_fis, read_fis, write_fis
from neurofuzzy.export.system import describe
from neurofuzzy.fuzzy.controller_file import paper_controller
from tests.support import layer_output, octave_evalfis, random_inputs, run_octave, trained_like, trained_on_demos

LABELS = ["TGN", "GN", "AGN", "MN", "APN", "PN", "TPN", "EZ", "TPP", "PP", "APP", "MP", "AGP", "GP", "TGP"]
TABLE_1 = (
    ("APP", "MP", "AGP", "TGN", "AGN", "MN", "APN"),
    ("TPP", "APP", "MP", "GN", "MN", "APN", "TPN"),
    ("EZ", "TPP", "APP", "PN", "APN", "TPN", "EZ"),
)


# --- the text --------------------------------------------------------------------------------------------


def test_paper_table_is_written_with_shared_terms():
    text = fis_text(describe(paper_controller(dtype=torch.float64)))
    lines = text.splitlines()
    assert lines[:12] == [
        "[System]", "Name='neurofuzzy'", "Type='sugeno'", "Version=2.0", "NumInputs=2", "NumOutputs=1",
        "NumRules=21", "AndMethod='prod'", "OrMethod='probor'", "ImpMethod='prod'", "AggMethod='sum'",
        "DefuzzMethod='wtaver'",
    ]
    assert "MF1='LL':'gaussmf',[12.74 -90.0]" in lines
    assert "MF3='L':'gaussmf',[6.37 30.0]" in lines
    assert "MF11='APP':'constant',[57.857142857142854]" in lines
    assert lines.count("NumMFs=7") == 1 and lines.count("NumMFs=3") == 1 and lines.count("NumMFs=15") == 1
    rules = lines[lines.index("[Rules]") + 1:]
    assert len(rules) == 21
    assert rules[0] == "1 1, 11 (1) : 1"  # S/LL -> APP, the example of docs/design.md §6
    for n, line in enumerate(rules):
        i, j = divmod(n, 7)
        assert line == f"{j + 1} {i + 1}, {LABELS.index(TABLE_1[i][j]) + 1} (1) : 1"


def test_float32_layer_writes_its_own_numbers():
    """A float32 layer's preset 12.74 is 12.739999771118164: the file carries what the layer computes with."""
    text = fis_text(describe(paper_controller(dtype=torch.float32)))
    assert f"[{float(np.float32(12.74))!r} -90.0]" in text and "NumMFs=7" in text


def test_trained_controller_is_written_per_rule():
    layer = trained_like()
    lines = fis_text(describe(layer)).splitlines()
    assert lines.count("NumMFs=21") == 3
    rules = lines[lines.index("[Rules]") + 1:]
    assert rules == [f"{n} {n}, {n} (1) : 1" for n in range(1, 22)]
    mf = [ln for ln in lines if ln.startswith("MF4=")]
    assert mf[0].startswith("MF4='r04_") and "'gaussmf'" in mf[0]
    assert "MF1='r01_TGP':'constant',[200.0]" in lines  # nearest label of 200 is TGP (135)
    out_range = lines[lines.index("[Output1]") + 2]
    lowest = layer.singletons.min().item()
    assert lowest < -135.0 and out_range == f"Range=[{lowest!r} 200.0]"  # widened to hold every constant


def test_only_tuned_variables_go_per_rule():
    layer = paper_controller(dtype=torch.float64)
    with torch.no_grad():
        layer.singletons[9, 0] = 100.0
    lines = fis_text(describe(layer)).splitlines()
    assert lines.count("NumMFs=7") == 1 and lines.count("NumMFs=3") == 1 and lines.count("NumMFs=21") == 1
    assert "MF10='r10_AGP':'constant',[100.0]" in lines
    with pytest.raises(ValueError, match="no longer has shared labels"):
        describe(layer, variant="shared")
    per_rule = fis_text(describe(paper_controller(dtype=torch.float64), variant="per-rule"))
    assert per_rule.count("NumMFs=21") == 3 and "MF1='r01_LL':'gaussmf',[12.74 -90.0]" in per_rule


def test_writing_is_deterministic_and_atomic(tmp_path):
    layer = trained_like()
    write_fis(layer, tmp_path / "a.fis")
    write_fis(layer, tmp_path / "b.fis")
    assert (tmp_path / "a.fis").read_bytes() == (tmp_path / "b.fis").read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.fis", "b.fis"]


# --- reading ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("make", [lambda: paper_controller(dtype=torch.float64), trained_like])
def test_round_trip_is_bit_exact(tmp_path, make):
    layer = make()
    write_fis(layer, tmp_path / "c.fis")
    back = read_fis(tmp_path / "c.fis", dtype=torch.float64)
    for name in ("centres", "widths", "singletons"):
        assert torch.equal(getattr(back, name), getattr(layer, name)), name
    x = torch.tensor(random_inputs(200))
    assert torch.equal(back(x), layer(x))


def test_shared_file_gives_back_the_rule_base(tmp_path):
    layer = paper_controller(dtype=torch.float64)
    write_fis(layer, tmp_path / "c.fis")
    base, back = layer.rulebase, read_fis(tmp_path / "c.fis", dtype=torch.float64).rulebase
    assert back is not None
    assert back.table == TABLE_1 and back.labels == base.labels
    assert (back.row_input, back.column_input) == (1, 0)
    assert [(v.name, v.universe, v.terms) for v in back.inputs] == [(v.name, v.universe, v.terms) for v in base.inputs]
    assert back.output_universe == (-135.0, 135.0)


def test_per_rule_file_has_no_rule_base(tmp_path):
    write_fis(trained_like(), tmp_path / "c.fis")
    assert read_fis(tmp_path / "c.fis").rulebase is None


def test_reads_matlab_style_spacing_and_comments():
    text = """% written by hand
[System]
Name = 'tiny'
Type = 'sugeno'
Version = 2.0
NumInputs = 1
NumOutputs = 1
NumRules = 2
AndMethod = 'prod'
OrMethod = 'probor'
ImpMethod = 'prod'
AggMethod = 'max'
DefuzzMethod = 'wtaver'

[Input1]
Name = 'x'
Range = [0 10]
NumMFs = 2
MF1 = 'lo':'gaussmf',[2 0]
MF2 = 'hi':'gaussmf',[3, 10]

[Output1]
Name = 'y'
Range = [0 1]
NumMFs = 2
MF1 = 'zero':'constant',[0]
MF2 = 'one':'constant',1

[Rules]
1, 1 (1) : 1
2, 2 (1) : 1
"""
    system = parse_fis(text)
    assert system.inputs[0].terms[1].centre == 10.0 and system.inputs[0].terms[1].width == 3.0
    assert [t.value for t in system.output.terms] == [0.0, 1.0]
    assert system.rules == (((0,), (0,)), ((1,), (1,)))


def _paper_fis() -> list[str]:
    return fis_text(describe(paper_controller(dtype=torch.float64))).splitlines()


def _edit(lines, old, new):
    i = lines.index(old)
    return [*lines[:i], new, *lines[i + 1:]], i + 1


@pytest.mark.parametrize(
    "old, new, match",
    [
        ("Type='sugeno'", "Type='mamdani'", "Type: expected 'sugeno'"),
        ("AndMethod='prod'", "AndMethod='min'", "AndMethod"),
        ("DefuzzMethod='wtaver'", "DefuzzMethod='wtsum'", "DefuzzMethod"),
        ("NumOutputs=1", "NumOutputs=2", r"NumOutputs=2 but there is no \[Output2\] section"),
        ("NumInputs=2", "NumInputs=two", "NumInputs: expected a number"),
        ("MF1='LL':'gaussmf',[12.74 -90.0]", "MF1='LL':'trimf',[-120 -90 -60]", "gaussmf"),
        ("MF1='LL':'gaussmf',[12.74 -90.0]", "MF1='LL':'gaussmf',[0.0 -90.0]", "sigma must be > 0"),
        ("MF1='LL':'gaussmf',[12.74 -90.0]", "MF1='LL':'gaussmf',[12.74 abc]", "expected a number"),
        ("MF1='LL':'gaussmf',[12.74 -90.0]", "MF1=LL:gaussmf,[12.74 -90.0]", "expected 'name':'type'"),
        ("MF1='TGN':'constant',[-135.0]", "MF1='TGN':'linear',[1 2]", r"'linear' takes 3 values \[p_1 ... p_2 r\]"),
        ("MF1='LL':'gaussmf',[12.74 -90.0]", "MF1='LL':'gbellmf',[12.74 2 -90.0]", "mix gaussmf and gbellmf"),
        ("Range=[-90.0 90.0]", "Range=[90.0 -90.0]", "lo <= hi"),
        ("1 1, 11 (1) : 1", "1 1 11 (1) : 1", "expected a rule"),
        ("1 1, 11 (1) : 1", "1, 11 (1) : 1", "expected 2 input MF indices"),
        ("1 1, 11 (1) : 1", "8 1, 11 (1) : 1", "not an MF of 'theta_obs'"),
        ("1 1, 11 (1) : 1", "0 1, 11 (1) : 1", "0 = any"),
        ("1 1, 11 (1) : 1", "1 1, 16 (1) : 1", r"output 1 index 16 is not an MF of 'theta_rep' \(1..15\)"),
        ("1 1, 11 (1) : 1", "1 1, 11 (0.5) : 1", "weight must be 1"),
        ("1 1, 11 (1) : 1", "1 1, 11 (1) : 2", "connection must be 1"),
        ("NumMFs=7", "NumMFs=6", "unexpected MF7"),  # reported on the MF7 line, see below
        ("AggMethod='sum'", "AggMethod='max'", "merges rules with equal consequents"),
        ("Name='neurofuzzy'", "Name=neurofuzzy", "quoted string"),
        ("[Output1]", "Output1", "expected 'Key=value'"),
    ],
)
def test_malformed_fis_names_file_and_line(tmp_path, old, new, match):
    lines, number = _edit(_paper_fis(), old, new)
    if match == "unexpected MF7":
        number = next(i for i, ln in enumerate(lines, start=1) if ln.startswith("MF7="))
    path = tmp_path / "bad.fis"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(FisFormatError, match=match) as info:
        read_fis(path)
    assert info.value.line == number  # the first problem listed is the edited line
    message = str(info.value)
    assert "\n" not in message and re.match(rf"{re.escape(str(path))}: (\d+ problems: )?line {number}: ", message)


def test_missing_parts_are_named(tmp_path):
    lines = _paper_fis()
    rules_at = lines.index("[Rules]")
    at = rules_at + 1
    with pytest.raises(FisFormatError, match=rf"x.fis: line {at}: \[Rules\]: NumRules=21 \(line 7\) but 20 rules"):
        parse_fis("\n".join(lines[:-1]), "x.fis")
    with pytest.raises(FisFormatError, match="no \\[Rules\\] section"):
        parse_fis("\n".join(lines[:rules_at]), "x.fis")
    with pytest.raises(FisFormatError, match="line 1: expected a section header"):
        parse_fis("Name='x'\n", "x.fis")
    with pytest.raises(FisFormatError, match=f"line {lines.index('[Input1]') + 1}: \\[Input1\\]: missing Name"):
        parse_fis("\n".join(ln for ln in lines if ln != "Name='theta_obs'"), "x.fis")
    with pytest.raises(FisFormatError, match="cannot read"):
        read_fis(tmp_path / "absent.fis")


# --- against real Octave ---------------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("make", [lambda: paper_controller(dtype=torch.float64), trained_like, trained_on_demos],
                         ids=["paper", "perturbed", "trained"])
def test_octave_evalfis_matches_the_layer(tmp_path, make):
    """Octave's readfis + evalfis on 250 random inputs in the universes agree with the float64 layer to
    1e-6 deg (the outputs are not clipped to the output range: the trained one goes above 135 deg). Octave's
    evalfis costs ~17 ms of CPU per input, so 250, not the 1,000 of the other tools."""
    layer = make()
    write_fis(layer, tmp_path / "controller.fis")
    x = random_inputs(250)
    y_octave = octave_evalfis(tmp_path, "controller.fis", x)
    y_layer = layer_output(layer, x)
    assert y_octave.shape == (250,)
    np.testing.assert_allclose(y_octave, y_layer, rtol=0, atol=1e-6)
    if make is trained_like:
        assert y_layer[0] > 135.0


@pytest.mark.slow
def test_reads_a_file_rewritten_by_octave_writefis(tmp_path):
    """Octave's writefis keeps 15 significant digits of the gaussmf parameters (mat2str) but writes each
    constant with num2str, about 4 decimals: the rule base comes back, the singletons to ~5e-5 deg."""
    layer = paper_controller(dtype=torch.float64)
    write_fis(layer, tmp_path / "ours.fis")
    run_octave(tmp_path, "fis = readfis('ours.fis'); writefis(fis, 'octave.fis');")
    assert "MF2='GN':'constant',[-115.7143]" in (tmp_path / "octave.fis").read_text()
    back = read_fis(tmp_path / "octave.fis", dtype=torch.float64)
    assert back.rulebase is not None and back.rulebase.table == TABLE_1
    torch.testing.assert_close(back.centres, layer.centres, rtol=1e-14, atol=0)
    torch.testing.assert_close(back.widths, layer.widths, rtol=1e-14, atol=0)
    torch.testing.assert_close(back.singletons, layer.singletons, rtol=0, atol=5e-5)
