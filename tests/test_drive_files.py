"""Issue 15, the data-file side: every bad drive or scenario file and every bad output path is one line (exit code
2 from a command line), names from files never choose where we write, and nothing is overwritten.

Each test is a case of the issue's table, run as a user would run it."""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from neurofuzzy import evaluate as evaluate_cli
from neurofuzzy.safe_paths import safe_file_name
from neurofuzzy.world import drives as drives_cli
from neurofuzzy.world import expert as expert_cli
from neurofuzzy.world.drives import DRIVE_COLUMNS, DriveFileError, load_demonstrations, read_drive, write_drive
from neurofuzzy.world.evaluation import format_table
from neurofuzzy.world.expert import ScriptedExpert, write_drives
from neurofuzzy.world.metrics import suite_metrics
from neurofuzzy.world.scenarios import COLUMNS, ScenarioFileError, Scenarios, load_scenarios
from neurofuzzy.world.simulator import simulate
from tests.support import DEMO, GOOD_ROW, ID_HEADER, REPO, assert_one_line, demo_frame, run_cli, tree, write_text

# --- 1. drive files: units, speed, magnitudes, FIFOs, delimiters, non-finite cells ---------------------------


def test_degrees_without_theta_des_are_refused_naming_file_column_and_row(tmp_path, capsys):
    frame = demo_frame().drop(columns=["theta_des"])
    frame["theta"], frame["phi"] = np.degrees(frame["theta"]), np.degrees(frame["phi"])
    path = tmp_path / "deg.csv"
    frame.to_csv(path, index=False)
    row = int(np.flatnonzero(frame["theta"].abs() > 2 * math.pi)[0]) + 1
    with pytest.raises(DriveFileError, match=rf"deg\.csv: row {row} .*'theta'.*radians.*degrees"):
        load_demonstrations(path)
    code, out, err = run_cli(drives_cli.main, [path], capsys)
    assert code == 2 and out == ""
    assert_one_line(err, "deg.csv", f"row {row}", "'theta'", "degrees")


def test_steering_in_degrees_is_refused_even_when_the_heading_looks_like_radians(tmp_path):
    frame = demo_frame().drop(columns=["theta_des"])
    frame["theta"] = 0.01  # a heading of 0.01 deg (or rad): no help from the heading check
    frame["phi"] = np.degrees(frame["phi"])
    frame.to_csv(tmp_path / "d.csv", index=False)
    row = int(np.flatnonzero(frame["phi"].abs() > math.pi / 2)[0]) + 1
    with pytest.raises(DriveFileError, match=rf"row {row} .*'phi'.*pi/2"):
        read_drive(tmp_path / "d.csv")


def test_shipped_drives_pass_the_unit_check():
    for demos in (REPO / "data" / "demos", REPO / "data" / "demos-cluttered"):
        assert load_demonstrations(demos).summary.drives == len(list(demos.glob("*.csv"))) >= 40


@pytest.mark.parametrize("speed", [0.0, -1.0])
def test_non_positive_speed_is_refused_naming_the_row(tmp_path, speed):
    frame = demo_frame()
    frame.loc[6, "v"] = speed
    frame.to_csv(tmp_path / "v.csv", index=False)
    with pytest.raises(DriveFileError, match=r"v\.csv: row 7 \(line 8\), column 'v': the forward speed must be > 0"):
        read_drive(tmp_path / "v.csv")


@pytest.mark.parametrize("column", ["x", "y", "goal_x", "obstacle_y", "obstacle_r"])
def test_positions_beyond_any_workspace_are_refused(tmp_path, column):
    frame = demo_frame()
    frame[column] = frame[column].astype(float)
    rows = slice(None) if column in ("goal_x", "obstacle_y", "obstacle_r") else 4  # constants stay constant
    frame.loc[rows, column] = 1e300
    frame.to_csv(tmp_path / "big.csv", index=False)
    with pytest.raises(DriveFileError) as e:
        read_drive(tmp_path / "big.csv")
    row = 1 if rows != 4 else 5
    assert f"row {row} " in str(e.value) and repr(column) in str(e.value) and "1e+300 is beyond any workspace" in str(
        e.value
    )


def test_extra_obstacle_beyond_any_workspace_is_refused(tmp_path):
    frame = demo_frame()
    frame["obstacle2_x"], frame["obstacle2_y"], frame["obstacle2_r"] = -1e300, 0.0, 1.0
    frame.to_csv(tmp_path / "big2.csv", index=False)
    with pytest.raises(DriveFileError, match=r"'obstacle2_x': -1e\+300 is beyond any workspace"):
        read_drive(tmp_path / "big2.csv")


@pytest.mark.parametrize("column", [*DRIVE_COLUMNS, "theta_des"])
@pytest.mark.parametrize("cell", ["inf", "-inf", "nan", ""])
def test_non_finite_cells_are_refused_in_every_numeric_column(tmp_path, column, cell):
    frame = demo_frame().astype(str)
    frame.loc[9, column] = cell
    frame.to_csv(tmp_path / "nf.csv", index=False)
    with pytest.raises(DriveFileError) as e:
        read_drive(tmp_path / "nf.csv")
    assert f"row 10 (line 11), column {column!r}: expected a finite number" in str(e.value)


@pytest.mark.parametrize("fifo_name", ["x.csv", "a.csv"])
def test_a_fifo_in_a_data_folder_is_refused_at_once(tmp_path, fifo_name):
    folder = tmp_path / "data"
    folder.mkdir()
    shutil.copy(DEMO, folder / "m.csv")
    os.mkfifo(folder / fifo_name)
    for target in (folder, folder / fifo_name):
        proc = subprocess.run(
            [sys.executable, "-m", "neurofuzzy.world.drives", str(target)],
            capture_output=True, text=True, timeout=120, cwd=REPO, env={**os.environ, "PYTHONPATH": str(REPO)},
        )  # fmt: skip
        assert proc.returncode == 2 and proc.stdout == ""
        assert_one_line(proc.stderr, fifo_name, "FIFO")


def test_a_folder_named_like_a_drive_is_refused(tmp_path):
    (tmp_path / "sub.csv").mkdir()
    shutil.copy(DEMO, tmp_path / "m.csv")
    with pytest.raises(DriveFileError, match=r"sub\.csv: is a folder"):
        load_demonstrations(tmp_path)


def test_semicolon_delimited_drive_is_named_as_such(tmp_path, capsys):
    demo_frame().to_csv(tmp_path / "semi.csv", sep=";", index=False)
    code, _, err = run_cli(drives_cli.main, [tmp_path / "semi.csv"], capsys)
    assert code == 2
    assert_one_line(err, "semi.csv", "the header was read as one field", "comma-separated")
    assert "missing column" not in err


@pytest.mark.parametrize(
    ("edit", "words"),
    [
        (lambda f: f.__setitem__("t", 0.9), "time must increase, got 0.9 after 0.9"),
        (lambda f: f.loc.__setitem__((3, "goal_x"), 0.9), "goal_x must be constant within a drive, got 0.9"),
        (lambda f: f.__setitem__("obstacle_r", -0.9), "the radius must be positive, got -0.9"),
        (lambda f: f.loc.__setitem__((2, "v"), -0.9), "the forward speed must be > 0, got -0.9"),
    ],
)
def test_messages_print_plain_numbers(tmp_path, edit, words):
    frame = demo_frame()
    for c in ("t", "goal_x", "obstacle_r", "v"):
        frame[c] = frame[c].astype(float)
    edit(frame)
    frame.to_csv(tmp_path / "p.csv", index=False)
    with pytest.raises(DriveFileError) as e:
        read_drive(tmp_path / "p.csv")
    assert words in str(e.value) and "np." not in str(e.value)


def test_the_writer_refuses_a_drive_in_degrees_and_writes_nothing(tmp_path):
    target = tmp_path / "d.csv"
    target.write_text("keep me\n")
    with pytest.raises(DriveFileError, match="'theta'.*degrees"):
        write_drive(target, t=[0.0, 0.1], x=0.0, y=0.0, theta=[90.0, 91.0], phi=0.0, v=1.0, goal_x=50.0,
                    goal_y=0.0, obstacle_x=20.0, obstacle_y=0.0, obstacle_r=2.0)  # fmt: skip
    assert target.read_text() == "keep me\n" and sorted(p.name for p in tmp_path.iterdir()) == ["d.csv"]


# --- 2. names from files never choose where we write ----------------------------------------------------------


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


def test_duplicate_scenario_ids_are_refused_naming_both_rows(tmp_path):
    path = write_text(tmp_path, f"{ID_HEADER}\nx,{GOOD_ROW}\ny,{GOOD_ROW}\nx,{GOOD_ROW}\n")
    with pytest.raises(ScenarioFileError, match=r"row 3 \(line 4\), column 'id': the id 'x' is already the id of row 1"):  # noqa: E501
        load_scenarios(path)
    clash = write_text(tmp_path, f"{ID_HEADER}\nrow2,{GOOD_ROW}\n,{GOOD_ROW}\n", "clash.csv")  # row 2 is 'row2'
    with pytest.raises(ScenarioFileError, match="row 2 .*'row2' is already the id of row 1"):
        load_scenarios(clash)


def test_evaluate_plots_stay_inside_plots_and_never_share_a_file(tmp_path, capsys, monkeypatch):
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    suite = write_text(tmp_path, f"{ID_HEADER}\n../../../x,{GOOD_ROW}\ncanonical,{GOOD_ROW.replace(',2,', ',-2,')}\n")
    monkeypatch.chdir(work)
    before = tree(tmp_path)
    code, _, _ = run_cli(evaluate_cli.main, ["--scenarios", suite, "--plots", "figs", "--n-plots", "2"], capsys)
    assert code == 0
    new = sorted(set(tree(tmp_path)) - set(before))
    assert new == ["a/b/figs/workspace_canonical-2.png", "a/b/figs/workspace_canonical.png",
                   "a/b/figs/workspace_x.png"]  # fmt: skip


# --- 3. one line and exit 2 instead of tracebacks ------------------------------------------------------------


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


@pytest.mark.parametrize("case", ["fifo", "binary", "duplicate", "start at goal"])
def test_any_bad_scenario_file_given_to_evaluate_is_one_line(tmp_path, capsys, case):
    path, words = bad_scenario_files(tmp_path)[case]
    code, out, err = run_cli(evaluate_cli.main, ["--scenarios", path], capsys)
    assert code == 2 and out == ""
    assert_one_line(err, *words)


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


def evaluate_outputs(tmp_path: Path) -> dict[str, tuple[list, tuple[str, ...]]]:
    folder = tmp_path / "folder"
    folder.mkdir()
    (tmp_path / "file").write_text("x")
    suite = write_text(tmp_path, f"{ID_HEADER}\na,{GOOD_ROW}\n", "suite.csv")
    return {
        "--json folder": (["--json", folder], ("--json", "is a folder")),
        "--json under a file": (["--json", tmp_path / "file" / "m.json"], ("--json", "is not a folder")),
        "--json folder name": (["--json", f"{tmp_path}/new/"], ("--json", "names a folder")),
        "--per-scenario folder": (["--per-scenario", folder], ("--per-scenario", "is a folder")),
        "--plots file": (["--plots", tmp_path / "file"], ("--plots", "is not a folder")),
        "--plots under a file": (["--plots", tmp_path / "file" / "figs"], ("--plots", "is not a folder")),
        "--json is the input": (["--json", suite], ("--json", "is also an input")),
        "--paper --out file": (["--paper", "--out", tmp_path / "file"], ("--out", "is not a folder")),
    }


@pytest.mark.parametrize("case", ["--json folder", "--json under a file", "--json folder name", "--per-scenario folder",
                                  "--plots file", "--plots under a file", "--json is the input",
                                  "--paper --out file"])  # fmt: skip
def test_evaluate_checks_its_outputs_before_the_evaluation_runs(tmp_path, capsys, case):
    argv, words = evaluate_outputs(tmp_path)[case]
    before = tree(tmp_path)
    code, out, err = run_cli(evaluate_cli.main, ["--scenarios", tmp_path / "suite.csv", *argv], capsys)
    assert code == 2
    assert out == ""  # no table: nothing was evaluated, so no result was lost
    assert_one_line(err, *words)
    assert tree(tmp_path) == before


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into a read-only folder")
def test_evaluate_refuses_a_read_only_json_folder(tmp_path, capsys):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        code, out, err = run_cli(evaluate_cli.main, ["--json", locked / "m.json"], capsys)
    finally:
        locked.chmod(0o755)
    assert code == 2 and out == ""
    assert_one_line(err, "--json", "not writable")


@pytest.mark.parametrize("content", [b"\x80\x02}q\x00(X\x05\x00\x00\x00model" + bytes(300), bytes(range(256))])
def test_evaluate_refuses_a_checkpoint_or_binary_controller_in_one_line(tmp_path, capsys, content):
    ctrl = tmp_path / "checkpoint.pt"
    ctrl.write_bytes(content)
    torch.save({"model": {"w": torch.zeros(2)}}, tmp_path / "real.pt")
    for path in (ctrl, tmp_path / "real.pt"):
        argv = ["--controller", path, "--scenarios", REPO / "data" / "scenarios" / "canonical.csv"]
        code, out, err = run_cli(evaluate_cli.main, argv, capsys)
        assert code == 2 and out == ""
        assert_one_line(err, path.name)


def test_evaluate_refuses_a_fifo_or_folder_controller_without_opening_it(tmp_path):
    os.mkfifo(tmp_path / "c.json")
    (tmp_path / "d.json").mkdir()
    for name, words in (("c.json", "FIFO"), ("d.json", "is a folder")):
        proc = subprocess.run([sys.executable, "-m", "neurofuzzy.evaluate", "--controller", str(tmp_path / name),
                               "--scenarios", str(REPO / "data" / "scenarios" / "canonical.csv")],
                              capture_output=True, text=True, timeout=300, cwd=REPO,
                              env={**os.environ, "PYTHONPATH": str(REPO)})  # fmt: skip
        assert proc.returncode == 2 and proc.stdout == ""
        assert_one_line(proc.stderr, "--controller", name, words)


# --- 4. start = goal: no NaN SPL ------------------------------------------------------------------------------


def test_a_start_on_the_goal_scores_spl_one_not_nan():
    row = [5.0, 5.0, 0.0, 5.0, 5.0, 50.0, 2.0, 10.0]
    suite = Scenarios(**{c: torch.tensor([v], dtype=torch.float64) for c, v in zip(COLUMNS, row, strict=True)},
                      ids=["here"])  # fmt: skip
    result = simulate(suite, lambda x: torch.zeros(x.shape[0], 1, dtype=x.dtype))
    assert int(result.steps[0]) == 0 and float(result.path_length[0]) == 0.0
    m = suite_metrics(result, suite)
    assert m["spl"] == 1.0 and m["mean_path_ratio"] == 1.0 and m["success_rate"] == 1.0
    assert "nan" not in format_table([{"controller": "c", **m}])
