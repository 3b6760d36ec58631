"""Checks shared by the CSV readers of the world (drive files, scenario files) before and after parsing.

- :func:`not_a_regular_file` says why a path cannot be read as a file, from ``os.stat`` alone: opening a FIFO
  named ``x.csv`` would wait forever for a writer, so it is refused before anything is opened.
- :func:`delimiter_problem` recognises a header that was read as one field because the file is separated by
  semicolons or tabs (a spreadsheet in a European locale), instead of reporting every column as missing.
- :func:`plain` writes a number in messages as ``0.9``, never ``np.float64(0.9)``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence

from neurofuzzy.safe_paths import not_regular_problem

#: Positions, radii and speeds beyond this magnitude (units, units/s) are not a workspace but a broken file:
#: the fuzzy layer clips its inputs at 1e6, and squares of larger values lose every digit of a 30-unit sensor.
MAGNITUDE_LIMIT = 1.0e6
MAGNITUDE_TEXT = "1e6"


def not_a_regular_file(path: str | os.PathLike) -> str | None:
    """``None`` for a regular file (or a link to one); else why not, as a predicate: "does not exist",
    "is a folder, not a file", "is a FIFO (named pipe), not a regular file", ..."""
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        return "does not exist"
    except OSError as error:
        return f"cannot be read ({error.strerror or error})"
    return not_regular_problem(mode)


def delimiter_problem(header: Sequence[str]) -> str | None:
    """A one-line explanation when ``header`` is one field holding ``;`` or tabs, else ``None``."""
    if len(header) != 1:
        return None
    field = str(header[0])
    for sep, name in ((";", "semicolons"), ("\t", "tabs")):
        if sep in field:
            shown = field if len(field) <= 60 else field[:57] + "..."
            return f"the header was read as one field ({shown!r}): the file must be comma-separated, not {name}"
    return None


def plain(x: object) -> str:
    """A number as a short, exact, plain text: ``0.9``, ``1e+300``, ``inf`` (numpy and torch scalars alike)."""
    v = float(x)  # type: ignore[arg-type]
    return repr(int(v)) if v.is_integer() and abs(v) < 1e16 else repr(v) if math.isfinite(v) else str(v)
