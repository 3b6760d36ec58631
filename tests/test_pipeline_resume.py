"""The training run's second round of guards: outputs that would replace its inputs, a full disk, a checkpoint
holding a setting no longer valid, and TensorBoard entries of rounds and generations logged once across a kill.

``neurofuzzy.train.main`` runs in-process on the six-drive world (conftest.small_world) (runs of a few seconds)."""

import dataclasses
import errno
import math
import os
import shutil
import time

import pytest
import torch
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from neurofuzzy import atomic
from neurofuzzy.learn.pipeline import TrainingRun
from neurofuzzy.learn.tuning_phase import TuningPhase
from neurofuzzy.train import main
from neurofuzzy.views.tensorboard import TensorBoardCallback
from tests.support import InterruptAt, error_line, quick_args, small_config, snapshot, strict_json

# --- outputs that are inputs ----------------------------------------------------------------------------------


def test_a_run_into_its_own_data_folder_is_refused(small_world, tmp_path, capsys):
    data = tmp_path / "demos"
    shutil.copytree(small_world / "demos", data)
    before = snapshot(data)
    assert main(quick_args(small_world, data, data=data)) == 2
    assert f"error: --data {data} is the run folder {data}: the run's outputs (rules.csv) would join its inputs" in (
        error_line(capsys)
    )
    assert snapshot(data) == before


@pytest.mark.parametrize("through_a_link", [False, True])
def test_an_input_file_the_run_would_write_is_refused(small_world, tmp_path, capsys, through_a_link):
    out = tmp_path / "run"
    out.mkdir()
    shutil.copy(small_world / "val.csv", out / "rules.csv")  # a scenario suite where the run writes its rule table
    given = out / "rules.csv"
    if through_a_link:
        os.symlink(out / "rules.csv", tmp_path / "val.csv")
        given = tmp_path / "val.csv"
    before = snapshot(out)
    assert main([*quick_args(small_world, out), "--validation-scenarios", str(given)]) == 2
    line = error_line(capsys)
    assert f"error: --validation-scenarios {given} is {out / 'rules.csv'}, which the run writes; it would be " \
           "overwritten" in line  # fmt: skip
    assert snapshot(out) == before


# --- a full disk ----------------------------------------------------------------------------------------------


def test_a_full_disk_mid_run_is_one_line_and_the_last_checkpoint_resumes(small_world, tmp_path, capsys, monkeypatch):
    out = tmp_path / "run"
    real, writes = atomic._fsync, []

    def fill_up(path, directory=False):
        if not directory and os.path.basename(path).startswith(".checkpoint.pt."):
            writes.append(path)
            if len(writes) == 2:  # the start's checkpoint is written, the first epoch's finds the disk full
                raise OSError(errno.ENOSPC, "No space left on device")
        real(path, directory)

    monkeypatch.setattr(atomic, "_fsync", fill_up)
    assert main(quick_args(small_world, out)) == 2
    line = error_line(capsys)
    assert f"error: {out / 'checkpoint.pt'}: No space left on device; nothing was written; the last checkpoint in " \
           f"{out} is kept" in line and ".tmp" not in line  # fmt: skip
    assert not [p for p in out.iterdir() if ".tmp" in p.name]
    assert torch.load(out / "checkpoint.pt", weights_only=True)["trainer"]["trainer"]["global_epoch"] == 0
    monkeypatch.undo()
    assert main(["--resume", "--out", str(out), "--threads", "1"]) == 0
    assert (out / "controller.json").is_file()


# --- a checkpoint whose saved setting is no longer valid ------------------------------------------------------


def test_a_checkpoint_saved_with_lr_inf_resumes_with_a_new_lr(small_world, tmp_path, capsys):
    out = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        TrainingRun.from_config(small_config(small_world, out), [InterruptAt(2)]).run()
    doc = torch.load(out / "checkpoint.pt", weights_only=True)
    doc["run_config"]["train"]["lr"] = math.inf  # what a version that accepted --lr inf saved
    torch.save(doc, out / "checkpoint.pt")
    before = snapshot(out)

    assert main(["--resume", "--out", str(out), "--threads", "1"]) == 2
    line = error_line(capsys)
    assert "its saved settings are not valid (checkpoint run_config.train.lr: must be a finite number, got inf); " \
           "it cannot be resumed as it is: give --lr again with a valid value" in line  # fmt: skip
    assert snapshot(out) == {**before, ".lock": b""}

    assert main(["--resume", "--out", str(out), "--threads", "1", "--lr", "0.05"]) == 0
    capsys.readouterr()
    assert strict_json(out / "config.json")["train"]["lr"] == 0.05
    changes = strict_json(out / "metrics.json")["changed_on_resume"]
    assert any(c.startswith("--lr 0.05 (the saved inf is no longer valid: must be a finite number") for c in changes)
    assert math.isfinite(strict_json(out / "metrics.json")["after"]["closed_loop"]["spl"])


# --- TensorBoard: a round or a generation logged once across a kill --------------------------------------------


class InterruptAfterRoundLogged:
    """After the board logged round 0 (it comes first among the callbacks), the run is killed."""

    def on_round_end(self, round_index, layer, scalars):
        if round_index == 0:
            raise KeyboardInterrupt


def test_a_round_logged_before_a_kill_appears_once_after_the_resume(small_world, tmp_path):
    out = tmp_path / "run"
    log_dir = out / "tensorboard"
    run = TrainingRun.from_config(small_config(small_world, out))
    run.add_callback(TensorBoardCallback(log_dir, figure_every=0))
    run.add_callback(InterruptAfterRoundLogged())
    with pytest.raises(KeyboardInterrupt):
        run.run()
    run.callbacks[0].close()
    assert torch.load(out / "checkpoint.pt", weights_only=True)["run"]["phase"] == "aggregate"  # saved, then logged
    time.sleep(1.1)  # event file names carry the second they were made

    resumed = TrainingRun.resume(out)
    resumed.add_callback(TensorBoardCallback(log_dir, figure_every=0, purge_step=resumed.resumed_step))
    resumed.run()
    acc = EventAccumulator(str(log_dir), size_guidance={"scalars": 0})
    acc.Reload()
    for tag in ("round/closed_loop/success_rate", "round/epoch"):
        assert [e.step for e in acc.Scalars(tag)] == [0, 1], tag
    assert [e.step for e in acc.Scalars("loss/train")] == list(range(1, 7))  # 3 epochs x 2 rounds, each once


def test_a_generation_is_checkpointed_before_its_callbacks_see_it(monkeypatch):
    """The tuning phase hands each generation to its saver first: a kill while TensorBoard logs it leaves its
    checkpoint, so the resumed tuner never logs it again."""
    seen = []

    class FakeTuner:
        def __init__(self, *args):
            self.state = dataclasses.make_dataclass("S", [("generation", int, 0)])()
            self.callbacks = []

        def state_dict(self):
            return {"generation": 1}

        def run(self):
            for cb in self.callbacks:
                cb.on_generation(1, {"cost/best": 1.0})
            raise KeyboardInterrupt

    class Board:
        def on_generation(self, generation, scalars):
            seen.append(("logged", generation))

    monkeypatch.setattr("neurofuzzy.learn.tuning_phase.CMAESTuner", FakeTuner)
    phase = TuningPhase.__new__(TuningPhase)
    phase.param = phase.scenarios = phase.validation = phase.robot = None
    phase.settings = type("S", (), {"cost": lambda self: None})()
    phase.config = type("C", (), {"generations": 3})()
    phase.callbacks = [Board()]
    with pytest.raises(KeyboardInterrupt):
        phase.run(None, lambda state: seen.append(("saved", state["generation"])))
    assert seen == [("saved", 1), ("logged", 1)]
