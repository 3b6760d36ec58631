"""Drive files (the CSV format, world/drive_files.py, read through world/drives.py): units, speed, magnitudes,
FIFOs, delimiters and non-finite cells are refused in one line naming the file, row and column (exit code 2 from
``python -m neurofuzzy.world.drives``); the writer refuses what the reader would.

The other cases of issue 15's data-file table: test_expert_command (scenario files given to the expert),
test_evaluate_outputs (given to evaluate), test_scenarios and test_metrics."""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from neurofuzzy.world import drives as drives_cli
from neurofuzzy.world.drives import DRIVE_COLUMNS, DriveFileError, load_demonstrations, read_drive, write_drive
from tests.support import DEMO, REPO, assert_one_line, demo_frame, run_cli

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
