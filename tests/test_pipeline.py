"""End-to-end: train.py into a temporary run directory, evaluate.py on its result, interrupt and resume."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import pytest
import torch

from neurofuzzy.evaluate import main as evaluate_main
from neurofuzzy.fuzzy.controller_file import load_controller
from neurofuzzy.learn.pipeline import TrainingRun
from neurofuzzy.train import main
from tests.support import REPO, InterruptAt, run_cli, small_config


def small_args(world, out, *extra):
    return [
        "--data", str(world / "demos"), "--out", str(out), "--epochs", "3", "--aggregate", "1",
        "--aggregation-scenarios", str(world / "agg.csv"), "--validation-scenarios", str(world / "val.csv"),
        "--no-tensorboard", "--threads", "1", *extra,
    ]  # fmt: skip


def run_script(*args, **kw):
    return subprocess.run([sys.executable, *args], cwd=REPO, capture_output=True, text=True, timeout=600, **kw)


@pytest.fixture(scope="module")
def trained(small_world, tmp_path_factory):
    """``train.py`` (a child process, stderr a pipe) run once on the small world: (its folder, the process)."""
    out = tmp_path_factory.mktemp("trained") / "run"
    return out, run_script("train.py", *small_args(small_world, out))


@pytest.mark.slow
def test_train_then_evaluate_end_to_end(small_world, trained, tmp_path, capsys):
    out, proc = trained
    assert proc.returncode == 0, proc.stderr
    for name in ("checkpoint.pt", "controller.json", "metrics.json", "config.json", "train.log",
                 "rules.md", "rules.csv", "controller.fis", "controller.fll"):  # fmt: skip
        assert (out / name).is_file(), name
    assert "before" in proc.stdout and "after" in proc.stdout and "SPL" in proc.stdout
    # stderr is a pipe here: whole log lines, no progress-bar redraws
    assert "\r" not in proc.stderr and "round 1: fit ended after 3 epochs" in proc.stderr

    ckpt = torch.load(out / "checkpoint.pt", weights_only=True)
    assert {"model", "optimizer", "config"} <= set(ckpt["trainer"])
    assert ckpt["trainer"]["trainer"]["epoch"] >= 1
    assert ckpt["trainer"]["trainer"]["best_val_loss"] < float("inf")
    assert ckpt["run"]["phase"] == "done"

    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["after"]["imitation_rmse_deg"] < metrics["before"]["imitation_rmse_deg"]
    assert len(metrics["rounds"]) == 2 and metrics["data"]["drives"] == 6

    tuned = load_controller(out / "controller.json")
    assert not torch.equal(tuned.singletons, load_controller(REPO / "data" / "paper_controller.json").singletons)

    report = tmp_path / "eval.json"
    argv = ["--controller", out / "controller.json", "--scenarios", small_world / "val.csv", "--json", report]
    code, _, err = run_cli(evaluate_main, argv, capsys)
    assert code == 0, err
    row = json.loads(report.read_text())
    assert row["n"] == 12
    # evaluate.py on the validation suite agrees with the run's own closed-loop "after" figures.
    assert row["success_rate"] == pytest.approx(metrics["after"]["closed_loop"]["success_rate"])
    assert row["spl"] == pytest.approx(metrics["after"]["closed_loop"]["spl"])


def test_refuses_to_overwrite_a_run(small_world, tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "checkpoint.pt").write_bytes(b"")
    with pytest.raises(FileExistsError, match="--resume"):
        TrainingRun.from_config(small_config(small_world, out))


@pytest.fixture(scope="module")
def whole_runs(small_world, tmp_path_factory):
    """method -> the folder of an uninterrupted in-process run (made once per method and torch thread count: the
    result bits depend on the threads)."""
    made = {}

    def whole(method):
        key = (method, torch.get_num_threads())
        if key not in made:
            made[key] = tmp_path_factory.mktemp(f"whole-{method}") / "run"
            TrainingRun.from_config(small_config(small_world, made[key], method=method)).run()
        return made[key]

    return whole


@pytest.mark.slow
@pytest.mark.parametrize("method, stop_epoch", [("autograd", 2), ("autograd", 5), ("manual", 4)])
def test_interrupt_and_resume_gives_the_same_controller(small_world, tmp_path, method, stop_epoch, whole_runs):
    whole = whole_runs(method)

    cut = tmp_path / "cut"
    with pytest.raises(KeyboardInterrupt):
        TrainingRun.from_config(small_config(small_world, cut, method=method), [InterruptAt(stop_epoch)]).run()
    assert (cut / "checkpoint.pt").is_file() and not (cut / "controller.json").exists()
    TrainingRun.resume(cut).run()

    assert (cut / "controller.json").read_bytes() == (whole / "controller.json").read_bytes()
    m_whole = json.loads((whole / "metrics.json").read_text())
    m_cut = json.loads((cut / "metrics.json").read_text())
    assert m_cut["rounds"] == m_whole["rounds"]


@pytest.mark.slow
@pytest.mark.skipif(os.name != "posix", reason="SIGINT to a child process")
def test_ctrl_c_leaves_a_checkpoint_and_resume_finishes(small_world, trained, tmp_path):
    whole, whole_proc = trained  # train.py with the same options, not interrupted
    assert whole_proc.returncode == 0, whole_proc.stderr

    cut = tmp_path / "cut"
    # A child started from a background job inherits SIGINT ignored, and Python then installs no
    # KeyboardInterrupt handler: give it the default disposition, as a terminal's Ctrl-C finds it.
    proc = subprocess.Popen([sys.executable, "train.py", *small_args(small_world, cut)], cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))  # fmt: skip
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        if (cut / "checkpoint.pt").exists():
            ckpt = torch.load(cut / "checkpoint.pt", weights_only=True)
            if ckpt["trainer"]["trainer"]["global_epoch"] >= 2:
                break
        time.sleep(0.05)
    if proc.poll() is not None:
        pytest.skip("the run finished before it could be interrupted")
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "--resume" in err and not (cut / "controller.json").exists()

    resumed = run_script("train.py", "--resume", "--out", str(cut), "--no-tensorboard")
    assert resumed.returncode == 0, resumed.stderr
    assert (cut / "controller.json").read_bytes() == (whole / "controller.json").read_bytes()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--data", "/nonexistent/demos"], "no such drive file or folder"),
        (["--resume"], "no checkpoint to resume from"),
        (["--method", "autograd", "--epochs", "-1"], "epochs"),
    ],
)
def test_bad_input_is_a_clear_error_and_writes_nothing(tmp_path, capsys, args, message):
    out = tmp_path / "run"
    code, _, err = run_cli(main, ["--out", out, *args], capsys)
    assert code == 2
    assert message in err and "Traceback" not in err
    assert not out.exists()


@pytest.fixture(scope="module")
def interrupted_once(small_world, tmp_path_factory):
    """A run stopped (as by Ctrl-C) after global epoch 2, in round 0 (made once per module)."""
    cut = tmp_path_factory.mktemp("interrupted") / "cut"
    with pytest.raises(KeyboardInterrupt):
        TrainingRun.from_config(small_config(small_world, cut), [InterruptAt(2)]).run()
    return cut


@pytest.fixture
def interrupted(interrupted_once, tmp_path):
    """A copy of that stopped run's folder for one test (--resume takes the folder it is given as --out)."""
    return shutil.copytree(interrupted_once, tmp_path / "cut")


@pytest.mark.parametrize(
    "args, message",
    [
        (["--lr", "0.5"], "--lr 0.5: the run was started with 0.1"),
        (["--seed", "1"], "--seed 1: the run was started with 0"),
        (["--method", "manual"], "--method manual: the run was started with autograd"),
        (["--robot-speed", "2"], "--robot-speed 2.0: the run was started with 1.0"),
        (["--epochs", "2"], "--epochs 2: the run was started with 3; --resume can extend it, not shorten it"),
        (["--lr", "inf"], "--lr: must be a finite number, got inf"),
    ],
)
def test_resume_refuses_an_option_that_would_change_the_result(interrupted, capsys, args, message):
    before = (interrupted / "checkpoint.pt").read_bytes()
    code, _, err = run_cli(main, ["--resume", "--out", interrupted, *args], capsys)
    assert code == 2, err
    assert message in err and len(err.strip().splitlines()) == 1
    assert (interrupted / "checkpoint.pt").read_bytes() == before and not (interrupted / "controller.json").exists()


def test_resume_accepts_the_saved_value_again(interrupted, small_world):
    run = TrainingRun.resume(interrupted, {"train.lr": 0.1, "data.demos": str(small_world / "demos")})
    assert run.cfg == small_config(small_world, interrupted) and run.new_changes == []


@pytest.mark.slow
def test_resume_with_more_epochs_applies_them_and_says_so(interrupted, capsys):
    code, _, err = run_cli(main, ["--resume", "--out", interrupted, "--epochs", "5"], capsys)
    assert code == 0, err
    assert "resume: --epochs 5 (was 3) from round 0, phase fit on" in err
    ckpt = torch.load(interrupted / "checkpoint.pt", weights_only=True)
    assert ckpt["run_config"]["train"]["epochs"] == 5
    assert ckpt["trainer"]["trainer"]["global_epoch"] == 10  # both fits ran 5 epochs (patience 4 cannot stop sooner)
    assert json.loads((interrupted / "config.json").read_text())["train"]["epochs"] == 5
    metrics = json.loads((interrupted / "metrics.json").read_text())
    assert metrics["changed_on_resume"] == ["--epochs 5 (was 3) from round 0, phase fit on"]

    code, _, err = run_cli(main, ["--resume", "--out", interrupted, "--epochs", "6"], capsys)
    assert code == 2 and "has finished; start a new run to train longer" in err
