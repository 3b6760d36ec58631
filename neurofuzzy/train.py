"""Train the paper's fuzzy controller on expert drives, with closed-loop data aggregation.

    neurofuzzy-train                        # the shipped demos -> runs/<timestamp>/
    neurofuzzy-train --method manual --aggregate 0 --out runs/paper-rule
    neurofuzzy-train --resume --out runs/<name> [--epochs 30]

(``python train.py`` in the repository and ``python -m neurofuzzy.train`` are the same command.)
Writes into the run directory: checkpoint.pt, controller.json (the tuned controller, the format of
data/paper_controller.json), rules.md, rules.csv, controller.fis, controller.fll, metrics.json, config.json,
train.log and TensorBoard event files, and .lock (a run holds it while it uses the folder: a second run there
is refused). Every option below is a setting of neurofuzzy.learn.config.RunConfig.
Errors in the input, the options or the run folder, and a stop on a non-finite number, are one line; exit code 2.
A controller that still collides on a validation scenario is said on the last line (and in metrics.json,
validation.collisions); with --require-safe the exit code is then 3.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from neurofuzzy.learn.config import RunConfig
from neurofuzzy.learn.pipeline import OptionError, TrainingRun, TrainingStoppedError, refuse_unused, summary_table
from neurofuzzy.learn.safety_phase import UNSAFE_EXIT, unsafe_line
from neurofuzzy.settings import ConfigError, add_arguments, find_setting, given_settings, replace_settings
from neurofuzzy.views.progress import ProgressBar, progress_for

#: Errors that mean the input (files, options, run directory) is wrong: reported in one line, exit code 2.
#: ValueError covers every reader's and check's own error (drive, scenario and controller files, training data,
#: the run folder, the checkpoint); the two OSErrors are ours, raised with a message of their own.
BAD_INPUT = (ValueError, FileNotFoundError, FileExistsError)


def build_parser(prog: str | None = None) -> tuple[argparse.ArgumentParser, dict]:
    """The command line: one option per setting of :class:`RunConfig`, plus ``--resume``."""
    parser = argparse.ArgumentParser(
        prog=prog,
        usage="%(prog)s [options]",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--resume", action="store_true",
                        help="continue the run in --out from its checkpoint, with its saved settings; an option "
                        "given again that would change the result is refused (--epochs, --aggregate may "
                        "grow; after a stop on a non-finite number the train settings, e.g. --lr, may "
                        "change)")  # fmt: skip
    by_dest = add_arguments(parser, RunConfig)
    return parser, by_dest


def setup_logging(out: Path) -> list[logging.Handler]:
    """Log lines to stderr and ``out/train.log``; returns the handlers (:func:`close_logging` removes them)."""
    out.mkdir(parents=True, exist_ok=True)
    fmt = logging.Formatter("%(asctime)s %(message)s", "%H:%M:%S")
    root = logging.getLogger("neurofuzzy")
    root.setLevel(logging.INFO)
    handlers = [logging.StreamHandler(sys.stderr), logging.FileHandler(out / "train.log")]
    handlers[0].addFilter(lambda record: not getattr(record, "file_only", False))  # said once, by fail()
    for handler in handlers:
        handler.setFormatter(fmt)
        root.addHandler(handler)
    return handlers


def close_logging(handlers: Sequence[logging.Handler]) -> None:
    root = logging.getLogger("neurofuzzy")
    for handler in handlers:
        root.removeHandler(handler)
        handler.close()


def _option_message(error: ConfigError) -> str:
    """A settings error named by its command-line flag where there is one."""
    try:
        s = find_setting(RunConfig, owner=error.owner, name=error.name)
    except KeyError:
        return str(error)
    return f"{s.flag}: {error.problem}"


def _command(prog: str) -> str:
    return f"python {prog}" if prog.endswith(".py") else prog


def main(argv: Sequence[str] | None = None) -> int:
    parser, by_dest = build_parser()
    args = parser.parse_args(argv)
    given = given_settings(args, by_dest)
    prog = parser.prog

    def fail(message: str) -> int:
        print(f"{prog}: error: {message}", file=sys.stderr)
        return 2

    progress = progress_for(sys.stderr)
    try:
        cfg = replace_settings(RunConfig(), given)  # every value checked, also those given with --resume
        if args.resume:
            if "out" not in given:
                return fail("--resume needs --out <run directory>")
            run = TrainingRun.resume(given["out"], given, [progress])
        else:
            if not cfg.out:
                cfg = replace_settings(cfg, {"out": str(Path("runs") / time.strftime("%Y%m%d-%H%M%S"))})
            refuse_unused(cfg, given)
            run = TrainingRun.from_config(cfg, [progress])  # reads everything; writes nothing yet
    except ConfigError as e:
        return fail(_option_message(e))
    except OptionError as e:
        return fail(str(e))
    except BAD_INPUT as e:
        return fail(str(e))
    except OSError as e:  # e.g. a folder that cannot be read
        return fail(f"{e.filename}: {e.strerror}" if e.filename else str(e))
    out = run.out
    handlers = setup_logging(out)
    try:
        return _run(run, progress, prog, fail)
    finally:
        run.close()
        close_logging(handlers)


def _run(run: TrainingRun, progress: object, prog: str, fail: Callable[[str], int]) -> int:
    out = run.out
    board = None
    if run.cfg.tensorboard:
        from neurofuzzy.views.tensorboard import TensorBoardCallback
        from neurofuzzy.views.tuning_board import TuningTensorBoard

        scenarios = run.inputs.validation_scenarios.select(range(4))
        # Figures of the start and the kept controller only (figures were a quarter of the run's time): per epoch
        # and per round the scalars, histograms and markers (docs/inspection.md).
        board = TensorBoardCallback(out / "tensorboard", scenarios=scenarios, robot_config=run.cfg.robot,
                                    purge_step=run.resumed_step, figure_every=0,
                                    round_trajectories=False)  # fmt: skip
        board.last_epoch = run.trainer.state.global_epoch  # a resumed run's round/* and kept/* steps
        run.add_callback(board)
        run.tuning_callbacks.append(TuningTensorBoard(board))  # tune/... scalars in the same event file
    redirect = contextlib.nullcontext()
    if isinstance(progress, ProgressBar):  # log lines go above the bar, never into it
        from tqdm.contrib.logging import logging_redirect_tqdm

        redirect = logging_redirect_tqdm(loggers=[logging.getLogger("neurofuzzy")])
    try:
        with redirect:
            metrics = run.run()
    except KeyboardInterrupt:
        # The checkpoint on disk is the state after the last completed epoch or phase: the parameters in
        # memory may be half-way through an epoch and are not saved.
        print(f"\ninterrupted: checkpoint in {out / 'checkpoint.pt'}; continue with "
              f"`{_command(prog)} --resume --out {out}`", file=sys.stderr)  # fmt: skip
        return 130
    except TrainingStoppedError as e:
        logging.getLogger("neurofuzzy.train").error("error: %s", e, extra={"file_only": True})
        return fail(str(e))
    except OSError as e:  # a full disk: every output is written atomically, so the last checkpoint is whole
        return fail(f"{e}; the last checkpoint in {out} is kept: continue with `{_command(prog)} --resume --out {out}`")
    finally:  # what was logged up to a stop is on disk (closing again after a finished run does nothing)
        if board is not None:
            board.close()
    print()
    print(summary_table(metrics))
    kept = f"best round {metrics['best_round']}" + (" (the untrained controller)" if metrics["best_round"] < 0 else "")
    print(f"\n{kept}; {metrics['elapsed_s']:.0f} s; wrote {out}{os.sep}controller.json")
    warning = unsafe_line(metrics["validation"]) if metrics.get("validation") else ""
    if warning:  # the last line: an unsafe controller is never silent
        logging.getLogger("neurofuzzy.train").warning("%s", warning, extra={"file_only": True})
        print(warning)
        if run.cfg.safety.require_safe:
            return UNSAFE_EXIT
    return 0


if __name__ == "__main__":
    sys.exit(main())
