"""Samples per second of forward + gradient for zero- and first-order layers, Gaussian and gbell, beside
bench_gradients.py (which times the paper's layer only).

    python bench/bench_variants.py [--threads 2] [--repeats 7] [--dtype float32] [--sizes 1000 100000]

Layer: the robot's grid (7 x 3 shared terms, 21 rules, 2 inputs, 1 output). Gradient sources: eq. 17 for every
variant (``neurofuzzy.fuzzy.gradients.eq17``), autograd, and for the paper's layer the fast
``manual_gradients``. Median over ``--repeats`` after one warm-up, the sources alternating.
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from neurofuzzy.fuzzy.equations import manual_gradients, weighted_loss
from neurofuzzy.fuzzy.gradients import eq17
from neurofuzzy.fuzzy.grid import grid_layer


def autograd_step(layer, x, y):
    layer.zero_grad(set_to_none=True)
    weighted_loss(layer(x), y).backward()


def timed(fn, layer, x, y) -> float:
    start = time.perf_counter()
    fn(layer, x, y)
    return time.perf_counter() - start


def rates(layer, batch: int, repeats: int) -> dict[str, float]:
    """Median samples/s of each gradient source on ``batch`` inputs uniform over the robot's universes."""
    g = torch.Generator().manual_seed(batch)
    x = torch.rand(batch, 2, generator=g) * torch.tensor([180.0, 30.0]) - torch.tensor([90.0, 0.0])
    y = torch.rand(batch, 1, generator=g) * 270 - 135
    x, y = x.to(layer.singletons), y.to(layer.singletons)
    sources = {"eq17": eq17, "autograd": autograd_step}
    if layer.membership == "gaussian" and layer.order == 0:
        sources["fast"] = manual_gradients
    times = {k: [] for k in sources}
    for fn in sources.values():  # warm-up
        fn(layer, x, y)
    for _ in range(repeats):
        for k, fn in sources.items():
            times[k].append(timed(fn, layer, x, y))
    return {k: batch / statistics.median(v) for k, v in times.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--dtype", choices=["float32", "float64"], default="float32")
    parser.add_argument("--sizes", type=int, nargs="+", default=[1_000, 100_000])
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    dtype = getattr(torch, args.dtype)
    print(f"threads={torch.get_num_threads()} dtype={args.dtype} repeats={args.repeats} (median samples/s)")
    print("| membership | order | batch | eq. 17 (generic) | autograd | paper fast path | eq. 17 / autograd |")
    print("|---|---|---|---|---|---|---|")
    for membership in ("gaussian", "gbell"):
        for order in (0, 1):
            layer = grid_layer([-90, 0], [90, 30], [7, 3], membership=membership, order=order, dtype=dtype)
            for batch in args.sizes:
                rate = rates(layer, batch, args.repeats)
                fast = f"{rate['fast']:,.0f}" if "fast" in rate else ""
                cells = [membership, order, f"{batch:,}", f"{rate['eq17']:,.0f}", f"{rate['autograd']:,.0f}", fast]
                print("| " + " | ".join(map(str, cells)) + f" | {rate['eq17'] / rate['autograd']:.2f} |")


if __name__ == "__main__":
    main()
