"""The ``train`` command (``neurofuzzy.train.main``, issue 15's training run): bad numbers, shared run folders,
unlearnable data, and one-line errors.

Every CLI case asserts the one-line message, exit code 2, and that nothing in the run folder was overwritten (or,
for a new folder, that nothing was written at all). ``neurofuzzy.train.main`` runs in-process on the six-drive
world (conftest.small_world) with one epoch and no aggregation, a run of a few seconds.
"""

import dataclasses
import json
import math
import os
import re
import subprocess
import sys
import time

import pandas as pd
import pytest
import torch
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from neurofuzzy.fuzzy.controller_file import build_controller, load_controller
from neurofuzzy.learn.callbacks import TrainingCallback
from neurofuzzy.learn.pipeline import TrainingRun, _training_data
from neurofuzzy.learn.run_folder import RunFolderLock
from neurofuzzy.learn.training import NumericalError, TrainConfig, Trainer, TrainingData, TrainingDataError
from neurofuzzy.train import main
from neurofuzzy.views.tensorboard import TensorBoardCallback
from neurofuzzy.world.drives import load_demonstrations, split_by_drive
from tests.support import REPO, InterruptAt, error_line, quick_args, small_config, snapshot, strict_json

# --- 1. bad numbers ------------------------------------------------------------------------------------------


def test_lr_overflow_stops_in_one_line_and_the_checkpoint_resumes_with_a_smaller_lr(small_world, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(quick_args(small_world, out, "--lr", "1e300")) == 2
    line = error_line(capsys)
    # The terms are kept a strong partition and the singletons in the output universe, so the loss stays finite:
    # the step that overflows is what stops the fit (training.within_range).
    cause = "the centres became inf after an optimiser step"
    assert f"error: epoch 1 of round 0: {cause} (--lr 1e+300 too large?)" in line
    assert f"resume with --resume --out {out} --lr 0.1" in line  # the default: a tenth of 1e300 is no advice
    assert sorted(p.name for p in out.iterdir()) == [".lock", "checkpoint.pt", "config.json", "train.log"]
    assert strict_json(out / "config.json")["train"]["lr"] == 1e300
    ckpt = torch.load(out / "checkpoint.pt", weights_only=True)
    assert ckpt["run"]["numerical_stop"]["cause"] == cause
    assert ckpt["trainer"]["trainer"]["global_epoch"] == 0  # the last good state: before epoch 1
    assert all(torch.isfinite(v).all() for v in ckpt["trainer"]["model"].values())
    assert f"epoch 1 of round 0: {cause}" in (out / "train.log").read_text()

    # The stop lets --resume change a train setting (otherwise refused: test_pipeline).
    assert main(["--resume", "--out", str(out), "--lr", "0.01", "--threads", "1"]) == 0
    capsys.readouterr()
    layer = load_controller(out / "controller.json")
    assert all(torch.isfinite(p).all() for p in layer.parameters())
    metrics = strict_json(out / "metrics.json")
    assert metrics["changed_on_resume"] == [
        f"stopped at epoch 1 of round 0: {cause}",
        "--lr 0.01 (was 1e+300) from round 0, phase fit on",
    ]
    assert strict_json(out / "config.json")["train"]["lr"] == 0.01
    assert torch.load(out / "checkpoint.pt", weights_only=True)["run"]["numerical_stop"] is None


def test_after_a_normal_stop_resume_still_refuses_a_train_setting(small_world, tmp_path, capsys):
    out = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        TrainingRun.from_config(small_config(small_world, out), [InterruptAt(1)]).run()
    before = snapshot(out)
    assert main(["--resume", "--out", str(out), "--lr", "0.01"]) == 2
    assert "--lr 0.01: the run was started with 0.1; --resume continues a run with its own settings" in (
        error_line(capsys)
    )
    assert snapshot(out) == before


def sharp_data(n=400, seed=0):
    g = torch.Generator().manual_seed(seed)
    x = torch.stack([torch.rand(n, generator=g, dtype=torch.float64) * 180 - 90,
                     torch.rand(n, generator=g, dtype=torch.float64) * 30], 1)  # fmt: skip
    return TrainingData(x, (-x[:, :1] / 3).clone())


@pytest.mark.parametrize(
    "method, rates, blamed",
    [
        ("autograd", {"lr": 1e300}, ("lr",)),
        ("hybrid", {"lr": 1e300}, ("lr",)),
        ("manual", {"gamma_a": 1e300}, ("gamma_a", "gamma_b", "gamma_c")),
        ("manual", {"gamma_c": 1e300}, ("gamma_a", "gamma_b", "gamma_c")),
    ],
)
def test_every_gradient_source_stops_on_a_non_finite_number(method, rates, blamed):
    layer = build_controller("per-rule", dtype=torch.float64)  # no strong partition to clamp the steps
    trainer = Trainer(layer, TrainConfig(method=method, epochs=3, batch_size=64, **rates))
    with pytest.raises(NumericalError) as caught:
        trainer.fit(sharp_data())
    e = caught.value
    assert e.epoch == 1 and e.global_epoch == 1 and trainer.state.epoch == 0
    assert re.search(r"(loss|gradient of the \w+|centres|widths|singletons) became (nan|inf)", e.cause), e.cause
    assert set(e.settings) <= set(blamed) and e.settings
    assert trainer.state.best_parameters is None and trainer.state.history == []  # nothing non-finite was kept


def test_a_step_to_a_non_finite_parameter_names_its_group():
    layer = build_controller("per-rule", dtype=torch.float64)
    trainer = Trainer(layer, TrainConfig(method="manual", gamma_c=1e308, batch_size=400))
    data = sharp_data()
    data = TrainingData(data.inputs, data.targets * 1e10)  # a gradient of ~1e10 times 1e308 overflows
    with pytest.raises(NumericalError, match="the singletons became inf after an optimiser step") as caught:
        trainer.fit(data)
    assert caught.value.settings == ("gamma_c",)


def test_training_data_with_a_non_finite_row_is_refused_naming_it():
    x = torch.zeros(5, 2, dtype=torch.float64)
    x[3, 1] = math.nan
    with pytest.raises(TrainingDataError, match=r"sample 3 has a non-finite input \(0, nan\); 1 of 5"):
        TrainingData(x, torch.zeros(5, 1))
    with pytest.raises(TrainingDataError, match="sample 1 has a non-finite weight"):
        TrainingData(torch.zeros(2, 2), torch.zeros(2, 1), torch.tensor([1.0, math.inf]))
    with pytest.raises(TrainingDataError, match="sample 0 has a negative weight"):
        TrainingData(torch.zeros(2, 2), torch.zeros(2, 1), torch.tensor([-1.0, 1.0]))
    with pytest.raises(TrainingDataError, match=r"inputs must be \(S, M\)"):
        TrainingData(torch.zeros(3), torch.zeros(3, 1))


def test_a_non_finite_sample_of_the_demonstrations_names_its_drive_file_and_row(small_world):
    cfg = small_config(small_world, "unused")
    demos = load_demonstrations(small_world / "demos", cfg.robot)
    inputs = demos.inputs.clone()
    inputs[7, 0] = math.inf
    bad = dataclasses.replace(demos, inputs=inputs)
    path, row = demos.paths[int(demos.drive_index[7])], int(demos.row_index[7])
    with pytest.raises(TrainingDataError, match=rf"{path}: row {row}: the sample .*\(inf, "):
        _training_data(bad, cfg)


# --- 2. one run per folder -----------------------------------------------------------------------------------

HOLD = ("import sys, time; from neurofuzzy.learn.run_folder import RunFolderLock; "
        "lock = RunFolderLock(sys.argv[1]).acquire(); print('held', flush=True); time.sleep(60)")  # fmt: skip


def test_a_run_into_a_folder_another_process_uses_is_refused_naming_it(small_world, tmp_path, capsys):
    out = tmp_path / "run"
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(out)], cwd=REPO, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        before = snapshot(out)
        assert main(quick_args(small_world, out)) == 2
        assert f"error: {out}: another run (pid {holder.pid}) is using this folder" in error_line(capsys)
        (out / "checkpoint.pt").write_bytes(b"a checkpoint being written")  # --resume is refused the same way
        before = snapshot(out)
        assert main(["--resume", "--out", str(out)]) == 2
        assert f"another run (pid {holder.pid})" in error_line(capsys)
        assert snapshot(out) == before
    finally:
        holder.kill()
        holder.wait()


@pytest.mark.slow
def test_two_runs_started_together_on_one_folder_one_runs_the_other_is_refused(small_world, tmp_path):
    out = tmp_path / "run"
    cmd = [sys.executable, "train.py", *quick_args(small_world, out, "--epochs", "2")]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    procs = [subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]  # fmt: skip
    results = [(p.wait(timeout=600), *p.communicate()) for p in procs]
    codes = sorted(rc for rc, _, _ in results)
    assert codes == [0, 2], results
    (_, _, refused_err), = [r for r in results if r[0] == 2]
    (_, _, ran_err), = [r for r in results if r[0] == 0]
    assert len(refused_err.strip().splitlines()) == 1 and "Traceback" not in refused_err
    assert f"{out}: another run (pid " in refused_err or "already holds a run" in refused_err
    # Everything in the folder is the one run's: its log alone, a config and metrics of one run.
    assert (out / "train.log").read_text().count("round 0: fitting") == 1
    assert len(strict_json(out / "metrics.json")["rounds"]) == 1
    assert ran_err.count("round 0: fitting") == 1


def test_a_folder_holding_another_runs_outputs_is_not_overwritten(small_world, tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "controller.json").write_text("{}")
    (out / "metrics.json").write_text("{}")
    before = snapshot(out)
    assert main(quick_args(small_world, out)) == 2
    line = error_line(capsys)
    assert f"{out} holds another run's outputs (controller.json, metrics.json) but no checkpoint to resume" in line
    assert "--out" in line and snapshot(out) == before and not (out / ".lock").exists()


def test_a_new_run_into_a_folder_with_a_checkpoint_is_refused(small_world, tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "checkpoint.pt").write_bytes(b"another run's")
    before = snapshot(out)
    assert main(quick_args(small_world, out)) == 2
    assert "already holds a run; pass --resume to continue it or choose --out" in error_line(capsys)
    assert snapshot(out) == before


def test_temporaries_of_a_killed_write_are_removed_at_the_next_start(small_world, tmp_path, caplog):
    out = tmp_path / "run"
    out.mkdir()
    stale = [out / ".checkpoint.pt.k2x9_q.tmp.pt", out / ".metrics.json.ab12cd.tmp.json"]
    for path in stale:
        path.write_bytes(b"half a file")
    keep = out / "notes.txt.tmp"  # not one of ours: left alone
    keep.write_text("mine")
    cfg = dataclasses.replace(small_config(small_world, out), aggregation=dataclasses.replace(
        small_config(small_world, out).aggregation, rounds=0), train=TrainConfig(epochs=1))  # fmt: skip
    run = TrainingRun.from_config(cfg)
    assert not any(p.exists() for p in stale) and keep.exists()
    with caplog.at_level("INFO", logger="neurofuzzy"):
        run.run()
    assert "removed 2 temporary files left by an interrupted write" in caplog.text
    assert (out / "controller.json").is_file() and not run.lock


# --- 3. options and data ---------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "args, message",
    [
        (["--lr", "0"], "--lr: must be > 0, got 0.0"),
        (["--lr", "inf"], "--lr: must be a finite number, got inf"),
        (["--lr", "nan"], "--lr: must be a finite number, got nan"),
        (["--aggregate", "-3"], "--aggregate: must be >= 0, got -3"),
        (["--near-distance", "0"], "--near-distance: must be > 0, got 0.0"),
        (["--validation-fraction", "0"], "--validation-fraction: must be > 0, got 0.0"),
        (["--validation-fraction", "1"], "--validation-fraction: must be < 1, got 1.0"),
        (["--aggregate", "1", "--aggregation-stride", "0"], "--aggregation-stride: must be >= 1, got 0"),
        (["--epochs", "0"], "--epochs: must be >= 1, got 0"),
        (["--batch-size", "0"], "--batch-size: must be >= 1, got 0"),
        (["--robot-speed", "-1"], "--robot-speed: must be > 0, got -1.0"),
        (["--device", "nonsense"], "--device: not a torch device: 'nonsense'"),
        pytest.param(["--device", "cuda"], "--device: cuda: CUDA is not available on this machine",
                     marks=pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has CUDA")),
        pytest.param(["--device", "cuda:7"], "--device: cuda:7: this machine has",
                     marks=pytest.mark.skipif(not torch.cuda.is_available() or torch.cuda.device_count() > 7,
                                              reason="needs CUDA with fewer than 8 devices")),
    ],
)
def test_a_bad_option_is_refused_at_once_naming_its_flag(small_world, tmp_path, capsys, args, message):
    out = tmp_path / "run"
    assert main(quick_args(small_world, out, *args)) == 2
    line = error_line(capsys)
    assert message in line and "np." not in line
    assert not out.exists()


def drives_with_the_obstacle_out_of_view(world, folder):
    folder.mkdir()
    for path in sorted((world / "demos").glob("*.csv"))[:3]:
        frame = pd.read_csv(path)
        frame["obstacle_x"], frame["obstacle_y"] = 1e4, 1e4
        frame.to_csv(folder / path.name, index=False)
    return folder


def test_data_with_no_learnable_sample_is_refused_naming_the_folder(small_world, tmp_path, capsys):
    data = drives_with_the_obstacle_out_of_view(small_world, tmp_path / "far")
    out = tmp_path / "run"
    assert main(quick_args(small_world, out, data=data)) == 2
    assert f"error: {data}: no learnable sample in the 3 drives: the obstacle is never in view" in error_line(capsys)
    assert not out.exists()


def test_validation_drives_without_a_sample_are_refused_unless_allowed(small_world, tmp_path, capsys):
    data = drives_with_the_obstacle_out_of_view(small_world, tmp_path / "mixed")
    for path in sorted((small_world / "demos").glob("*.csv"))[3:]:
        (data / path.name).write_bytes(path.read_bytes())  # 3 drives without a sample, 3 with
    loaded = load_demonstrations(data)
    seed = next(s for s in range(50) if split_by_drive(loaded, 0.2, s).validation.summary.samples == 0)
    out = tmp_path / "run"
    assert main(quick_args(small_world, out, "--seed", str(seed), data=data)) == 2
    line = error_line(capsys)
    assert f"error: {data}: the validation drive holds no learnable sample (1 drives," in line
    assert "--allow-no-validation" in line and not out.exists()


def test_a_single_drive_is_refused_unless_no_validation_is_allowed(small_world, tmp_path, capsys):
    one = tmp_path / "one"
    one.mkdir()
    first = sorted((small_world / "demos").glob("*.csv"))[0]
    (one / first.name).write_bytes(first.read_bytes())
    out = tmp_path / "run"
    assert main(quick_args(small_world, out, data=one)) == 2
    assert (f"error: {one}: no drive is left for validation (only 1 drive); record more drives, or pass "
            "--allow-no-validation") in error_line(capsys)  # fmt: skip
    assert not out.exists()

    assert main(quick_args(small_world, out, "--allow-no-validation", data=one)) == 0
    err = capsys.readouterr().err
    assert "training RMSE" in err and "0 validation drives (0 samples)" in err
    metrics = strict_json(out / "metrics.json")
    assert metrics["validation_drives"] == 0 and metrics["after"]["imitation_rmse_deg"] is None


def test_split_by_drive_refuses_an_empty_validation_set_unless_allowed(small_world):
    data = load_demonstrations(small_world / "demos")
    one = data.subset([0])
    with pytest.raises(ValueError, match=r"no drive is left for validation \(only 1 drive\)"):
        split_by_drive(one, 0.2)
    with pytest.raises(ValueError, match=r"validation fraction 0\)"):
        split_by_drive(data, 0.0)
    train, val = split_by_drive(one, 0.2, allow_no_validation=True)
    assert train.n_drives == 1 and val.n_drives == 0 and len(val) == 0
    assert split_by_drive(data, 0.2).validation.n_drives == 1  # six drives: one held out, as before


# --- 4. one line instead of a traceback --------------------------------------------------------------------------


def fake_checkpoint(path, kind):
    if kind == "empty":
        path.write_bytes(b"")
    elif kind == "junk":
        path.write_text("hello\n")
    elif kind == "not ours":
        torch.save({"model": torch.ones(3)}, path)
    elif kind == "lr inf":  # what a version that accepted --lr inf saved
        torch.save({"run_config": {"train": {"lr": math.inf}}, "trainer": {}, "run": {}}, path)
    else:  # truncated: the first half of a real torch file
        torch.save({"run_config": {}, "trainer": {"model": torch.ones(1000)}, "run": {}}, path)
        path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


@pytest.mark.parametrize(
    "kind, message",
    [
        ("empty", "checkpoint.pt: the checkpoint is empty; it cannot be resumed"),
        ("truncated", "checkpoint.pt: cannot be read as a checkpoint (truncated, or not a torch file)"),
        ("junk", "checkpoint.pt: cannot be read as a checkpoint (truncated, or not a torch file)"),
        ("not ours", "checkpoint.pt: not the checkpoint of a training run (no run_config, trainer, run)"),
        ("lr inf", "checkpoint.pt: its saved settings are not valid (checkpoint run_config.train.lr: must be a "
                   "finite number, got inf); it cannot be resumed"),
    ],
)
def test_resume_on_a_damaged_or_foreign_checkpoint_is_one_line(tmp_path, capsys, kind, message):
    out = tmp_path / "run"
    out.mkdir()
    fake_checkpoint(out / "checkpoint.pt", kind)
    before = snapshot(out)
    assert main(["--resume", "--out", str(out)]) == 2
    assert message in error_line(capsys)
    after = snapshot(out)
    assert after.pop(".lock") == b"" and after == before  # the lock file, released, is all that was added


@pytest.mark.parametrize("resume", [False, True])
def test_an_out_that_is_a_file_is_refused(small_world, tmp_path, capsys, resume):
    out = tmp_path / "taken"
    out.write_text("a file of mine")
    args = ["--resume", "--out", str(out)] if resume else quick_args(small_world, out)
    assert main(args) == 2
    assert f"error: {out}: exists and is not a folder; choose another --out" in error_line(capsys)
    assert out.read_text() == "a file of mine" and sorted(os.listdir(tmp_path)) == ["taken"]


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root ignores file permissions")
def test_a_read_only_out_is_refused(small_world, tmp_path, capsys):
    out = tmp_path / "ro"
    out.mkdir()
    out.chmod(0o555)
    try:
        assert main(quick_args(small_world, out)) == 2
        assert f"error: {out}: cannot write into this folder (Permission denied)" in error_line(capsys)
        assert os.listdir(out) == []
    finally:
        out.chmod(0o755)


def test_an_unwritable_out_is_one_line_also_as_root(small_world, tmp_path, capsys, monkeypatch):
    """What the kernel says for a read-only folder to a user (EACCES), simulated where the tests run as root."""
    import neurofuzzy.learn.run_folder as run_folder

    real_open = os.open

    def refuse(path, *args, **kw):
        if str(path).startswith(str(tmp_path / "ro")):
            raise PermissionError(13, "Permission denied", str(path))
        return real_open(path, *args, **kw)

    monkeypatch.setattr(run_folder.os, "open", refuse)
    out = tmp_path / "ro"
    out.mkdir()
    assert main(quick_args(small_world, out)) == 2
    assert f"error: {out}: cannot write into this folder (Permission denied); choose another --out" in (
        error_line(capsys)
    )
    assert os.listdir(out) == []


# --- 5. TensorBoard after a resume -----------------------------------------------------------------------------


def test_train_py_draws_the_start_and_the_kept_controller_and_logs_every_epoch_and_round(small_world, tmp_path, capsys):
    """What docs/inspection.md says a train.py run shows: images of the start (step 0) and of the kept controller
    (the last epoch) only; every epoch's scalars and histograms; the round's scalars and marker, no round image."""
    out = tmp_path / "run"
    assert main([*quick_args(small_world, out, "--epochs", "2", "--no-safety-tuning"), "--tensorboard"]) == 0
    capsys.readouterr()
    guidance = {k: 0 for k in ("scalars", "histograms", "images", "tensors")}
    acc = EventAccumulator(str(out / "tensorboard"), size_guidance=guidance)
    acc.Reload()
    epochs = [e.step for e in acc.Scalars("loss/train")]
    last = epochs[-1]
    assert epochs == list(range(1, last + 1)) and last >= 1
    assert acc.Scalars("round/epoch")[-1].value == last
    figures = ("memberships", "singletons", "control_surface", "trajectories")
    assert sorted(acc.Tags()["images"]) == sorted([f"figures/{f}" for f in figures] + [f"kept/{f}" for f in figures])
    for name in figures:
        start, kept = acc.Images(f"figures/{name}"), acc.Images(f"kept/{name}")
        assert [e.step for e in start] == [0] and [e.step for e in kept] == [last], name
        assert kept[0].encoded_image_string[:8] == b"\x89PNG\r\n\x1a\n" and kept[0].width > 100
    assert kept[0].encoded_image_string != start[0].encoded_image_string  # the trained controller drives otherwise
    for tag in ("loss/train", "loss/val", "rmse_deg/val", "grad_norm/centres", "lr/centres"):
        assert [e.step for e in acc.Scalars(tag)] == epochs, tag
    for name in ("centres", "widths", "singletons"):
        assert [e.step for e in acc.Histograms(f"params/{name}")] == epochs, name
    for tag in ("round/closed_loop/success_rate", "round/closed_loop/spl", "round/epoch"):
        assert [e.step for e in acc.Scalars(tag)] == [0], tag
    assert [e.step for e in acc.Tensors("round/marker/text_summary")] == [0]
    assert "kept/rules/text_summary" in acc.Tags()["tensors"] and len(acc.Scalars("final/after/spl")) == 1


def test_a_resumed_run_continues_the_event_stream_with_each_step_once(small_world, tmp_path):
    out = tmp_path / "run"
    cfg = dataclasses.replace(small_config(small_world, out), aggregation=dataclasses.replace(
        small_config(small_world, out).aggregation, rounds=0))  # fmt: skip
    log_dir = out / "tensorboard"

    run = TrainingRun.from_config(cfg)
    assert run.resumed_step is None
    run.add_callback(TensorBoardCallback(log_dir, figure_every=0, purge_step=run.resumed_step))
    run.add_callback(InterruptAt(2))  # after the board logged epoch 2, before its checkpoint: epoch 2 is replayed
    with pytest.raises(KeyboardInterrupt):
        run.run()
    run.callbacks[0].close()
    time.sleep(1.1)  # event file names carry the second they were made

    resumed = TrainingRun.resume(out)
    assert resumed.resumed_step == 2
    resumed.add_callback(TensorBoardCallback(log_dir, figure_every=0, purge_step=resumed.resumed_step))
    resumed.run()

    assert len(list(log_dir.glob("events.out.tfevents.*"))) == 2  # one folder, one stream, two files
    acc = EventAccumulator(str(log_dir), size_guidance={"scalars": 0})
    acc.Reload()
    for tag in ("loss/train", "rmse_deg/val", "grad_norm/centres"):
        assert [e.step for e in acc.Scalars(tag)] == [1, 2, 3], tag
    assert len(acc.Scalars("final/after/spl")) == 1
    resumed.callbacks[0].close()  # closed by on_train_end already: closing again does nothing


def test_train_py_gives_a_resumed_run_its_purge_step(small_world, tmp_path, capsys, monkeypatch):
    made = []

    class Board(TrainingCallback):  # records how train.py makes the board; writes nothing
        def __init__(self, log_dir, **kw):
            made.append(kw)

        def add_scalar(self, *args):
            pass

        def close(self):
            made[-1]["closed"] = True

    monkeypatch.setattr("neurofuzzy.views.tensorboard.TensorBoardCallback", Board)
    out = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        TrainingRun.from_config(small_config(small_world, out), [InterruptAt(2)]).run()
    assert main(["--resume", "--out", str(out), "--threads", "1", "--tensorboard"]) == 0
    capsys.readouterr()
    assert made[0]["purge_step"] == 2 and made[0]["scenarios"] is not None and made[0]["closed"]
    assert main([*quick_args(small_world, tmp_path / "new"), "--tensorboard"]) == 0
    assert made[1]["purge_step"] is None


def test_without_the_purge_the_replayed_epoch_would_appear_twice(tmp_path):
    """The check above can fail: two event files in one folder without the restart event keep both copies."""
    for purge in (None, None):
        board = TensorBoardCallback(tmp_path, figure_every=0, purge_step=purge)
        board.add_scalar("loss/train", 1.0, 2)
        board.close()
        time.sleep(1.1)
    acc = EventAccumulator(str(tmp_path), size_guidance={"scalars": 0})
    acc.Reload()
    assert [e.step for e in acc.Scalars("loss/train")] == [2, 2]


def test_a_run_holds_its_folders_lock_until_closed(small_world, tmp_path):
    out = tmp_path / "run"
    first = TrainingRun.from_config(small_config(small_world, out))
    assert first.lock.held
    with pytest.raises(ValueError, match="another run .* is using this folder"):
        RunFolderLock(out).acquire()
    first.close()
    assert not first.lock and RunFolderLock(out).acquire().held


def test_a_folder_left_by_a_run_stopped_before_its_first_checkpoint_is_taken_over(small_world, tmp_path, capsys):
    """Ctrl-C in a run's first seconds leaves config.json, train.log and TensorBoard events but no checkpoint:
    nothing to resume and no result to lose, so the same command typed again runs (its log continued, its events
    superseded), where a folder with results is refused (above)."""
    out = tmp_path / "run"
    out.mkdir()
    (out / "config.json").write_text("{}")
    (out / "train.log").write_text("12:00:00 the stopped run's line\n")
    stale = TensorBoardCallback(out / "tensorboard", figure_every=0)
    stale.add_scalar("loss/train", 123.0, 1)
    stale.close()
    time.sleep(1.1)  # event file names carry the second they were made
    assert main([*quick_args(small_world, out), "--tensorboard"]) == 0
    capsys.readouterr()
    log = (out / "train.log").read_text()
    assert log.startswith("12:00:00 the stopped run's line\n")
    taken = f"taking over {out}: a run stopped before its first checkpoint left config.json, train.log, tensorboard"
    assert taken in log
    assert (out / "controller.json").is_file() and json.loads((out / "config.json").read_text())["out"] == str(out)
    acc = EventAccumulator(str(out / "tensorboard"), size_guidance={"scalars": 0})
    acc.Reload()
    assert [e.step for e in acc.Scalars("loss/train")] == [1]  # the stopped run's step 1 is superseded
    assert acc.Scalars("loss/train")[0].value != 123.0
