"""The paper's controllers in IR-SIM, a 2-D robot simulator nobody here wrote (optional extra ``irsim``).

======================  =====================================================================================
module                  job
======================  =====================================================================================
``conventions``         every convention between IR-SIM and us, in one place (poses, signs, lag, limits)
``bridge``              drive an IR-SIM robot with a controller file, a ``.fis`` or the scripted expert
``metrics``             our metrics per world (success, path ratio, footprint clearance, effort), CSV
``worlds``              scenario suites as IR-SIM world YAML and back (discs)
``generate``            seeded IR-SIM worlds of each benchmark kind (open, rooms, corridors, moving)
``record``              an IR-SIM run as our drive file
``parity``              our simulator against IR-SIM on the same disc suite
``render``              a GIF or PNG of one drive (matplotlib, headless)
``__main__``            ``python -m neurofuzzy.irsim WORLD.yaml --controller C [--render out.gif]``
======================  =====================================================================================

IR-SIM is imported lazily (:func:`require_irsim`), never at ``import neurofuzzy`` time. See docs/irsim.md.
"""

from __future__ import annotations

import contextlib
import io
from types import ModuleType

#: The one line a user without the extra reads.
MISSING = "IR-SIM is not installed: pip install 'neurofuzzy[irsim]' (ir-sim 2.12.0)"


class IrsimMissingError(ImportError):
    """IR-SIM (the optional extra ``irsim``) is not installed."""


def require_irsim() -> ModuleType:
    """Import IR-SIM headless (matplotlib's Agg backend) and return the module.

    IR-SIM picks an interactive matplotlib backend when it is imported and prints each one that fails; on a
    headless machine that is noise, so its import is silenced and Agg is set afterwards.

    Raises:
        IrsimMissingError: IR-SIM is not installed (one line naming the extra).
    """
    import matplotlib

    try:
        with contextlib.redirect_stdout(io.StringIO()):
            import irsim
    except ImportError as e:
        raise IrsimMissingError(MISSING) from e
    matplotlib.use("Agg", force=True)
    matplotlib.rcParams["figure.max_open_warning"] = 0  # IR-SIM opens a figure per environment, drawn or not
    return irsim
