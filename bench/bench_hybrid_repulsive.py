"""Issue 14's repulsive-angle benchmark: how fast each learning rule fits the paper's 21 per-rule Gaussians.

    python bench/bench_hybrid_repulsive.py [--epochs 20 40 200] [--threads 1] [--tune] [--json FILE]

Data (one seeded draw, float64): 20,000 inputs [theta_obs deg, d_obs units] drawn with replacement from the
samples of the shipped demonstrations (``data/demos``: where the robot actually meets the obstacle), each labelled
with the scripted expert's repulsive angle theta_rep (deg) in one canonical scene — robot at the origin heading
along +x, target straight ahead 60 units away, the obstacle (radius 8.5, the demos' median) at that bearing and
surface distance (:meth:`neurofuzzy.world.expert.ScriptedExpert.scene_label`) — plus Gaussian noise of
1.97 deg. The expert's label is not a function of the two inputs across the demos' scenes (a 10-nearest-neighbour
fit of the demo labels has a cross-validated RMSE of 8.1 deg), hence the canonical scene. Rows 0-15,999 train,
16,000-19,999 test; the noise floor is the noise's RMSE on the test rows. The expert's labels jump at
theta_obs = 0 (which side to go round), which 21 Gaussians cannot follow, so the best reachable test RMSE is above
the floor; ``--epochs``' last column also gives each fit's RMSE against the noise-free test labels.

Every fit starts from the paper's Table-1 controller per rule (``paper_controller()``) and runs full batch
(16,000 rows) through the training API that ``train.py`` uses (:class:`neurofuzzy.learn.training.Trainer`), or
the estimator's :func:`neurofuzzy.learn.hybrid.fit_layer`:

- ``old hybrid``: least-squares singletons + plain eq. 14-15 steps (SGD, Gamma_a = 0.05, Gamma_b = 0.02);
- ``hybrid (train.py default)``: ``--method hybrid`` with its defaults (Adam, lr 0.1 on centres and widths);
- ``hybrid, lr L``: the same with the premise learning rate chosen by ``--tune`` on a validation split;
- ``hybrid + LS after the step``: a proposal for ``training.py``. Its hybrid epoch solves the singletons, then steps
  the premise, so the layer it evaluates and returns has singletons one premise step stale (full batch with Adam,
  the test RMSE then jumps up to +0.4 deg from one epoch to the next); this row solves them once more after the
  step (a ``Trainer`` subclass here, two lines in ``Trainer.train_epoch``);
- ``fit_layer hybrid``: the estimator's loop (least squares, then one Adam step of the premise per epoch, least
  squares again before each evaluation), same lr;
- ``autograd Adam``: ``--method autograd``, Adam on every parameter, lr 0.1 (train.py's default) and tuned.

``--tune`` chooses each learning rate (today's hybrid, the proposal, autograd) on the training rows only: fits on
rows 0-12,799 and scores on rows 12,800-15,999 (never on the test rows), the score being the mean validation RMSE
over the reporting epochs, and prints that table first.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import torch

from neurofuzzy.atomic import write_text_atomic
from neurofuzzy.fuzzy.controller_file import paper_controller
from neurofuzzy.learn.hybrid import fit_layer
from neurofuzzy.learn.training import FitOptions, TrainConfig, Trainer, TrainingData
from neurofuzzy.world.drives import load_demonstrations
from neurofuzzy.world.expert import ScriptedExpert
from neurofuzzy.world.obstacles import Obstacles
from neurofuzzy.world.scene import Scene

ROWS, TRAIN_ROWS, VAL_ROWS = 20_000, 16_000, 3_200
NOISE_DEG = 1.97
RADIUS, GOAL_DISTANCE = 8.5, 60.0
#: The issue's figures (test RMSE, deg) on its own 20,000-row benchmark, for comparison only.
ISSUE = {"old hybrid": {20: 5.3, 200: 3.25}, "hybrid + Adam lr 1 (issue's trial)": {20: 2.06, 40: 1.99}}


@dataclass(frozen=True)
class Task:
    x_train: torch.Tensor  # (16000, 2)
    y_train: torch.Tensor  # (16000, 1) noisy labels, deg
    x_test: torch.Tensor  # (4000, 2)
    y_test: torch.Tensor  # (4000, 1) noisy labels
    clean_test: torch.Tensor  # (4000, 1) the expert's labels without noise

    @property
    def floor(self) -> float:
        return float((self.y_test - self.clean_test).square().mean().sqrt())


def expert_label(x: torch.Tensor) -> torch.Tensor:
    """theta_rep ``(B,)`` (deg) of the scripted expert for inputs ``x`` ``(B, 2)`` in the canonical scene."""
    theta_obs, d_obs = x[:, 0], x[:, 1]
    bearing = torch.deg2rad(-theta_obs)  # world bearing, counter-clockwise; theta_obs is negative = left
    centre = d_obs + RADIUS
    zero = torch.zeros_like(theta_obs)
    disc = Obstacles.disc(centre * torch.cos(bearing), centre * torch.sin(bearing), torch.full_like(zero, RADIUS))
    return ScriptedExpert().scene_label(Scene(zero, zero, zero, torch.full_like(zero, GOAL_DISTANCE), zero, disc))


def make_task(seed: int = 0, demos: str = "data/demos") -> Task:
    samples = load_demonstrations(demos).inputs  # (S, 2) float64
    g = torch.Generator().manual_seed(seed)
    x = samples[torch.randint(len(samples), (ROWS,), generator=g)]
    clean = expert_label(x).unsqueeze(1)
    y = clean + NOISE_DEG * torch.randn(ROWS, 1, generator=g, dtype=x.dtype)
    t = TRAIN_ROWS
    return Task(x[:t], y[:t], x[t:], y[t:], clean[t:])


def least_squares_after_step(layer, config: TrainConfig, callbacks=()) -> Trainer:
    """The proposed hybrid epoch: training.py's (least squares, premise step), then least squares again, so the
    layer evaluated and kept has the best singletons for its premise (the estimator's FitOptions)."""
    return Trainer(layer, config, callbacks, options=FitOptions(solve_before_evaluation=True))


@dataclass(frozen=True)
class Method:
    name: str
    config: TrainConfig | None  # None: the estimator's fit_layer
    premise_lrs: tuple[float, float] | None = None  # (centres, widths) for a plain-SGD hybrid
    fit_layer_lr: float = 0.1
    trainer: Callable[..., Trainer] = Trainer


def rmse(layer, x, y) -> float:
    with torch.no_grad():
        return float((layer(x) - y).square().mean().sqrt())


def run(method: Method, x, y, x_eval, y_eval, checkpoints: list[int], clean_eval=None) -> dict:
    """Fit from Table 1 for max(checkpoints) epochs; eval RMSE and elapsed fit time at each checkpoint."""
    layer = paper_controller(dtype=torch.float64)
    out: dict = {"rmse": {}, "seconds": {}}
    clock = {"start": time.perf_counter(), "paused": 0.0}

    def on_epoch(epoch: int, model) -> None:
        if epoch in checkpoints:
            pause = time.perf_counter()
            out["seconds"][epoch] = pause - clock["start"] - clock["paused"]
            out["rmse"][epoch] = rmse(model, x_eval, y_eval)
            if clean_eval is not None and epoch == max(checkpoints):
                out["clean_rmse"] = rmse(model, x_eval, clean_eval)
            clock["paused"] += time.perf_counter() - pause

    if method.config is None:
        fit_layer(layer, x, y, method="hybrid", epochs=max(checkpoints), optimizer="Adam", lr=method.fit_layer_lr,
                  ridge=1e-6, callback=on_epoch)  # fmt: skip
        return out
    trainer = method.trainer(layer, method.config, callbacks=[_Relay(on_epoch)])
    if method.premise_lrs is not None:  # eq. 14-15's two Gammas: one lr per group
        for group, lr in zip(trainer.optimizer.param_groups, (*method.premise_lrs, 0.0), strict=True):
            group["lr"] = group["base_lr"] = lr
    trainer.fit(TrainingData(x, y), epochs=max(checkpoints))
    return out


class _Relay:
    def __init__(self, fn) -> None:
        self.fn = fn

    def on_epoch_end(self, epoch, layer, scalars) -> None:
        self.fn(epoch, layer)


def full_batch(**kw) -> TrainConfig:
    return TrainConfig(batch_size=ROWS, patience=10**9, **kw)


def methods(hybrid_lr: float, proposal_lr: float, autograd_lr: float) -> list[Method]:
    listed = [
        Method(
            "old hybrid (LS + eq. 14-15, Gamma_a 0.05, Gamma_b 0.02)",
            full_batch(method="hybrid", optimizer="SGD"),
            premise_lrs=(0.05, 0.02),
        ),  # fmt: skip
        Method("hybrid, train.py defaults (LS + Adam lr 0.1)", full_batch(method="hybrid")),
        Method(f"hybrid, LS + Adam lr {hybrid_lr:g}", full_batch(method="hybrid", lr=hybrid_lr)),
        Method(
            f"hybrid + LS after the step (proposal), Adam lr {proposal_lr:g}",
            full_batch(method="hybrid", lr=proposal_lr),
            trainer=least_squares_after_step,
        ),  # fmt: skip
        Method(f"fit_layer hybrid (estimator loop), Adam lr {proposal_lr:g}", None, fit_layer_lr=proposal_lr),
        Method("autograd Adam lr 0.1 (train.py default)", full_batch(method="autograd")),
        Method(f"autograd Adam lr {autograd_lr:g}", full_batch(method="autograd", lr=autograd_lr)),
    ]
    return listed


def tune(task: Task, epochs: list[int], lrs: list[float]) -> tuple[dict[str, float], list[str]]:
    """The lr of each method (today's hybrid, the proposal, autograd) with the lowest mean validation RMSE over
    the checkpoints ``epochs``."""
    fit_x, fit_y = task.x_train[:-VAL_ROWS], task.y_train[:-VAL_ROWS]
    val_x, val_y = task.x_train[-VAL_ROWS:], task.y_train[-VAL_ROWS:]
    lines = [
        f"mean validation RMSE (deg) at epochs {epochs}, fit on rows 0-{TRAIN_ROWS - VAL_ROWS - 1}, "
        f"scored on rows {TRAIN_ROWS - VAL_ROWS}-{TRAIN_ROWS - 1}",
        "| lr | hybrid (train.py) | hybrid + LS after the step | autograd |",
        "|---|---|---|---|",
    ]
    candidates = {
        "hybrid": lambda lr: Method("", full_batch(method="hybrid", lr=lr)),
        "proposal": lambda lr: Method("", full_batch(method="hybrid", lr=lr), trainer=least_squares_after_step),
        "autograd": lambda lr: Method("", full_batch(method="autograd", lr=lr)),
    }
    scores: dict[str, dict[float, float]] = {k: {} for k in candidates}
    for lr in lrs:
        for name, make in candidates.items():
            at = run(make(lr), fit_x, fit_y, val_x, val_y, epochs)["rmse"]
            scores[name][lr] = sum(at.values()) / len(at)
        lines.append(f"| {lr:g} | " + " | ".join(f"{scores[k][lr]:.3f}" for k in candidates) + " |")
    return {k: min(v, key=v.get) for k, v in scores.items()}, lines


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--epochs", type=int, nargs="+", default=[20, 40, 200])
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--tune", action="store_true", help="choose the lrs on a validation split of the training rows")
    parser.add_argument("--lrs", type=float, nargs="+", default=[0.1, 0.3, 1.0, 3.0])
    parser.add_argument("--hybrid-lr", type=float, default=0.3, help="today's hybrid (chosen by --tune)")
    parser.add_argument("--proposal-lr", type=float, default=1.0, help="the proposal (chosen by --tune)")
    parser.add_argument("--autograd-lr", type=float, default=10.0, help="autograd (chosen by --tune)")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    task = make_task()
    results: dict = {"floor": task.floor, "threads": torch.get_num_threads(), "methods": {}}
    checkpoints = sorted(args.epochs)
    lrs = {"hybrid": args.hybrid_lr, "proposal": args.proposal_lr, "autograd": args.autograd_lr}
    if args.tune:
        lrs, lines = tune(task, checkpoints, args.lrs)
        print("\n".join(lines) + f"\nchosen: {lrs}\n")
    results["lrs"] = lrs
    print(f"rows: {TRAIN_ROWS:,} train / {ROWS - TRAIN_ROWS:,} test, full batch, float64, "
          f"threads={torch.get_num_threads()}; noise floor (test) {task.floor:.3f} deg")  # fmt: skip
    head = " | ".join(f"test RMSE @{e}" for e in checkpoints)
    times = " | ".join(f"s @{e}" for e in checkpoints)
    print(f"| method | {head} | {times} | vs clean labels @{checkpoints[-1]} |")
    print("|---" * (2 * len(checkpoints) + 2) + "|")
    for m in methods(lrs["hybrid"], lrs["proposal"], lrs["autograd"]):
        r = run(m, task.x_train, task.y_train, task.x_test, task.y_test, checkpoints, task.clean_test)
        results["methods"][m.name] = r
        cells = [f"{r['rmse'][e]:.3f}" for e in checkpoints] + [f"{r['seconds'][e]:.1f}" for e in checkpoints]
        print(f"| {m.name} | " + " | ".join(cells) + f" | {r['clean_rmse']:.3f} |", flush=True)
    print(f"(the issue, on its own data: {ISSUE})")
    if args.json is not None:
        write_text_atomic(args.json, json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
