"""``python -m neurofuzzy.export CONTROLLER --to DIR``: write rules.md, rules.csv, controller.fis, controller.fll.

``--onnx FILE`` (with or without ``--to``) also writes the controller as an ONNX model (float32, dynamic batch,
:func:`neurofuzzy.export.onnx.to_onnx`), which a robot evaluates with any ONNX runtime and no Python.

CONTROLLER is a controller file (JSON, as written by ``save_controller`` or ``train.py``, the robot's or a
generic layer's) or a ``.fis`` file (ours, Octave's or MATLAB's: gaussmf or gbellmf, constant or linear, one or
several outputs). A Table-1 controller gets all four files; any other layer controller.fis and controller.fll (the
rule tables need Table 1's layout: a note says so). A file that cannot be read, or a degenerate controller, is
refused in one line (exit 2) and nothing is written.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

from neurofuzzy.export import SKIPPED, export_all, is_table_controller
from neurofuzzy.export.fis import FisFormatError, read_fis
from neurofuzzy.extras import MissingExtraError
from neurofuzzy.fuzzy.controller_file import ControllerFileError, load_controller
from neurofuzzy.shipped import resolve_path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m neurofuzzy.export", description=__doc__.splitlines()[0])
    parser.add_argument("controller", type=resolve_path, help="controller file (.json) or .fis (shipped:NAME: a "
                        "shipped file, e.g. shipped:paper_controller.json)")  # fmt: skip
    parser.add_argument("--to", type=Path, metavar="DIR", help="output folder (created)")
    parser.add_argument("--onnx", type=Path, metavar="FILE", help="also write the controller as an ONNX model")
    parser.add_argument("--name", default="neurofuzzy", help="system name inside .fis/.fll (default: %(default)s)")
    parser.add_argument(
        "--variant", choices=("auto", "shared", "per-rule"), default="auto",
        help="term layout of .fis/.fll: shared terms where they still hold (auto), or force one (default: auto)",
    )
    args = parser.parse_args(argv)
    if args.to is None and args.onnx is None:
        parser.error("give --to DIR, --onnx FILE or both")
    try:
        if args.controller.suffix.lower() == ".fis":
            layer = read_fis(args.controller, dtype=torch.float64)
        else:
            layer = load_controller(args.controller)  # the file's own dtype: shared terms are detected in it
        if args.onnx is not None:
            from neurofuzzy.export.onnx import check_exportable, to_onnx  # the ONNX exporter only when asked

            check_exportable(layer, args.onnx)  # refused before --to writes anything
        written = export_all(layer, args.to, name=args.name, variant=args.variant) if args.to is not None else {}
        if args.to is not None and not is_table_controller(layer):
            print(f"note: {SKIPPED}", file=sys.stderr)
        if args.onnx is not None:
            written["onnx"] = to_onnx(layer, args.onnx)
    except MissingExtraError as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return 2
    except (ControllerFileError, FisFormatError) as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)  # these name the file and the entry already
        return 2
    except ValueError as exc:
        print(f"{parser.prog}: error: {args.controller}: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # an output that cannot be written: --to a file, a read-only folder, a full disk
        blocked = isinstance(exc, FileExistsError | NotADirectoryError)
        why = "a file is in the way of the output folder" if blocked else exc.strerror or str(exc)
        print(f"{parser.prog}: error: {exc.filename or args.to}: {why}", file=sys.stderr)
        return 2
    for path in written.values():
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
