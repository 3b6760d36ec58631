"""One run per folder: an exclusive lock, and the clean-up of temporaries left by a killed run.

A run directory (``train.py --out DIR``) belongs to one process at a time. :class:`RunFolderLock` takes an
exclusive, non-blocking ``flock`` on ``DIR/.lock``; the kernel releases it when the process ends however it
ends (``kill -9`` included), so a stale lock never blocks a later ``--resume``. While it holds the lock a run
may safely remove the hidden temporaries that :func:`neurofuzzy.atomic.atomic_path` leaves behind when a
process is killed in the middle of a write (no other process can be writing them).
"""

from __future__ import annotations

import fcntl
import os
import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from types import TracebackType

from neurofuzzy.safe_paths import same_file

LOCK_NAME = ".lock"

#: Temporaries of :func:`neurofuzzy.atomic.atomic_path`: ``.<name>.<random>.tmp<suffix>``.
_TEMPORARY = re.compile(r"^\..+\.[A-Za-z0-9_]+\.tmp(\.[^.]*)?$")


#: What a finished or running ``train.py`` writes into its folder; a new run refuses a folder holding any of them.
RUN_OUTPUTS = (
    "checkpoint.pt", "controller.json", "metrics.json", "config.json", "rules.md", "rules.csv", "controller.fis",
    "controller.fll", "train.log", "tensorboard",
)  # fmt: skip

#: What a run writes before its first checkpoint. A folder holding nothing else was left by a run stopped in its
#: first seconds: it has no result to lose and nothing to resume, so a new run takes it over (continuing its
#: train.log and superseding its TensorBoard events) rather than refusing the same command typed again.
RUN_START_FILES = ("config.json", "train.log", "tensorboard")


class RunFolderError(ValueError):
    """A run folder that cannot be used: not a folder, not writable, or holding another run's outputs."""


class RunFolderBusyError(RunFolderError):
    """Another process holds the run folder; the message names the folder and, when known, that process."""


def _busy(folder: Path, fd: int) -> RunFolderBusyError:
    holder = os.pread(fd, 64, 0).decode("ascii", "replace").strip()
    who = f" (pid {holder})" if holder.isdigit() else ""
    return RunFolderBusyError(f"{folder}: another run{who} is using this folder; wait for it or choose --out")


def check_folder_path(folder: str | os.PathLike) -> None:
    """Refuse a path that exists and is not a folder (:class:`RunFolderError`)."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise RunFolderError(f"{folder}: exists and is not a folder; choose another --out")


def refuse_busy(folder: str | os.PathLike) -> None:
    """Raise :class:`RunFolderBusyError` if another process holds ``folder``'s lock now; creates nothing."""
    path = Path(folder) / LOCK_NAME
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return  # no lock file (or none readable): nobody holds it, or acquire() will say why
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        raise _busy(Path(folder), fd) from None
    finally:
        os.close(fd)  # closing drops the probe's shared lock


def refuse_other_outputs(folder: str | os.PathLike) -> list[str]:
    """Refuse to start a new run in a folder that holds a run's outputs: a checkpoint (``FileExistsError``:
    resume it), or results without one (:class:`RunFolderError`). Returns the :data:`RUN_START_FILES` found
    when there is nothing more (the new run takes them over)."""
    folder = Path(folder)
    if (folder / "checkpoint.pt").exists():
        raise FileExistsError(f"{folder} already holds a run; pass --resume to continue it or choose --out")
    found = [name for name in RUN_OUTPUTS if (folder / name).exists()]
    if any(name not in RUN_START_FILES for name in found):
        raise RunFolderError(
            f"{folder} holds another run's outputs ({', '.join(found)}) but no checkpoint to resume; choose another "
            "--out (or remove them)"
        )
    return found


def refuse_inputs_among_outputs(folder: str | os.PathLike, inputs: Mapping[str, Iterable[Path]]) -> None:
    """Refuse a run whose outputs would overwrite or join its inputs (:class:`RunFolderError`, naming the option):
    an input file that is one of the :data:`RUN_OUTPUTS` of ``folder``, or an input folder that is ``folder``
    itself (its rules.csv would be read as a drive at the next start). Compared through links; ``inputs`` maps
    an option (``--data``) to the paths it names."""
    folder = Path(folder)
    for flag, paths in inputs.items():
        for path in paths:
            if same_file(path, folder):
                raise RunFolderError(f"{flag} {path} is the run folder {folder}: the run's outputs (rules.csv) would "
                                     "join its inputs; choose another --out")  # fmt: skip
            if (name := next((n for n in RUN_OUTPUTS if same_file(folder / n, path)), None)) is not None:
                raise RunFolderError(f"{flag} {path} is {folder / name}, which the run writes; it would be "
                                     "overwritten: choose another --out")  # fmt: skip


class RunFolderLock:
    """Exclusive lock on a run folder for the life of a run (a context manager; creates the folder).

    Raises :class:`RunFolderBusyError` at once if another process holds it (never waits).
    """

    def __init__(self, folder: str | os.PathLike) -> None:
        self.folder = Path(folder)
        self.path = self.folder / LOCK_NAME
        self._fd: int | None = None
        self.created_folder = False

    def acquire(self) -> RunFolderLock:
        """Take the lock (creating the folder and ``.lock``).

        Raises:
            RunFolderBusyError: another process holds it.
            RunFolderError: the path is not a folder, or the folder cannot be written.
        """
        check_folder_path(self.folder)
        created = not self.folder.exists()
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as e:
            raise RunFolderError(f"{self.folder}: cannot write into this folder ({e.strerror}); choose another "
                                 "--out") from None  # fmt: skip
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            error = _busy(self.folder, fd)
            os.close(fd)
            raise error from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode("ascii"), 0)
        self._fd, self.created_folder = fd, created
        return self

    def release(self, remove_if_unused: bool = False) -> None:
        """Drop the lock. ``remove_if_unused``: also remove ``.lock`` and the folder when :meth:`acquire` created
        the folder and nothing else was written into it (a run that stopped before writing anything)."""
        if self._fd is None:
            return
        os.ftruncate(self._fd, 0)
        if remove_if_unused and self.created_folder and [p.name for p in self.folder.iterdir()] == [LOCK_NAME]:
            self.path.unlink(missing_ok=True)  # still locked: a process that opened it now is refused, then
            self.folder.rmdir()  # one that opens it later creates a fresh folder
        fcntl.flock(self._fd, fcntl.LOCK_UN)
        os.close(self._fd)
        self._fd = None

    @property
    def held(self) -> bool:
        return self._fd is not None

    def __del__(self) -> None:
        if getattr(self, "_fd", None) is not None:
            os.close(self._fd)  # the kernel drops the lock with the last descriptor

    def __enter__(self) -> RunFolderLock:
        return self.acquire()

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        self.release()


def remove_stale_temporaries(folder: str | os.PathLike) -> list[Path]:
    """Delete the temporaries a killed writer left in ``folder`` (not recursive); returns what was removed.

    Call only while holding the folder's :class:`RunFolderLock`.
    """
    removed = []
    folder = Path(folder)
    if not folder.is_dir():
        return removed
    for path in sorted(folder.iterdir()):
        if path.is_file() and _TEMPORARY.match(path.name):
            path.unlink(missing_ok=True)
            removed.append(path)
    return removed
