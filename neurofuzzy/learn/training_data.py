"""Training samples for the repulsive controller: :class:`TrainingData`, checked once where it is built."""

from __future__ import annotations

from collections.abc import Iterable
from typing import NamedTuple

import torch


class TrainingDataError(ValueError):
    """Training samples that cannot be trained on (a non-finite value, mismatched shapes); the message names the
    sample and what is wrong; ``sample`` is the index of the first sample with a non-finite value (else ``None``)."""

    def __init__(self, message: str, sample: int | None = None) -> None:
        super().__init__(message)
        self.sample = sample


class _Samples(NamedTuple):
    inputs: torch.Tensor
    targets: torch.Tensor
    weights: torch.Tensor | None = None


class TrainingData(_Samples):
    """Samples for the repulsive controller: inputs ``(S, M)`` [theta_obs deg, d_obs units], targets ``(S, K)``
    theta_rep deg, optional sample weights ``(S,)`` (finite, >= 0).

    Construction refuses a non-finite value or mismatched shapes (:class:`TrainingDataError`, naming the first bad
    sample), since one NaN input makes every parameter's gradient NaN. ``check=False`` skips that, for pieces of
    data already checked (the mini-batches).
    """

    def __new__(
        cls, inputs: torch.Tensor, targets: torch.Tensor, weights: torch.Tensor | None = None, *, check: bool = True
    ) -> TrainingData:
        data = super().__new__(cls, inputs, targets, weights)
        if check:
            data.check()
        return data

    def check(self) -> None:
        """Raise :class:`TrainingDataError` for mismatched shapes or the first sample with a non-finite value."""
        x, y, w = self.inputs, self.targets, self.weights
        if x.dim() != 2 or y.dim() != 2 or y.shape[0] != x.shape[0]:
            raise TrainingDataError(f"training data: inputs must be (S, M) and targets (S, K), got "
                                    f"{tuple(x.shape)} and {tuple(y.shape)}")  # fmt: skip
        if w is not None and tuple(w.shape) != (x.shape[0],):
            raise TrainingDataError(f"training data: weights must be ({x.shape[0]},), got {tuple(w.shape)}")
        parts = [("input", x), ("target", y)] + ([("weight", w.unsqueeze(1))] if w is not None else [])
        for name, values in parts:
            bad = ~torch.isfinite(values).all(dim=1)
            if bool(bad.any()):
                row = int(bad.nonzero()[0, 0])
                shown = ", ".join(f"{v:g}" for v in values[row].tolist())
                raise TrainingDataError(f"training data: sample {row} has a non-finite {name} ({shown}); "
                                        f"{int(bad.sum())} of {len(bad)} samples are not finite", row)  # fmt: skip
        if w is not None and bool((w < 0).any()):
            row = int((w < 0).nonzero()[0, 0])
            raise TrainingDataError(f"training data: sample {row} has a negative weight ({float(w[row]):g})")

    def __len__(self) -> int:
        return self.inputs.shape[0]

    def subset(self, index: torch.Tensor | slice) -> TrainingData:
        w = None if self.weights is None else self.weights[index]
        return TrainingData(self.inputs[index], self.targets[index], w, check=False)

    @staticmethod
    def concat(parts: Iterable[TrainingData]) -> TrainingData:
        """The parts one after another (each already checked)."""
        parts = list(parts)
        if any(p.weights is not None for p in parts):
            ws = [p.weights if p.weights is not None else p.inputs.new_ones(len(p)) for p in parts]
            weights = torch.cat(ws)
        else:
            weights = None
        inputs, targets = torch.cat([p.inputs for p in parts]), torch.cat([p.targets for p in parts])
        return TrainingData(inputs, targets, weights, check=False)
