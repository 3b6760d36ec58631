"""Our estimators with their defaults on data that ships with scikit-learn (and Jang's Mackey-Glass files), beside
scikit-learn baselines and, where installed, the Python ANFIS peers.

    python bench/bench_tabular.py [--threads 1] [--repeats 1] [--only diabetes,iris] [--models ANFIS,Ridge]
                                  [--sweep] [--json out.json]

Regression: diabetes (442 x 10, R^2), Jang's sinc (two inputs, sin(x)/x sin(y)/y on [-10, 10]^2, 1,000 seeded
rows, R^2), Jang's Mackey-Glass (his own 500 training / 500 checking rows, neurofuzzy/data/jang-mackey-glass;
checking RMSE and NDEI, the checking rows used for nothing else). Classification (accuracy): iris (150 x 4), wine
(178 x 13), breast cancer (569 x 30), digits (1,797 x 64). Cross-validated sets: ``--repeats`` x 5-fold (shuffled,
seeds 0, 1, ...), mean score and mean fit time per fold. ``--sweep`` also fits the regressor with the premise step
``lr`` in {0.001, 0.1, 1} (the default is 0.01, adapted by Jang's rule) and prints the default's score beside the
best of the sweep. Threads are pinned with ``--threads`` (torch and the BLAS of scikit-learn's models). Peers
(anfis-toolbox, xanfis) run only where importable; otherwise the table says "not installed".
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import sys
import time
import warnings
from importlib.resources import files
from pathlib import Path

import numpy as np

TARGETS = {"diabetes": 0.45, "iris": 0.95, "wine": 0.95, "breast_cancer": 0.95, "digits": 0.95}
MG_TARGET = 0.0015  # Jang's trained model on the same files: 0.00163


def mackey_glass_files() -> tuple[np.ndarray, np.ndarray]:
    folder = files("neurofuzzy.data") / "jang-mackey-glass"
    trn = np.loadtxt(str(folder / "jang-example4-data.trn"))
    chk = np.loadtxt(str(folder / "jang-example4-data.chk"))
    return trn, chk


def sinc_data(n: int = 1000, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    X = np.random.default_rng(seed).uniform(-10, 10, (n, 2))
    return X, np.sinc(X[:, 0] / np.pi) * np.sinc(X[:, 1] / np.pi)


def regression_sets() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    from sklearn.datasets import load_diabetes

    return {"diabetes": load_diabetes(return_X_y=True), "sinc": sinc_data()}


def classification_sets() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    from sklearn import datasets

    names = ("iris", "wine", "breast_cancer", "digits")
    return {n: getattr(datasets, f"load_{n}")(return_X_y=True) for n in names}


def models(task: str, threads: int) -> dict[str, object]:
    from sklearn.ensemble import RandomForestClassifier, RandomForestRegressor
    from sklearn.linear_model import LogisticRegression, RidgeCV
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    from neurofuzzy import ANFISClassifier, ANFISRegressor

    if task == "regression":
        out = {"ANFISRegressor()": ANFISRegressor(n_threads=threads),
               "RidgeCV": make_pipeline(StandardScaler(), RidgeCV(alphas=np.logspace(-3, 3, 13))),
               "RandomForest": RandomForestRegressor(n_estimators=200, random_state=0, n_jobs=threads)}  # fmt: skip
    else:
        out = {"ANFISClassifier()": ANFISClassifier(n_threads=threads),
               "LogisticRegression": make_pipeline(StandardScaler(), LogisticRegression(max_iter=2000)),
               "RandomForest": RandomForestClassifier(n_estimators=200, random_state=0, n_jobs=threads)}  # fmt: skip
    out.update(peers(task))
    return out


def peers(task: str) -> dict[str, object]:
    """The Python ANFIS peers where importable (their own defaults), else a marker."""
    found: dict[str, object] = {}
    try:
        import anfis_toolbox  # noqa: F401

        found["anfis-toolbox"] = _anfis_toolbox(task)
    except Exception as error:  # noqa: BLE001 - a peer that fails to import or build is reported, not fatal
        found["anfis-toolbox"] = f"not installed ({type(error).__name__})"
    try:
        import xanfis

        found["xanfis"] = xanfis.AnfisRegressor() if task == "regression" else xanfis.AnfisClassifier()
    except Exception as error:  # noqa: BLE001
        found["xanfis"] = f"not installed ({type(error).__name__})"
    return found


def _anfis_toolbox(task: str) -> object:
    import anfis_toolbox

    return anfis_toolbox.ANFISRegressor() if task == "regression" else anfis_toolbox.ANFISClassifier()


def rule_count(model: object) -> str:
    for attr in ("n_rules_", "n_rules"):
        value = getattr(model, attr, None)
        if isinstance(value, int | np.integer):
            return str(int(value))
    return ""


def fresh(model):
    """An unfitted copy: scikit-learn's clone, or a deep copy for a peer that clone refuses."""
    from sklearn.base import clone

    try:
        return clone(model)
    except Exception:  # noqa: BLE001 - xanfis' estimators change their parameters in __init__
        return copy.deepcopy(model)


def cross_validate(model, X, y, task: str, repeats: int) -> dict[str, float | str]:
    from sklearn.model_selection import KFold, StratifiedKFold

    scores, times, rules = [], [], ""
    for r in range(repeats):
        split = (KFold if task == "regression" else StratifiedKFold)(5, shuffle=True, random_state=r)
        for train, test in split.split(X, y):
            m = fresh(model)
            start = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                m.fit(X[train], y[train])
            times.append(time.perf_counter() - start)
            scores.append(float(m.score(X[test], y[test])))
            rules = rule_count(m)
    return {"score": float(np.mean(scores)), "std": float(np.std(scores)), "fit_s": float(np.mean(times)),
            "max_fit_s": float(np.max(times)), "rules": rules}  # fmt: skip


def mackey_glass(model) -> dict[str, float | str]:
    trn, chk = mackey_glass_files()
    m = fresh(model)
    start = time.perf_counter()
    m.fit(trn[:, :4], trn[:, 4])
    fit_s = time.perf_counter() - start
    err = m.predict(chk[:, :4]) - chk[:, 4]
    rmse = float(np.sqrt(np.mean(err**2)))
    return {"score": rmse, "ndei": rmse / float(np.std(chk[:, 4])), "fit_s": fit_s, "max_fit_s": fit_s,
            "rules": rule_count(m)}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--only", default="", help="comma-separated data set names")
    parser.add_argument("--models", default="", help="comma-separated prefixes of the model labels to run")
    parser.add_argument("--sweep", action="store_true", help="also the regressor with lr 0.001, 0.1, 1")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args(argv)
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ.setdefault(var, str(args.threads))
    import torch

    torch.set_num_threads(args.threads)
    only = set(filter(None, args.only.split(",")))
    rows: list[dict] = []
    sets = [("regression", n, d) for n, d in regression_sets().items()]
    sets.insert(1, ("regression", "mackey_glass", None))
    sets += [("classification", n, d) for n, d in classification_sets().items()]
    print("| data | model | score | fit s (mean / max) | rules |\n|---|---|---|---|---|")
    for task, name, d in sets:
        if only and name not in only:
            continue
        candidates = models(task, args.threads)
        if args.sweep and task == "regression":
            from neurofuzzy import ANFISRegressor

            for lr in (0.001, 0.1, 1.0):
                candidates[f"ANFISRegressor(lr={lr:g})"] = ANFISRegressor(lr=lr, n_threads=args.threads)
        wanted = tuple(filter(None, args.models.split(",")))
        for label, model in candidates.items():
            if wanted and not label.startswith(wanted):
                continue
            if isinstance(model, str):
                rows.append({"data": name, "model": label, "note": model})
                print(f"| {name} | {label} | {model} | | |", flush=True)
                continue
            try:
                result = mackey_glass(model) if d is None else cross_validate(model, *d, task, args.repeats)
            except Exception as error:  # noqa: BLE001 - a peer failing on a data set is reported
                rows.append({"data": name, "model": label, "note": f"failed: {error!r}"[:200]})
                print(f"| {name} | {label} | failed: {type(error).__name__}: {str(error)[:80]} | | |", flush=True)
                continue
            rows.append({"data": name, "model": label, **result})
            shown = f"RMSE {result['score']:.5f} (NDEI {result['ndei']:.4f})" if d is None else (
                f"{result['score']:.3f} ± {result['std']:.3f}")  # fmt: skip
            print(f"| {name} | {label} | {shown} | {result['fit_s']:.2f} / {result['max_fit_s']:.2f} | "
                  f"{result['rules']} |", flush=True)  # fmt: skip
    if args.json:
        from neurofuzzy.atomic import write_text_atomic

        write_text_atomic(args.json, json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
