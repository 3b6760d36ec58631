"""Where the default ``python train.py`` spends its time: wall and CPU seconds per phase.

    OMP_NUM_THREADS=1 PYTHONPATH=$PWD python bench/bench_default_run.py [--repeats 1] [-- TRAIN OPTIONS]
    python bench/bench_default_run.py --threads 1 -- --seed 1 --no-safety-tuning

Runs ``neurofuzzy.train.main`` in this process (into a fresh temporary folder each repeat, removed afterwards)
with timers around its phases. Each timer counts its own time only (time spent in a timer nested inside it, e.g.
the TensorBoard figures drawn at the end of a fit's epochs, is counted to the inner one), so the rows add up to
the total:

==================  ==========================================================================================
row                 what it times
==================  ==========================================================================================
``load``            reading the drives, suites and start controller, the folder checks
``before``          the start controller on the validation drives and suites (the "before" figures)
``fit``             the fits of every round (Adam epochs, early stopping)
``validation``      each round's closed-loop validation (plus the imitation RMSE)
``aggregation``     the aggregation drives and the expert's labels
``tune``            ``--tune cmaes`` (none by default)
``safety``          the safety phase: its validation look, CMA-ES on the tuning suites, validation again
``checkpoints``     writing ``checkpoint.pt`` (after every epoch, generation and phase)
``tensorboard``     TensorBoard: scalars, histograms, the figures, the trajectories
``finish``          ``controller.json``, the exports, ``metrics.json``
``other``           the rest (imports are done before the clock starts)
==================  ==========================================================================================

Prints the load average before and after (the machine may be shared: CPU time, user + system of this process,
is the steadier figure), the torch thread count, the median of ``--repeats`` per row, and the SHA-256 of
``controller.json`` of each repeat (the same seed and thread count must give the same file).
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import hashlib
import os
import shutil
import statistics
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import torch

ROWS = ("load", "before", "fit", "validation", "aggregation", "tune", "safety", "checkpoints", "tensorboard",
        "finish", "other")  # fmt: skip


class PhaseClock:
    """Exclusive wall / CPU seconds per label: a timer's time excludes the timers running inside it."""

    def __init__(self) -> None:
        self.wall: dict[str, float] = defaultdict(float)
        self.cpu: dict[str, float] = defaultdict(float)
        self._stack: list[list] = []  # [label, wall start, cpu start, wall of children, cpu of children]
        self._patched: list[tuple[object, str, object]] = []

    @contextlib.contextmanager
    def timing(self, label: str):
        frame = [label, time.perf_counter(), time.process_time(), 0.0, 0.0]
        self._stack.append(frame)
        try:
            yield
        finally:
            self._stack.pop()
            wall, cpu = time.perf_counter() - frame[1], time.process_time() - frame[2]
            self.wall[label] += wall - frame[3]
            self.cpu[label] += cpu - frame[4]
            if self._stack:
                self._stack[-1][3] += wall
                self._stack[-1][4] += cpu

    def wrap(self, owner: object, name: str, label: str) -> None:
        """Time every call of ``owner.name`` (a class's method or a module's function) under ``label``; :meth:`undo`
        puts the originals back."""
        own = name in vars(owner)  # else inherited (a mixin's phase): patched on owner, then removed again
        original = getattr(owner, name) if not own else vars(owner)[name]
        self._patched.append((owner, name, original if own else None))

        @functools.wraps(original)
        def timed(*args, **kwargs):
            with self.timing(label):
                return original(*args, **kwargs)

        setattr(owner, name, timed)

    def undo(self) -> None:
        for owner, name, original in reversed(self._patched):
            if original is None:
                delattr(owner, name)
            else:
                setattr(owner, name, original)
        self._patched = []


def instrument(clock: PhaseClock) -> None:
    from neurofuzzy.learn import pipeline
    from neurofuzzy.views.tensorboard import TensorBoardCallback

    run = pipeline.TrainingRun
    clock.wrap(pipeline, "load_inputs", "load")
    for name, label in (("_start", "before"), ("_fit", "fit"), ("_evaluate", "validation"),
                        ("_aggregate", "aggregation"), ("_tune", "tune"), ("_safety", "safety"),
                        ("save_checkpoint", "checkpoints"), ("finish", "finish")):  # fmt: skip
        clock.wrap(run, name, label)
    for name in ("__init__", "on_train_start", "on_epoch_end", "on_round_end", "on_train_end", "close"):
        clock.wrap(TensorBoardCallback, name, "tensorboard")


def one_run(clock: PhaseClock, train_args: list[str]) -> tuple[float, float, str, int]:
    """One ``train.py`` run into a temporary folder: (wall s, CPU s, controller.json's SHA-256, exit status)."""
    from neurofuzzy.train import main

    folder = Path(tempfile.mkdtemp(prefix="bench_default_run_"))
    out = folder / "run"
    try:
        with clock.timing("other"), open(os.devnull, "w") as sink, contextlib.redirect_stdout(sink):
            t0, c0 = time.perf_counter(), time.process_time()
            status = main(["--out", str(out), *train_args])
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        path = out / "controller.json"
        digest = hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else "-"
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    return wall, cpu, digest, status


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=1, help="runs; the table shows the median of each row")
    parser.add_argument(
        "--threads",
        type=int,
        default=0,
        help="torch CPU threads, passed on as train.py --threads (0: train.py's default)",
    )
    parser.add_argument("train_args", nargs="*", help="further train.py options (after --)")
    args = parser.parse_args(argv)
    train_args = list(args.train_args) + (["--threads", str(args.threads)] if args.threads else [])
    import neurofuzzy.train  # noqa: F401 - imported before the clock starts

    load_before = os.getloadavg()
    clocks, totals = [], []
    for k in range(args.repeats):
        clock = PhaseClock()
        instrument(clock)
        wall, cpu, digest, status = one_run(clock, train_args)
        clocks.append(clock)
        totals.append((wall, cpu))
        print(f"repeat {k + 1}: {wall:.1f} s wall, {cpu:.1f} s CPU, exit {status}, controller.json sha256 {digest}",
              flush=True)  # fmt: skip
        clock.undo()
    load_after = os.getloadavg()
    print(
        f"\ntrain.py {' '.join(train_args) or '(defaults)'}; torch threads {torch.get_num_threads()} here; "
        f"load average {load_before[0]:.2f} before, {load_after[0]:.2f} after; median of {args.repeats}"
    )
    print(f"{'phase':<12} {'wall s':>8} {'CPU s':>8} {'CPU %':>6}")
    cpu_total = statistics.median(c for _, c in totals)
    for row in ROWS:
        wall = statistics.median(c.wall.get(row, 0.0) for c in clocks)
        cpu = statistics.median(c.cpu.get(row, 0.0) for c in clocks)
        print(f"{row:<12} {wall:8.1f} {cpu:8.1f} {100 * cpu / cpu_total:6.1f}")
    print(f"{'total':<12} {statistics.median(w for w, _ in totals):8.1f} {cpu_total:8.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
