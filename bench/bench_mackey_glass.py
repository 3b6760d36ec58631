"""Jang's Mackey-Glass benchmark with ANFISRegressor: checking RMSE and NDEI, fit time, and a figure.

    python bench/bench_mackey_glass.py [--epochs 250] [--lr 0.044] [--threads 1] [--select]
                                       [--figure docs/figures/mackey_glass.png]

The series (neurofuzzy.datasets.mackey_glass: tau = 17, x(0) = 1.2, RK4 with step 0.1, as MATLAB's mgdata),
inputs x(t-18), x(t-12), x(t-6), x(t), target x(t+6), t = 118 ... 1117; the first 500 rows train, the last 500
check (never used for fitting or for choosing the epoch). Model: 2 gbell terms per input on a grid from the
training data (16 rules), first-order consequents, 104 parameters; hybrid learning with the premise step named by
``--optimizer`` (``jang``: Jang's normalised step with his step-size rule; or any torch.optim class). Prints a
Markdown table and writes ``--json`` and the figure (prediction and error over the 1000 rows).

The initial terms are MATLAB ``genparam``'s (``genfis1``'s): centres at the training range's ends, a = range / 2,
b = 2. ``--lr`` is the premise step in standard deviations of the inputs; the four inputs are one series, with one
standard deviation of about 0.227, so the default 0.044 is MATLAB ``anfis``'s initial step size 0.01. ``--select``
chooses the epochs and step on the training rows only: it fits rows 0-399, scores rows 400-499 at each
``--select-epochs`` for each ``--select-lrs``, prints that table and then runs the best setting on all 500 rows.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

from neurofuzzy.atomic import write_text_atomic
from neurofuzzy.datasets import mackey_glass_task, ndei
from neurofuzzy.estimator import ANFISRegressor
from neurofuzzy.fuzzy.grid import grid_layer
from neurofuzzy.learn.hybrid import fit_layer
from neurofuzzy.views.workspace_plots import save_figure

JANG_NDEI = 0.007  # Jang 1993, Table II: ANFIS, 500 training data, checking NDEI


def run(task: tuple, epochs: int, optimizer: str, lr: float) -> tuple[ANFISRegressor, dict]:
    X_train, y_train, X_check, y_check, t = task
    model = ANFISRegressor(
        n_terms=2, membership="gbell", order=1, method="hybrid", epochs=epochs, optimizer=optimizer, lr=lr,
        step_adaptation=optimizer == "jang", validation_fraction=0.0, alpha=1e-10, patience=None,
    ).fit(X_train, y_train)  # fmt: skip
    p_train, p_check = model.predict(X_train), model.predict(X_check)
    start = ANFISRegressor(n_terms=2, membership="gbell", order=1, epochs=0, validation_fraction=0.0,
                           alpha=1e-10).fit(X_train, y_train)  # fmt: skip
    return model, {
        "epochs": epochs,
        "optimizer": optimizer,
        "lr": lr,
        "parameters": sum(p.numel() for p in model.layer_.parameters()),
        "train_rmse": float(np.sqrt(np.mean((p_train - y_train) ** 2))),
        "check_rmse": float(np.sqrt(np.mean((p_check - y_check) ** 2))),
        "check_ndei": ndei(y_check, p_check),
        "initial_check_rmse": float(np.sqrt(np.mean((start.predict(X_check) - y_check) ** 2))),
        "fit_seconds": model.fit_time_,
        "threads": torch.get_num_threads(),
    }


def select(task: tuple, lrs: list[float], checkpoints: list[int], fit_rows: int = 400) -> tuple[float, int, str]:
    """The (lr, epochs) of Jang's step with the lowest RMSE on training rows ``fit_rows``-499 after fitting rows
    0-``fit_rows - 1`` (standardised as the estimator does); the checking rows are not touched."""
    X_train, y_train = task[0], task[1]
    x, y = torch.tensor(X_train[:fit_rows]), torch.tensor(y_train[:fit_rows]).unsqueeze(1)
    xv, yv = torch.tensor(X_train[fit_rows:]), torch.tensor(y_train[fit_rows:]).unsqueeze(1)
    mean, std = x.mean(0), x.std(0, correction=0)
    y_mean, y_std = y.mean(0), y.std(0, correction=0)
    xs, ys = (x - mean) / std, (y - y_mean) / y_std
    scores: dict[tuple[float, int], float] = {}
    for lr in lrs:
        layer = grid_layer(xs.amin(0).tolist(), xs.amax(0).tolist(), 2, membership="gbell", order=1,
                           width_floor=1e-3, dtype=torch.float64)  # fmt: skip

        def score(epoch, model, lr=lr):
            if epoch in checkpoints:
                with torch.no_grad():
                    pred = model((xv - mean) / std) * y_std + y_mean
                scores[(lr, epoch)] = float((pred - yv).square().mean().sqrt())

        fit_layer(layer, xs, ys, method="hybrid", epochs=max(checkpoints), optimizer="jang", lr=lr,
                  step_adaptation=True, callback=score)  # fmt: skip
    lines = [
        f"validation RMSE (fit rows 0-{fit_rows - 1}, scored rows {fit_rows}-499)",
        "| lr | " + " | ".join(f"{e} epochs" for e in checkpoints) + " |",
        "|---" * (len(checkpoints) + 1) + "|",
    ]
    lines += [f"| {lr:g} | " + " | ".join(f"{scores[(lr, e)]:.5f}" for e in checkpoints) + " |" for lr in lrs]
    lr, epochs = min(scores, key=scores.get)
    return lr, epochs, "\n".join(lines)


def figure(model: ANFISRegressor, task: tuple, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    X_train, y_train, X_check, y_check, t = task
    X, y = np.concatenate([X_train, X_check]), np.concatenate([y_train, y_check])
    pred = model.predict(X)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True, height_ratios=[2, 1])
    ax1.plot(t + 6, y, color="0.3", lw=1.6, label="Mackey-Glass x(t+6)")
    ax1.plot(t + 6, pred, color="tab:red", lw=0.9, ls="--", label="ANFIS prediction")
    ax1.axvline(t[500] + 6, color="0.6", lw=0.8)
    ax1.text(t[250] + 6, 1.42, "training rows", ha="center")
    ax1.text(t[750] + 6, 1.42, "checking rows", ha="center")
    ax1.set_ylabel("x")
    ax1.set_ylim(0.2, 1.5)
    ax1.legend(loc="lower center", ncol=2, fontsize=8)
    ax2.plot(t + 6, pred - y, color="tab:blue", lw=0.8)
    ax2.axvline(t[500] + 6, color="0.6", lw=0.8)
    ax2.set_ylabel("prediction error")
    ax2.set_xlabel("t")
    fig.suptitle("Mackey-Glass (tau = 17), 16 first-order gbell rules, hybrid learning", fontsize=10)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--epochs", type=int, default=250, help="chosen by --select")
    parser.add_argument("--optimizer", default="jang")
    parser.add_argument("--lr", type=float, default=0.044, help="premise step, in standard deviations of the inputs")
    parser.add_argument("--select", action="store_true", help="choose --epochs and --lr on the training rows")
    parser.add_argument("--select-lrs", type=float, nargs="+", default=[0.01, 0.02, 0.044, 0.1])
    parser.add_argument("--select-epochs", type=int, nargs="+", default=[100, 250, 500, 1000])
    parser.add_argument("--threads", type=int, default=1, help="torch threads (tiny matrices: 1 is fastest)")
    parser.add_argument("--figure", type=Path, default=Path("docs/figures/mackey_glass.png"))
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    task = mackey_glass_task()  # the series is integrated once, for the fit and the figure
    if args.select:
        args.lr, args.epochs, table = select(task, args.select_lrs, sorted(args.select_epochs))
        print(table + f"\nchosen: lr {args.lr:g}, {args.epochs} epochs\n")
    model, result = run(task, args.epochs, args.optimizer, args.lr)
    print("| model | parameters | epochs | train RMSE | check RMSE | check NDEI | fit time |")
    print("|---|---|---|---|---|---|---|")
    print(
        f"| neurofuzzy ANFISRegressor ({args.optimizer}, lr {args.lr:g}) | {result['parameters']} | {args.epochs} | "
        f"{result['train_rmse']:.5f} | {result['check_rmse']:.5f} | {result['check_ndei']:.4f} | "
        f"{result['fit_seconds']:.1f} s (threads={result['threads']}) |"
    )
    print(f"| Jang 1993 (ANFIS, Table II) | 104 | 500 | | | {JANG_NDEI} | |")
    print(f"(start: grid from the data + least squares only, check RMSE {result['initial_check_rmse']:.5f})")
    if args.json is not None:
        write_text_atomic(args.json, json.dumps(result, indent=2) + "\n")
    if args.figure:
        figure(model, task, args.figure)
        print(f"figure: {args.figure}", file=sys.stderr)


if __name__ == "__main__":
    main()
