"""The run-folder lock excludes a second process, is released by a kill -9, and stale temporaries go."""

import signal
import subprocess
import sys

import pytest

from neurofuzzy.atomic import atomic_path
from neurofuzzy.learn.run_folder import RunFolderBusyError, RunFolderLock, refuse_busy, remove_stale_temporaries

HOLD = (
    "import sys, time; from neurofuzzy.learn.run_folder import RunFolderLock; "
    "lock = RunFolderLock(sys.argv[1]).acquire(); print('held', flush=True); time.sleep(60)"
)


def _holder(folder):
    proc = subprocess.Popen([sys.executable, "-c", HOLD, str(folder)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "held"
    return proc


def test_second_process_is_refused_and_kill_releases(tmp_path):
    proc = _holder(tmp_path)
    try:
        with pytest.raises(RunFolderBusyError, match=rf"{tmp_path}.*pid {proc.pid}"):
            RunFolderLock(tmp_path).acquire()
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    with RunFolderLock(tmp_path):  # the kernel dropped the dead process's lock
        pass


def test_lock_is_reentrant_after_release(tmp_path):
    lock = RunFolderLock(tmp_path).acquire()
    lock.release()
    with RunFolderLock(tmp_path), pytest.raises(RunFolderBusyError):
        RunFolderLock(tmp_path).acquire()  # a second open file description in the same process is refused too


def test_stale_temporaries_are_removed_and_nothing_else(tmp_path):
    keep = [tmp_path / "checkpoint.pt", tmp_path / ".lock", tmp_path / "controller.json", tmp_path / ".notes.txt"]
    for p in keep:
        p.write_text("x")
    names = []
    for target in ("checkpoint.pt", "metrics.json", "rules"):
        with pytest.raises(KeyboardInterrupt), atomic_path(tmp_path / target) as tmp:
            names.append(tmp.name)
            raise KeyboardInterrupt
    for name in names:  # what a kill -9 during the write leaves behind
        (tmp_path / name).write_text("half written")
    removed = remove_stale_temporaries(tmp_path)
    assert sorted(p.name for p in removed) == sorted(names)
    assert all(p.exists() for p in keep)


def test_the_busy_probe_sees_a_holder_and_creates_nothing(tmp_path):
    refuse_busy(tmp_path / "missing")
    assert not (tmp_path / "missing").exists()
    proc = _holder(tmp_path)
    try:
        with pytest.raises(RunFolderBusyError, match=rf"pid {proc.pid}"):
            refuse_busy(tmp_path)
    finally:
        proc.kill()
        proc.wait()
    refuse_busy(tmp_path)  # the dead holder's lock is gone


def test_release_removes_only_a_folder_it_created_and_left_empty(tmp_path):
    lock = RunFolderLock(tmp_path / "new").acquire()
    lock.release(remove_if_unused=True)
    assert not (tmp_path / "new").exists()

    lock = RunFolderLock(tmp_path / "used").acquire()
    (tmp_path / "used" / "train.log").write_text("x")
    lock.release(remove_if_unused=True)
    assert sorted(p.name for p in (tmp_path / "used").iterdir()) == [".lock", "train.log"]

    lock = RunFolderLock(tmp_path).acquire()  # existed before: kept
    lock.release(remove_if_unused=True)
    assert tmp_path.is_dir()
