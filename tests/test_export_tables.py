import csv
import io
import re
import subprocess
import sys

import pytest
import torch

from neurofuzzy.controller_file import PAPER_CONTROLLER_PATH, paper_controller, save_controller
from neurofuzzy.export import export_all
from neurofuzzy.export.fis import read_fis
from neurofuzzy.export.tables import rules_csv, rules_markdown
from neurofuzzy.extraction import extract_rules
from neurofuzzy.layer import TSFuzzyLayer
from tests.test_export_fis import trained_like

# Table 1 of design.md §1, typed out as the CSV it must become.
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
    with pytest.raises(ValueError, match="no rulebase"):
        export_all(TSFuzzyLayer(2, 21, 1), tmp_path / "bare")


def run_cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "neurofuzzy.export", *map(str, args)], capture_output=True, text=True, timeout=120
    )


def test_command_line(tmp_path):
    layer = trained_like()
    save_controller(layer, tmp_path / "tuned.json")
    proc = run_cli(tmp_path / "tuned.json", "--to", tmp_path / "out")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == [str(tmp_path / "out" / n) for n in
                                   ("rules.md", "rules.csv", "controller.fis", "controller.fll")]
    assert (tmp_path / "out" / "controller.fis").read_text() == (
        _export_text(layer, tmp_path / "direct", "controller.fis")
    )
    # A shared-term .fis is a controller too: exporting it gives back Table 1.
    proc = run_cli(tmp_path / "out2" / "controller.fis", "--to", tmp_path / "out3")
    assert proc.returncode == 2 and "cannot read" in proc.stderr
    assert run_cli(PAPER_CONTROLLER_PATH, "--to", tmp_path / "out2").returncode == 0
    proc = run_cli(tmp_path / "out2" / "controller.fis", "--to", tmp_path / "out3")
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "out3" / "rules.csv").read_text() == PAPER_CSV


def test_command_line_refuses_shared_for_a_tuned_controller(tmp_path):
    save_controller(trained_like(), tmp_path / "tuned.json")
    proc = run_cli(tmp_path / "tuned.json", "--to", tmp_path / "out", "--variant", "shared")
    assert proc.returncode == 2 and "no longer has shared terms" in proc.stderr
    assert not (tmp_path / "out").exists()


def _export_text(layer, out_dir, name):
    return export_all(layer, out_dir)[name].read_text()
