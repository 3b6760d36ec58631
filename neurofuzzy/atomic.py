"""Atomic file output: write to a temporary name beside the target, fsync it, then rename it over the target.

One policy for every writer (docs/reliability.md):

- the target may be absent, a regular file (replaced, keeping its permission bits) or a symbolic link to one (the
  file it points to is replaced; the link stays a link); a folder, a FIFO, a socket or a device is refused before
  anything is written (renaming over ``/dev/full`` would turn the device into a regular file);
- every failure (the temporary file cannot be made, the disk is full, the fsync or the rename fails) is one
  :class:`OutputError` naming the path the caller gave, never the temporary name, and leaves the target as it was
  and no temporary behind;
- the data reaches the disk (``fsync``) before the rename, so a crash leaves the old file or the new one, whole.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from neurofuzzy.safe_paths import replace_problem


class OutputError(OSError):
    """An output that could not be written; ``filename`` is the path the caller gave, ``strerror`` why (one line).

    An ``OSError``, so that every command's handler of write errors reports it; ``str()`` is ``"PATH: why"``."""

    def __str__(self) -> str:
        return f"{self.filename}: {self.strerror}"


def _target(path: Path) -> Path:
    """The file a write to ``path`` replaces: ``path`` itself, or the file its symbolic link(s) point to."""
    return Path(os.path.realpath(path)) if path.is_symlink() else path


def _fsync(path: str | os.PathLike, directory: bool = False) -> None:
    fd = os.open(path, os.O_RDONLY | (getattr(os, "O_DIRECTORY", 0) if directory else 0))
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside the file ``path`` names; on success its data is fsynced and it is renamed
    over that file, on error it is removed and the target left as it was.

    For writers that want a file name (``torch.save``, ``Figure.savefig``, ``DataFrame.to_csv``); the writer must
    have closed the file when the ``with`` block ends.

    Raises:
        OutputError: (an ``OSError``) the target is a folder, a FIFO, a socket or a device; its folder cannot be
            made; or making, writing, syncing or renaming the temporary file failed (a full disk: ENOSPC). The
            message names ``path``, never the temporary file.
    """
    user = Path(path)
    target = _target(user)
    via = f" (the link {user} points to {target})" if target != user else ""
    if (why := replace_problem(target)) is not None:
        raise OutputError(None, f"{why}{via}; nothing was written", str(user))
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp" + target.suffix)
    except OSError as e:
        raise OutputError(e.errno, f"cannot write into {target.parent}{via}: {e.strerror or e}", str(user)) from None
    os.close(fd)
    try:
        old_mode = os.stat(target).st_mode & 0o7777
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        old_mode = 0o666 & ~umask  # mkstemp makes 0600; give a new file the mode a plain open() would
    os.chmod(tmp, old_mode)
    try:
        yield Path(tmp)
        _fsync(tmp)
        os.replace(tmp, target)
    except BaseException as e:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(e, OSError) and not isinstance(e, OutputError):
            raise OutputError(e.errno, f"{e.strerror or e}{via}; nothing was written", str(user)) from None
        raise
    with contextlib.suppress(OSError):  # the rename is done; a folder that cannot be synced changes nothing
        _fsync(target.parent, directory=True)


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically (the policy of :func:`atomic_path`)."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
