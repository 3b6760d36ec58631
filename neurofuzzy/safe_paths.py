"""Paths built from names found in files (scenario ids, drive names): confined to the folder they are meant for.

A name read from a file must never choose where we write: ``../../x`` or ``/etc/x`` as a scenario id would
otherwise put a plot or a drive outside ``--out``. :func:`safe_file_name` turns any such name into one plain
file name (sanitised, never refused: a recording session should not fail over an odd id), and
:func:`confined_path` joins it to its folder and checks the result lies inside.

:func:`output_file_problem` and :func:`output_folder_problem` check an output path a user gave *before* the
work that fills it (an evaluation, a recording), so that a folder given as ``--json`` or a read-only
``--plots`` is one line at the start, not a traceback after the results were computed. They create nothing.
Both follow the policy of :func:`neurofuzzy.atomic.atomic_path` (docs/reliability.md): an output file may be a
regular file (replaced), a symbolic link to one (the file it points to is replaced, the link kept) or absent; a
folder, a FIFO, a socket or a device is refused (:func:`replace_problem`). :func:`input_among` finds an output
that is one of the command's inputs (through links), which no command may overwrite.
"""

from __future__ import annotations

import os
import re
import stat
from collections.abc import Iterable
from pathlib import Path

#: Characters kept in a file name made from a name in a file; every other run of characters becomes ``_``.
_UNSAFE = re.compile(r"[^A-Za-z0-9._+-]+")
_MAX_STEM = 100

_KINDS = (
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISSOCK, "a socket"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
)


def special_kind(mode: int) -> str:
    """What a file of ``os.stat`` mode ``mode`` is, other than a regular file or a folder: "a FIFO (named
    pipe)", "a socket", "a character device", "a block device" or "something else"."""
    return next((kind for test, kind in _KINDS if test(mode)), "something else")


def not_regular_problem(mode: int) -> str | None:
    """``None`` for a regular file's ``os.stat`` mode, else why it is not one, as a predicate ("is a folder, not a
    file", "is a FIFO (named pipe), not a regular file", ...)."""
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "is a folder, not a file"
    return f"is {special_kind(mode)}, not a regular file"


def replace_problem(path: str | os.PathLike) -> str | None:
    """Why whatever is at ``path`` (followed through symbolic links) must not be replaced by a regular file, as a
    predicate ("is a folder, not a file", "is a FIFO (named pipe), not a regular file"), or ``None``: nothing is
    there (a dangling link included) or a regular file is. Writing over a device or a FIFO by renaming a
    temporary file would turn it into a regular file (as root, ``/dev/full`` would become one)."""
    try:
        mode = os.stat(path).st_mode
    except (FileNotFoundError, NotADirectoryError):  # nothing there (a file in the way is the folder's problem)
        return None
    except OSError as error:
        return f"cannot be examined ({error.strerror or error})"
    return not_regular_problem(mode)


def same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """Whether ``a`` and ``b`` both exist and are one file (through symbolic and hard links)."""
    try:
        return os.path.samefile(a, b)
    except (OSError, ValueError):
        return False


def input_among(output: str | os.PathLike, inputs: Iterable[str | os.PathLike]) -> str | os.PathLike | None:
    """The first of ``inputs`` that ``output`` would overwrite (the same file, through links), or ``None``."""
    return next((given for given in inputs if same_file(output, given)), None)


def safe_file_name(name: object, fallback: str = "unnamed") -> str:
    """One path component made from ``name``: no separator, no ``..``, no leading dot, at most 100 characters.

    ``"../../x"`` -> ``"x"``, ``"a/b c"`` -> ``"a_b_c"``, ``""`` or ``".."`` -> ``fallback``.
    """
    text = _UNSAFE.sub("_", str(name)).strip("._-")
    text = re.sub(r"\.{2,}", ".", text)[:_MAX_STEM].strip("._-")
    return text or fallback


def confined_path(folder: str | os.PathLike, name: object, suffix: str = "") -> Path:
    """``folder / (safe_file_name(name) + suffix)``, checked to lie inside ``folder`` (raises ``ValueError``)."""
    folder = Path(folder)
    path = folder / (safe_file_name(name) + suffix)
    root = folder.resolve()
    if path.resolve().parent != root:
        raise ValueError(f"{path}: a name from a file would write outside {folder}")
    return path


def unique_file_names(names: Iterable[object], fallback: str = "unnamed") -> list[str]:
    """:func:`safe_file_name` of each name, with ``-2``, ``-3`` ... appended to repeats (case-insensitively,
    for file systems that fold case), so that two scenarios with the same id never overwrite each other."""
    used: set[str] = set()
    out = []
    for name in names:
        base = candidate = safe_file_name(name, fallback)
        k = 2
        while candidate.lower() in used:
            candidate, k = f"{base}-{k}", k + 1
        used.add(candidate.lower())
        out.append(candidate)
    return out


def _nearest_existing(path: Path) -> Path:
    """``path`` or its closest ancestor that exists (``.`` for a relative path whose first part is missing)."""
    for candidate in (path, *path.parents):
        if os.path.lexists(candidate):
            return candidate
    return Path(".")


def output_folder_problem(folder: str | os.PathLike) -> str | None:
    """Why files cannot be written into ``folder`` (created if missing), or ``None``: an existing non-folder
    on the way, or a folder we may not write to."""
    folder = Path(folder)
    base = _nearest_existing(folder)
    if not base.is_dir():
        return f"{base} is not a folder" if base == folder else f"{base} (on the way to {folder}) is not a folder"
    if not os.access(base, os.W_OK | os.X_OK):
        return f"{base} is not writable"
    return None


def output_file_problem(path: str | os.PathLike) -> str | None:
    """Why ``path`` cannot be written (atomically, beside the file it names), or ``None``: it is a folder, a FIFO,
    a socket or a device (:func:`replace_problem`), or the folder of the file cannot be made or written to. A
    symbolic link is followed: the file it points to is what is written."""
    if os.fspath(path).endswith(("/", os.sep)):
        return f"{os.fspath(path)} names a folder, not a file"
    path = Path(path)
    if (why := replace_problem(path)) is not None:
        return f"{path} {why}"
    target = Path(os.path.realpath(path)) if path.is_symlink() else path
    return output_folder_problem(target.parent)
