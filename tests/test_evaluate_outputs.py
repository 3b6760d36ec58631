"""evaluate.py as a careless user runs it: outputs that are FIFOs or links, a full disk, robot settings that make
a run meaningless, a controller that is not the robot's. Each case: one line, exit code 2 (or 0 where the run is
fine), and what is (not) on disk."""

import errno
import os
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from neurofuzzy import evaluate as evaluate_cli
from neurofuzzy.fuzzy.controller_file import save_controller
from tests.support import GOOD_ROW, ID_HEADER, REPO, assert_one_line, bad_scenario_files, run_cli, tree, write_text


@pytest.fixture
def suite(tmp_path):
    return write_text(tmp_path, f"{ID_HEADER}\na,{GOOD_ROW}\n", "suite.csv")


@pytest.mark.parametrize("flag", ["--json", "--per-scenario"])
def test_a_fifo_output_is_refused_before_the_evaluation_and_stays_a_fifo(tmp_path, capsys, suite, flag):
    fifo = tmp_path / "out"
    os.mkfifo(fifo)
    before = tree(tmp_path)
    code, out, err = run_cli(evaluate_cli.main, ["--scenarios", suite, flag, fifo], capsys)
    assert code == 2 and out == ""
    assert_one_line(err, f"error: {flag}: {fifo} is a FIFO (named pipe), not a regular file")
    assert stat.S_ISFIFO(os.stat(fifo).st_mode) and tree(tmp_path) == before


def test_a_json_symlink_is_followed_and_kept(tmp_path, capsys, suite):
    (tmp_path / "real.json").write_text("old")
    os.symlink("real.json", tmp_path / "m.json")
    code, out, err = run_cli(evaluate_cli.main, ["--scenarios", suite, "--json", tmp_path / "m.json"], capsys)
    assert code == 0 and err == ""
    assert (tmp_path / "m.json").is_symlink() and '"success_rate"' in (tmp_path / "real.json").read_text()


def test_a_json_symlink_to_an_input_is_refused(tmp_path, capsys, suite):
    os.symlink("suite.csv", tmp_path / "m.json")
    before = tree(tmp_path)
    code, out, err = run_cli(evaluate_cli.main, ["--scenarios", suite, "--json", tmp_path / "m.json"], capsys)
    assert code == 2 and out == ""
    assert_one_line(err, "--json", "is also an input", "it would be overwritten")
    assert tree(tmp_path) == before


def test_a_full_disk_is_one_line_naming_the_json_and_leaves_the_old_file(tmp_path, capsys, suite, monkeypatch):
    (tmp_path / "m.json").write_text("old")

    def enospc(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", enospc)
    code, out, err = run_cli(evaluate_cli.main, ["--scenarios", suite, "--json", tmp_path / "m.json"], capsys)
    assert code == 2 and "expert" not in out
    assert_one_line(err, f"cannot write the results: {tmp_path / 'm.json'}: No space left on device; nothing was "
                    "written")  # fmt: skip
    assert ".tmp" not in err
    assert (tmp_path / "m.json").read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == [
        "m.json", "suite.csv"]  # fmt: skip


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--robot-dt", "1e9"], "--robot-dt: a step of speed * dt = 1e+09 units is more than half the goal tolerance"),
        (["--robot-speed", "20"], "--robot-speed: a step of speed * dt = 2 units is more than half the goal tolerance"),
        (["--robot-goal-tolerance", "0.1"], "--robot-goal-tolerance: a step of speed * dt = 0.1 units is more than"),
        (["--robot-phi-max-deg", "90"], "--robot-phi-max-deg: must be < 90, got 90.0"),
        (["--robot-phi-max-deg", "0"], "--robot-phi-max-deg: must be > 0, got 0.0"),
        (["--robot-speed", "0"], "--robot-speed: must be > 0, got 0.0"),
        (["--robot-dt", "-0.1"], "--robot-dt: must be > 0, got -0.1"),
        (["--robot-max-steps", "0"], "--robot-max-steps: must be >= 1, got 0"),
    ],
)
def test_robot_settings_that_make_a_run_meaningless_are_refused_naming_the_option(tmp_path, capsys, suite, argv,
                                                                                  message):  # fmt: skip
    code, out, err = run_cli(evaluate_cli.main, ["--controller", "expert", "--scenarios", suite, *argv,
                                             "--json", tmp_path / "m.json"], capsys)  # fmt: skip
    assert code == 2 and out == ""
    assert_one_line(err, message)
    assert not (tmp_path / "m.json").exists()


def test_a_step_of_exactly_half_the_goal_tolerance_runs(capsys, suite):
    code, out, err = run_cli(evaluate_cli.main, ["--controller", "expert", "--scenarios", suite, "--robot-speed", "5"],
                         capsys)  # fmt: skip
    assert code == 0 and "expert" in out and err == ""


def test_a_three_input_estimator_is_one_line_saying_what_the_robot_needs(tmp_path, capsys, suite):
    from neurofuzzy.estimator import ANFISRegressor

    rng = np.random.default_rng(0)
    x = rng.normal(size=(60, 3))
    model = ANFISRegressor(n_terms=2, epochs=1).fit(x, x.sum(1))
    save_controller(model.layer_, tmp_path / "est.json")
    code, out, err = run_cli(evaluate_cli.main, ["--controller", tmp_path / "est.json", "--scenarios", suite], capsys)
    assert code == 2 and out == ""
    assert_one_line(err, f"{tmp_path / 'est.json'}: inputs: the controller has 3 inputs where the robot's needs 2 "
                    "(theta_obs deg, d_obs units)")  # fmt: skip


# --- names from files, bad scenario files and controllers (issue 15) ---------------------------------------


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


@pytest.mark.parametrize("case", ["fifo", "binary", "duplicate", "start at goal"])
def test_any_bad_scenario_file_given_to_evaluate_is_one_line(tmp_path, capsys, case):
    path, words = bad_scenario_files(tmp_path)[case]
    code, out, err = run_cli(evaluate_cli.main, ["--scenarios", path], capsys)
    assert code == 2 and out == ""
    assert_one_line(err, *words)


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

