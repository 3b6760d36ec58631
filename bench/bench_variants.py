"""Samples per second of forward + gradient for zero- and first-order layers, Gaussian and gbell, beside
bench_gradients.py (which times the paper's layer only).

    python bench/bench_variants.py [--threads 1] [--repeats 7] [--dtype float32] [--sizes 1000 100000]

Layer: the robot's grid (7 x 3 terms, 21 rules, 2 inputs, 1 output), in both layouts (``shared``: 10 terms shared
by the rules; ``per-rule``: every rule its own copies, the paper's), Gaussian or gbell, order 0 or 1. Gradient
sources: eq. 17 for every variant (``neurofuzzy.fuzzy.gradients.eq17``), autograd (forward + ``backward()``), and
for the paper's per-rule Gaussian zero-order layer the fast ``manual_gradients``. Each figure is samples/s from
the median of ``--repeats`` timed runs after one warm-up, every variant and source of one layout and batch
timed in turn within each repeat, with ``torch.set_num_threads``
pinned to ``--threads``. A second table gives the ratios first order / zero order and gbell / Gaussian.
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from neurofuzzy.fuzzy.equations import manual_gradients, weighted_loss
from neurofuzzy.fuzzy.gradients import eq17
from neurofuzzy.fuzzy.grid import grid_layer
from neurofuzzy.fuzzy.layer import TSFuzzyLayer


def autograd_step(layer, x, y):
    layer.zero_grad(set_to_none=True)
    weighted_loss(layer(x), y).backward()


def timed(fn, layer, x, y) -> float:
    start = time.perf_counter()
    fn(layer, x, y)
    return time.perf_counter() - start


VARIANTS = [(m, o) for m in ("gaussian", "gbell") for o in (0, 1)]


def rates(layers: dict, batch: int, repeats: int) -> dict[tuple, dict[str, float]]:
    """Median samples/s of each gradient source of each layer on ``batch`` inputs uniform over the robot's
    universes. Every repeat times every (layer, source) once, in turn, so a change of load hits all alike."""
    g = torch.Generator().manual_seed(batch)
    x = torch.rand(batch, 2, generator=g) * torch.tensor([180.0, 30.0]) - torch.tensor([90.0, 0.0])
    y = torch.rand(batch, 1, generator=g) * 270 - 135
    jobs = {}
    for key, layer in layers.items():
        xl, yl = x.to(layer.singletons), y.to(layer.singletons)
        jobs[(key, "eq17")] = (eq17, layer, xl, yl)
        jobs[(key, "autograd")] = (autograd_step, layer, xl, yl)
        if layer.membership == "gaussian" and layer.order == 0 and isinstance(layer, TSFuzzyLayer):
            jobs[(key, "fast")] = (manual_gradients, layer, xl, yl)
    for fn, *args in jobs.values():  # warm-up
        fn(*args)
    times = {k: [] for k in jobs}
    for _ in range(repeats):
        for k, (fn, *args) in jobs.items():
            times[k].append(timed(fn, *args))
    out: dict[tuple, dict[str, float]] = {key: {} for key in layers}
    for (key, source), ts in times.items():
        out[key][source] = batch / statistics.median(ts)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--dtype", choices=["float32", "float64"], default="float32")
    parser.add_argument("--sizes", type=int, nargs="+", default=[1_000, 100_000])
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    dtype = getattr(torch, args.dtype)
    print(
        f"threads={torch.get_num_threads()} dtype={args.dtype}: samples/s of forward + gradient, median of "
        f"{args.repeats} repeats"
    )
    print("| layout | membership | order | batch | eq. 17 (generic) | autograd | paper fast path | eq. 17 / autograd |")
    print("|---|---|---|---|---|---|---|---|")
    table = {}
    for layout in ("shared", "per-rule"):
        layers = {
            (membership, order): grid_layer(
                [-90, 0],
                [90, 30],
                [7, 3],
                membership=membership,
                order=order,
                dtype=dtype,
                shared_terms=layout == "shared",
            )  # fmt: skip
            for membership, order in VARIANTS
        }
        for batch in args.sizes:
            for (membership, order), rate in rates(layers, batch, args.repeats).items():
                table[(layout, membership, order, batch)] = rate
                fast = f"{rate['fast']:,.0f}" if "fast" in rate else ""
                cells = [layout, membership, order, f"{batch:,}", f"{rate['eq17']:,.0f}", f"{rate['autograd']:,.0f}",
                         fast]  # fmt: skip
                print("| " + " | ".join(map(str, cells)) + f" | {rate['eq17'] / rate['autograd']:.2f} |", flush=True)
    print("\nratios of samples/s (below 1: slower)")
    print("| layout | batch | order 1 / 0, eq. 17 | order 1 / 0, autograd | gbell / Gaussian, eq. 17 "
          "| gbell / Gaussian, autograd |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    for layout in ("shared", "per-rule"):
        for batch in args.sizes:
            cells = []
            for a, b in ((("gaussian", 1), ("gaussian", 0)), (("gbell", 0), ("gaussian", 0))):
                for src in ("eq17", "autograd"):
                    cells.append(table[(layout, *a, batch)][src] / table[(layout, *b, batch)][src])
            order_cells, shape_cells = cells[:2], cells[2:]
            print(f"| {layout} | {batch:,} | " + " | ".join(f"{c:.2f}" for c in order_cells + shape_cells) + " |")


if __name__ == "__main__":
    main()
