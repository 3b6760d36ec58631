"""Whether a torch device name names a device this machine has (shared by train.py's --device and the estimator)."""

from __future__ import annotations

import torch


def device_problem(name: str) -> str | None:
    """Why ``name`` cannot be used here (not a torch device, or one this machine does not have), else ``None``."""
    try:
        device = torch.device(name)
    except (RuntimeError, ValueError):
        return f"not a torch device: {name!r} (cpu, cuda, cuda:1, mps, ...)"
    if device.type == "cuda":
        if not torch.cuda.is_available():
            return f"{name}: CUDA is not available on this machine (torch {torch.__version__}); use cpu"
        if device.index is not None and device.index >= torch.cuda.device_count():
            return f"{name}: this machine has {torch.cuda.device_count()} CUDA device(s) (cuda:0 ...)"
    if device.type == "mps" and not torch.backends.mps.is_available():
        return f"{name}: MPS is not available on this machine; use cpu"
    return None
