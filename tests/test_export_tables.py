import csv
import io
import re
import subprocess
import sys

import torch

from neurofuzzy.export import export_all
from neurofuzzy.export.__main__ import main
from neurofuzzy.export.fis import read_fis
from neurofuzzy.export.tables import rules_csv, rules_markdown
from neurofuzzy.fuzzy.controller_file import PAPER_CONTROLLER_PATH, paper_controller, save_controller
from neurofuzzy.fuzzy.extraction import extract_rules
from neurofuzzy.fuzzy.layer import TSFuzzyLayer
from tests.support import trained_like

# Table 1 of docs/design.md §1, typed out as the CSV it must become.
PAPER_CSV = """d_obs \\ theta_obs,LL,ML,SL,EZ,SR,MR,LR
S,APP,MP,AGP,TGN,AGN,MN,APN
M,TPP,APP,MP,GN,MN,APN,TPN
L,EZ,TPP,APP,PN,APN,TPN,EZ
"""


def test_csv_of_the_paper_table():
    assert rules_csv(extract_rules(paper_controller())) == PAPER_CSV


def test_csv_after_moving_one_singleton():
    layer = paper_controller(dtype=torch.float64)
    with torch.no_grad():
        layer.singletons[20, 0] = -30.0  # r21 (L, LR): EZ -> nearest PN (-38.57)
    rows = list(csv.reader(io.StringIO(rules_csv(extract_rules(layer)))))
    expected = list(csv.reader(io.StringIO(PAPER_CSV)))
    expected[3][7] = "PN"
    assert rows == expected


def test_markdown_table_and_detail():
    layer = paper_controller(dtype=torch.float64)
    with torch.no_grad():
        layer.singletons[20, 0] = -30.0
        layer.centres[8, 0] = -31.0  # r09's theta_obs Gaussian now resembles SL
    md = rules_markdown(extract_rules(layer))
    assert "| d_obs \\ theta_obs | LL | ML | SL | EZ | SR | MR | LR |" in md
    assert "| S | APP | MP | AGP | TGN | AGN | MN | APN |" in md
    assert "| L | EZ | TPP | APP | PN | APN | TPN | **PN** (EZ) |" in md
    assert "- r09 (cell M/ML): theta_obs ML → SL" in md
    assert "- cell M/SL is named by 2 rules: r09, r10" in md
    assert "- cells named by no rule: M/ML" in md
    r21 = next(line for line in md.splitlines() if line.startswith("| r21 |"))
    assert "| EZ → PN | -30 | -30 |" in r21  # preset → tuned label, singleton, shift from EZ = 0
    assert sum(re.match(r"^\| r\d\d \|", line) is not None for line in md.splitlines()) == 21


def test_markdown_of_the_untrained_table_says_nothing_moved():
    md = rules_markdown(extract_rules(paper_controller()))
    assert "**" not in md.split("## Antecedents")[0].split("Bold**")[1]
    assert "Every rule's Gaussians still resemble the terms of its own cell most." in md


def test_export_all_writes_four_files(tmp_path):
    layer = trained_like()
    written = export_all(layer, tmp_path / "out")
    assert list(written) == ["rules.md", "rules.csv", "controller.fis", "controller.fll"]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == sorted(written)  # no temporary files left
    first = {k: p.read_bytes() for k, p in written.items()}
    export_all(layer, tmp_path / "out")
    assert {k: p.read_bytes() for k, p in written.items()} == first  # deterministic
    back = read_fis(written["controller.fis"], dtype=torch.float64)
    assert torch.equal(back.singletons, layer.singletons)
    bare = export_all(TSFuzzyLayer(2, 21, 1), tmp_path / "bare")  # a generic layer: no rule tables
    assert list(bare) == ["controller.fis", "controller.fll"]


def run_cli(*args):
    """The command line in this process (``python -m neurofuzzy.export`` itself is run once, below)."""
    return main([str(a) for a in args])


def test_python_dash_m(tmp_path):
    layer = trained_like()
    save_controller(layer, tmp_path / "tuned.json")
    proc = subprocess.run(
        [sys.executable, "-m", "neurofuzzy.export", str(tmp_path / "tuned.json"), "--to", str(tmp_path / "out")],
        capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    names = ("rules.md", "rules.csv", "controller.fis", "controller.fll")
    assert proc.stdout.split() == [str(tmp_path / "out" / n) for n in names]
    direct = export_all(layer, tmp_path / "direct")
    for n in names:
        assert (tmp_path / "out" / n).read_bytes() == direct[n].read_bytes(), n


def test_command_line_reads_a_shared_fis(tmp_path, capsys):
    assert run_cli(tmp_path / "absent.fis", "--to", tmp_path / "out") == 2
    assert "cannot read" in capsys.readouterr().err
    assert run_cli(PAPER_CONTROLLER_PATH, "--to", tmp_path / "paper") == 0
    # A shared-term .fis names its terms, so it is a controller too: exporting it gives back Table 1.
    assert run_cli(tmp_path / "paper" / "controller.fis", "--to", tmp_path / "again") == 0
    assert (tmp_path / "again" / "rules.csv").read_text() == PAPER_CSV
    assert (tmp_path / "again" / "controller.fll").read_text() == (tmp_path / "paper" / "controller.fll").read_text()


def test_command_line_refuses_shared_for_a_tuned_controller(tmp_path, capsys):
    save_controller(trained_like(), tmp_path / "tuned.json")
    assert run_cli(tmp_path / "tuned.json", "--to", tmp_path / "out", "--variant", "shared") == 2
    assert "no longer has shared terms" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_command_line_keeps_a_float32_controller_shared(tmp_path):
    """A float32 controller file is exported in its own dtype, so its untouched terms are still recognised
    as shared (in float64 its 12.74 would be 12.739999771118164 and look tuned)."""
    save_controller(paper_controller(dtype=torch.float32), tmp_path / "p32.json")
    assert run_cli(tmp_path / "p32.json", "--to", tmp_path / "out") == 0
    text = (tmp_path / "out" / "controller.fis").read_text()
    assert "NumMFs=21" not in text and "MF1='LL':'gaussmf',[12.739999771118164 -90.0]" in text
    assert (tmp_path / "out" / "rules.csv").read_text() == PAPER_CSV


def test_command_line_output_through_a_file_is_one_line(tmp_path, capsys):
    blocker = tmp_path / "afile"
    blocker.write_text("keep me")
    for args in (["--to", blocker], ["--to", blocker / "sub"], ["--onnx", blocker / "x.onnx"]):
        assert run_cli(PAPER_CONTROLLER_PATH, *args) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "python -m neurofuzzy.export: error:" in err
        assert "a file is in the way of the output folder" in err and "Traceback" not in err
    assert blocker.read_text() == "keep me"
