"""The scripted expert's command (``python -m neurofuzzy.world.expert``, ``neurofuzzy.expert``): names from
scenario files never choose where it writes, and any bad scenario file or output folder is one line (exit code 2),
nothing overwritten."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from neurofuzzy.safe_paths import safe_file_name
from neurofuzzy.world import expert as expert_cli
from neurofuzzy.world.expert import ScriptedExpert, write_drives
from neurofuzzy.world.scenarios import COLUMNS, Scenarios
from tests.support import GOOD_ROW, ID_HEADER, REPO, assert_one_line, bad_scenario_files, run_cli, tree, write_text


def test_an_escaping_scenario_id_stays_inside_the_experts_out(tmp_path, capsys, monkeypatch):
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    absolute = tmp_path / "abs"  # an absolute id, inside this test's folder so that no other file is at risk
    other_row = GOOD_ROW.replace(",2,", ",-2,")
    scenarios = write_text(tmp_path, f"{ID_HEADER}\n../../x,{GOOD_ROW}\n{absolute},{other_row}\n")
    monkeypatch.chdir(work)
    before = tree(tmp_path)
    code, out, _ = run_cli(expert_cli.main, ["--scenarios", scenarios, "--out", "out"], capsys)
    assert code == 0 and "wrote 2 drive file(s)" in out
    new = set(tree(tmp_path)) - set(before)
    assert new == {"a/b/out/x.csv", f"a/b/out/{safe_file_name(absolute)}.csv"}
    assert not Path(f"{absolute}.csv").exists()


def test_ids_that_make_the_same_file_name_get_two_files(tmp_path):
    row = [float(v) for v in GOOD_ROW.split(",")]
    cols = {c: torch.tensor([row[i], row[i]], dtype=torch.float64) for i, c in enumerate(COLUMNS)}
    suite = Scenarios(**cols, ids=["a/b", "a_b"])  # distinct ids, one sanitised name
    _, paths = write_drives(ScriptedExpert(), suite, tmp_path)
    assert sorted(p.name for p in paths) == ["a_b-2.csv", "a_b.csv"] and len(list(tmp_path.iterdir())) == 2


CASES = ["missing", "folder", "fifo", "binary", "columns", "number", "semicolon", "huge", "degrees", "duplicate",
         "start at goal", "header only", "checkpoint"]  # fmt: skip


@pytest.mark.parametrize("case", CASES)
def test_any_bad_scenario_file_given_to_the_expert_is_one_line(tmp_path, capsys, case):
    path, words = bad_scenario_files(tmp_path)[case]
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    (out_dir / "kept.csv").write_text("an earlier drive\n")
    before = tree(tmp_path)
    code, out, err = run_cli(expert_cli.main, ["--scenarios", path, "--out", out_dir], capsys)
    assert code == 2 and out == ""
    assert_one_line(err, "--scenarios", *words)
    assert tree(tmp_path) == before


def test_python_m_neurofuzzy_expert_is_the_same_command(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    bad = write_text(tmp_path, "id;start_x\n", "semi.csv")
    for module in ("neurofuzzy.expert", "neurofuzzy.world.expert"):
        proc = subprocess.run([sys.executable, "-m", module, "--scenarios", str(bad), "--out", str(tmp_path / "o")],
                              capture_output=True, text=True, timeout=300, cwd=REPO, env=env)  # fmt: skip
        assert proc.returncode == 2 and proc.stdout == ""
        assert_one_line(proc.stderr, "semi.csv", "read as one field")
    assert not (tmp_path / "o").exists()


def test_expert_out_that_cannot_be_a_folder_is_refused_before_driving(tmp_path, capsys):
    (tmp_path / "file").write_text("x")
    good = write_text(tmp_path, f"{ID_HEADER}\na,{GOOD_ROW}\n")
    for out in (tmp_path / "file", tmp_path / "file" / "sub"):
        code, stdout, err = run_cli(expert_cli.main, ["--scenarios", good, "--out", out], capsys)
        assert code == 2 and stdout == ""
        assert_one_line(err, "--out", "is not a folder")
    assert (tmp_path / "file").read_text() == "x"


def test_a_start_within_the_goal_tolerance_is_reported_not_a_traceback(tmp_path, capsys):
    suite = write_text(tmp_path, f"{ID_HEADER}\nnear,5,5,0,5.5,5,50,2,10\nok,{GOOD_ROW}\n")
    code, out, err = run_cli(expert_cli.main, ["--scenarios", suite, "--out", tmp_path / "o"], capsys)
    assert code == 1 and err == "" and "no step taken" in out and "near" in out
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["ok.csv"]

