"""Paths built from names found in files (scenario ids, drive names): confined to the folder they are meant for.

A name read from a file must never choose where we write: ``../../x`` or ``/etc/x`` as a scenario id would
otherwise put a plot or a drive outside ``--out``. :func:`safe_file_name` turns any such name into one plain
file name (sanitised, never refused: a recording session should not fail over an odd id), and
:func:`confined_path` joins it to its folder and checks the result lies inside.

:func:`output_file_problem` and :func:`output_folder_problem` check an output path a user gave *before* the
work that fills it (an evaluation, a recording), so that a folder given as ``--json`` or a read-only
``--plots`` is one line at the start, not a traceback after the results were computed. They create nothing.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterable
from pathlib import Path

#: Characters kept in a file name made from a name in a file; every other run of characters becomes ``_``.
_UNSAFE = re.compile(r"[^A-Za-z0-9._+-]+")
_MAX_STEM = 100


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
    """Why ``path`` cannot be written (atomically, beside itself), or ``None``: it is a folder, or its folder
    cannot be made or written to."""
    if os.fspath(path).endswith(("/", os.sep)):
        return f"{os.fspath(path)} names a folder, not a file"
    path = Path(path)
    if path.is_dir():
        return f"{path} is a folder, not a file"
    return output_folder_problem(path.parent)
