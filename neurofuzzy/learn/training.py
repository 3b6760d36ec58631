"""One trainer, two gradient sources (docs/design.md §7): the paper's eq. 17 or autograd, and Jang's hybrid rule.

Both sources fill ``p.grad`` — autograd by ``loss.backward()``, the paper's rule by writing eq. 17 into
``p.grad`` under ``no_grad`` — so one ``optimizer.step()`` loop serves both. With ``method="manual"`` the
optimiser is plain SGD with one parameter group per Gamma (centres, widths, singletons): exactly eq. 14–16.
``method="hybrid"`` solves the singletons by (ridge-regularised) least squares on the normalised firing
strengths at the start of every epoch, then steps centres and widths with ``torch.optim.<optimizer>`` (Adam by
default, learning rate ``lr``) on their eq. 17 gradients: plain eq. 14–15 steps with Gamma_a, Gamma_b barely moved
the premise (issue 14: test RMSE 5.3 after 20 epochs against 2.06 with Adam).

Like MATLAB's ``anfis`` with checking data, the trainer keeps the parameters of the epoch with the lowest
validation loss, stops early after ``patience`` epochs without improvement, and (manual/hybrid, optional)
adapts the step size by Jang's rule: x1.1 after four decreases of the training loss in a row, x0.9 after two
up-down oscillations (the count restarts after each change).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from typing import Any, Literal, NamedTuple

import torch

from neurofuzzy.fuzzy.equations import LearningRates, weighted_loss
from neurofuzzy.fuzzy.shared_layer import FuzzyLayer, constrain_, eq17_gradients, parameter_groups
from neurofuzzy.learn.least_squares import jang_step_factor, solve_ridge
from neurofuzzy.settings import check_fields, setting

Method = Literal["manual", "autograd", "hybrid"]
GROUPS = ("centres", "widths", "singletons")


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


class NumericalError(ArithmeticError):
    """Training produced a non-finite loss, gradient or parameter; the fit stops in the epoch it happened in.

    Attributes:
        epoch: the fit's epoch (from 1) that failed; its parameters were not kept.
        global_epoch: the same epoch counted over every fit of the trainer.
        cause: what became non-finite, e.g. ``"the loss became inf"``.
        settings: the :class:`TrainConfig` fields whose values most likely caused it (``("lr",)``).
    """

    def __init__(self, epoch: int, global_epoch: int, cause: str, settings: tuple[str, ...]) -> None:
        super().__init__(f"epoch {epoch}: {cause}")
        self.epoch, self.global_epoch, self.cause, self.settings = epoch, global_epoch, cause, settings


def _non_finite(value: float) -> str:
    return "nan" if math.isnan(value) else "inf"


def _optimizer_problem(name: str) -> str | None:
    cls = getattr(torch.optim, name, None)
    if isinstance(cls, type) and issubclass(cls, torch.optim.Optimizer):
        return None
    return f"unknown torch.optim optimiser {name!r} (Adam, SGD, AdamW, RMSprop, ...)"


def _uses(*methods: str) -> dict[str, Any]:
    """``applies`` metadata: the setting is used by these methods only."""
    return {"applies": lambda cfg: cfg.method in methods, "applies_text": "--method " + " or ".join(methods)}


@dataclass(frozen=True)
class TrainConfig:
    """Settings of one fit: the gradient source, the optimiser, early stopping (one default each, used by
    ``train.py`` as they are)."""

    method: Method = setting(
        "autograd", "gradient source: autograd (loss.backward(), any --optimizer), manual (eq. 14-17: plain SGD "
        "with rates --gamma-a/b/c), hybrid (Jang: singletons by least squares each epoch, then --optimizer on "
        "centres and widths)",
    )  # fmt: skip
    epochs: int = setting(15, "epochs per fit (per aggregation round), before early stopping", "epochs",
                          minimum=1, on_resume="extend")  # fmt: skip
    batch_size: int = setting(1024, "samples per mini-batch", "samples", minimum=1)
    # lr 0.5 gave the same validation SPL but drove 6 of the 21 d_obs widths to the floor
    lr: float = setting(0.1, "learning rate of the optimiser (autograd: every parameter; hybrid: centres and "
                        "widths; parameters in deg and units)", "1", exclusive_minimum=0,
                        **_uses("autograd", "hybrid"))  # fmt: skip
    optimizer: str = setting("Adam", "torch.optim class (autograd: every parameter; hybrid: centres and widths)",
                             check=_optimizer_problem, **_uses("autograd", "hybrid"))  # fmt: skip
    gamma_a: float = setting(0.05, "eq. 14 rate Gamma_a, centres", "1", minimum=0, **_uses("manual"))
    gamma_b: float = setting(0.02, "eq. 15 rate Gamma_b, widths", "1", minimum=0, **_uses("manual"))
    gamma_c: float = setting(0.5, "eq. 16 rate Gamma_c, singletons", "1", minimum=0, **_uses("manual"))
    step_adaptation: bool = setting(False, "Jang's step-size rule: x1.1 after 4 decreases of the training loss "
                                    "in a row, x0.9 after 2 up-down oscillations", **_uses("manual", "hybrid"))
    patience: int = setting(4, "early stopping: epochs without a better validation loss", "epochs", minimum=1)
    ridge: float = setting(1e-6, "hybrid least squares: pull towards the current singletons, relative to the "
                           "data", "1", minimum=0, **_uses("hybrid"))  # fmt: skip

    def __post_init__(self) -> None:
        check_fields(self)

    @property
    def rates(self) -> LearningRates:
        """Gamma_a, Gamma_b, Gamma_c as the eq. 14-16 functions of :mod:`neurofuzzy.fuzzy.equations` take them."""
        return LearningRates(self.gamma_a, self.gamma_b, self.gamma_c)


@dataclass
class TrainerState:
    """Everything that changes while training, so a checkpoint can resume a run exactly."""

    epoch: int = 0  # epochs done in this fit
    global_epoch: int = 0  # epochs done over all fits of this trainer (aggregation rounds)
    best_val_loss: float = math.inf
    best_epoch: int = -1
    best_parameters: dict[str, torch.Tensor] | None = None
    epochs_since_best: int = 0
    step_scale: float = 1.0
    losses_since_adaptation: list[float] = field(default_factory=list)
    stopped_early: bool = False
    history: list[dict[str, float]] = field(default_factory=list)


def within_range(params: list[torch.Tensor]) -> torch.Tensor:
    """``(G,)`` bool per parameter group: every value finite and below the square root of its dtype's largest
    number. A step beyond that is an overflow even when the constraints (strong partition, the output universe)
    would clip it back into range: ``--lr 1e300`` must stop the fit, not leave parameters at the bounds."""
    return torch.stack([(p.abs() < torch.finfo(p.dtype).max ** 0.5).all() for p in params])


def make_optimizer(layer: FuzzyLayer, config: TrainConfig) -> torch.optim.Optimizer:
    """SGD with one group per Gamma for manual (eq. 14–16); ``torch.optim.<optimizer>`` for autograd, and for
    hybrid on centres and widths only (its singletons group has lr 0: least squares sets them).

    The groups are the layer's centres, widths and singletons: per rule, or per shared term."""
    params = list(parameter_groups(layer))
    if config.method in ("autograd", "hybrid"):
        cls = getattr(torch.optim, config.optimizer)  # checked by TrainConfig
        lrs = (config.lr, config.lr, 0.0 if config.method == "hybrid" else config.lr)
        groups = zip(params, GROUPS, lrs, strict=True)
        return cls([{"params": [p], "name": g, "lr": lr, "base_lr": lr} for p, g, lr in groups], lr=config.lr)
    gammas = (config.gamma_a, config.gamma_b, config.gamma_c)
    return torch.optim.SGD(
        [{"params": [p], "lr": lr, "name": g, "base_lr": lr} for p, g, lr in zip(params, GROUPS, gammas, strict=True)]
    )


@torch.no_grad()
def evaluate_loss(layer: FuzzyLayer, data: TrainingData, chunk: int = 65536) -> tuple[float, float]:
    """Weighted loss V and unweighted RMSE (degrees) of the layer on ``data``, in chunks."""
    if len(data) == 0:
        return math.nan, math.nan
    loss_sum, sq_sum = 0.0, 0.0
    for start in range(0, len(data), chunk):
        part = data.subset(slice(start, start + chunk))
        y = layer(part.inputs)
        target = part.targets.to(y)
        loss_sum += float(weighted_loss(y, target, part.weights)) * len(part)
        sq_sum += float((y - target).square().sum())
    return loss_sum / len(data), math.sqrt(sq_sum / (len(data) * layer.n_outputs))


@torch.no_grad()
def least_squares_singletons(layer: FuzzyLayer, data: TrainingData, ridge: float = 1e-6) -> torch.Tensor:
    """Singletons minimising the weighted squared error for fixed antecedents: ``(N, K)``.

    The one ridge solver (:func:`neurofuzzy.learn.least_squares.solve_ridge`) on the normalised firing strengths,
    lam = ridge * trace(Phi^T W Phi) / N, pulled towards the current singletons: a rule that no sample fires keeps
    its singleton instead of making the system singular.
    """
    phi = layer.firing_strengths(data.inputs)  # (S, N)
    return solve_ridge(phi, data.targets, ridge, layer.singletons, data.weights)


class Trainer:
    """Fits a :class:`TSFuzzyLayer` or a :class:`SharedTermLayer` to samples with the chosen gradient source.

    After every update (each optimiser step and the hybrid least-squares step) the layer's constraints are
    applied: the width floor, and for shared terms the strong partition (:func:`constrain_`).

    Args:
        layer: the layer to train, in place.
        config: a :class:`TrainConfig`.
        callbacks: objects with ``on_epoch_end(epoch, layer, scalars)``, called after every epoch (the
            protocol is :class:`neurofuzzy.learn.callbacks.TrainingCallback`).
        seed: seeds the shuffling of every epoch (with the epoch number), never a global generator.
    """

    def __init__(
        self, layer: FuzzyLayer, config: TrainConfig, callbacks: Iterable[Any] = (), *, seed: int = 0
    ) -> None:
        self.layer, self.config, self.seed = layer, config, seed
        self.callbacks = list(callbacks)
        self.optimizer = make_optimizer(layer, config)
        self.state = TrainerState()

    # --- gradient sources --------------------------------------------------------------------------------

    def fill_gradients(self, batch: TrainingData) -> float:
        """Write dV/dz of the batch into every ``p.grad``; return the batch loss V."""
        loss = self._write_gradients(batch)
        if loss is None:
            with torch.no_grad():
                loss = weighted_loss(self.layer(batch.inputs), batch.targets.to(self.layer.singletons), batch.weights)
        return float(loss)

    def _write_gradients(self, batch: TrainingData) -> torch.Tensor | None:
        """The gradient source: fill every ``p.grad``; return the loss when computing it was free (autograd)."""
        layer = self.layer
        if self.config.method == "autograd":
            self.optimizer.zero_grad(set_to_none=False)
            loss = weighted_loss(layer(batch.inputs), batch.targets.to(layer.singletons), batch.weights)
            loss.backward()
            return loss.detach()
        grads = eq17_gradients(layer, batch.inputs, batch.targets, batch.weights)
        for p, g in zip(parameter_groups(layer), grads, strict=True):
            p.grad = g
        return None

    # --- one epoch ---------------------------------------------------------------------------------------

    def _rates_of(self, group: str | None) -> tuple[str, ...]:
        """The settings whose step sizes moved ``group`` (every group's for None)."""
        if self.config.method == "manual":
            gammas = dict(zip(GROUPS, ("gamma_a", "gamma_b", "gamma_c"), strict=True))
            return (gammas[group],) if group else tuple(gammas.values())
        if group == "singletons" and self.config.method == "hybrid":
            return ("ridge",)
        return ("lr",)

    def _stop(self, cause: str, group: str | None) -> NumericalError:
        st = self.state
        return NumericalError(st.epoch + 1, st.global_epoch + 1, cause, self._rates_of(group))

    def _check_batch(
        self, loss: torch.Tensor | None, grad_sq: torch.Tensor, params: list[torch.Tensor], finite: torch.Tensor
    ) -> list[float]:
        """Raise :class:`NumericalError` if the batch's loss or a gradient or (after the step, ``finite``: see
        :func:`within_range`) a parameter is not finite; returns the squared gradient norms per group. One device
        synchronisation per batch."""
        finite = finite.to(grad_sq)
        checks = torch.cat([grad_sq, finite, (loss if loss is not None else torch.zeros(1)).reshape(1).to(grad_sq)])
        values = checks.tolist()
        n = len(GROUPS)
        if not math.isfinite(values[-1]):
            raise self._stop(f"the loss became {_non_finite(values[-1])}", None)
        for g, p, sq in zip(GROUPS, params, values[:n], strict=True):
            if not math.isfinite(sq) and not bool(p.grad.isfinite().all()):
                raise self._stop(f"the gradient of the {g} became {_non_finite(sq)}", None)
        for g, p, ok in zip(GROUPS, params, values[n : 2 * n], strict=True):
            if not ok:
                kind = "nan" if bool(p.isnan().any()) else "inf"
                raise self._stop(f"the {g} became {kind} after an optimiser step", g)
        return values[:n]

    def train_epoch(self, data: TrainingData) -> dict[str, float]:
        """One pass over ``data`` in shuffled mini-batches; returns per-group gradient norms (RMS over batches).

        Raises:
            NumericalError: a batch's loss, a gradient or a parameter after a step is not finite.
        """
        cfg, layer = self.config, self.layer
        params = list(parameter_groups(layer))
        if cfg.method == "hybrid":
            with torch.no_grad():
                layer.singletons.copy_(least_squares_singletons(layer, data, cfg.ridge))
            constrain_(layer)
            if not bool(layer.singletons.isfinite().all()):
                raise self._stop("the least-squares singletons became non-finite", "singletons")
        generator = torch.Generator().manual_seed(self.seed * 1_000_003 + self.state.global_epoch)
        order = torch.randperm(len(data), generator=generator).to(data.inputs.device)
        grad_sq = [0.0] * len(GROUPS)
        n_batches = 0
        for start in range(0, len(data), cfg.batch_size):
            loss = self._write_gradients(data.subset(order[start : start + cfg.batch_size]))
            batch_sq = torch.stack([p.grad.square().sum() for p in params])
            self.optimizer.step()
            finite = within_range(params)  # before the constraints, which would clip an overflow back into range
            constrain_(layer)
            grad_sq = [a + b for a, b in zip(grad_sq, self._check_batch(loss, batch_sq, params, finite), strict=True)]
            n_batches += 1
        return {f"grad_norm/{g}": math.sqrt(v / max(n_batches, 1)) for g, v in zip(GROUPS, grad_sq, strict=True)}

    def _adapt_step_size(self, train_loss: float) -> None:
        """Jang's rule on the training loss (manual and hybrid methods only)."""
        st = self.state
        st.losses_since_adaptation.append(train_loss)
        factor = jang_step_factor(st.losses_since_adaptation)
        if factor is None:
            return
        st.step_scale *= factor
        for group in self.optimizer.param_groups:
            group["lr"] = group["base_lr"] * st.step_scale
        st.losses_since_adaptation = [train_loss]

    # --- the loop ----------------------------------------------------------------------------------------

    def fit(self, train: TrainingData, val: TrainingData | None = None, epochs: int | None = None) -> TrainerState:
        """Train for ``epochs`` (default ``config.epochs``) more epochs, or until early stopping.

        The layer ends with the parameters of the best validation epoch (of the last epoch without ``val``, or
        with an empty one). May be called again (e.g. after adding aggregated data): it continues from
        ``self.state``.

        Raises:
            NumericalError: a loss, gradient or parameter became non-finite; the layer and the optimiser are then
                mid-epoch and should be discarded (a checkpoint of the last completed epoch is what to resume).
        """
        cfg, st = self.config, self.state
        if len(train) == 0:
            raise TrainingDataError("training data: no sample to fit")
        val = val if val is not None and len(val) else None
        target_epochs = cfg.epochs if epochs is None else epochs
        while st.epoch < target_epochs and not st.stopped_early:
            grad_norms = self.train_epoch(train)
            train_loss, train_rmse = evaluate_loss(self.layer, train)
            val_loss, val_rmse = evaluate_loss(self.layer, val) if val is not None else (train_loss, train_rmse)
            for name, value in (("training", train_loss), ("validation", val_loss)):
                if not math.isfinite(value):
                    raise self._stop(f"the {name} loss became {_non_finite(value)}", None)
            st.epoch += 1
            st.global_epoch += 1
            if cfg.step_adaptation and cfg.method != "autograd":
                self._adapt_step_size(train_loss)
            if val_loss < st.best_val_loss:
                st.best_val_loss, st.best_epoch, st.epochs_since_best = val_loss, st.global_epoch, 0
                st.best_parameters = {k: v.detach().clone() for k, v in self.layer.state_dict().items()}
            else:
                st.epochs_since_best += 1
                st.stopped_early = st.epochs_since_best >= cfg.patience
            scalars = {
                "loss/train": train_loss,
                "loss/val": val_loss,
                "rmse_deg/train": train_rmse,
                "rmse_deg/val": val_rmse,
                **{f"lr/{g['name']}": g["lr"] for g in self.optimizer.param_groups},
                **grad_norms,
            }
            st.history.append({"epoch": st.global_epoch, **scalars})
            for cb in self.callbacks:
                cb.on_epoch_end(st.global_epoch, self.layer, scalars)
        self.restore_best()
        return st

    def restore_best(self) -> None:
        if self.state.best_parameters is not None:
            self.layer.load_state_dict(self.state.best_parameters)

    def new_fit(self) -> None:
        """Start a new fit (e.g. the next aggregation round): fresh epoch count, patience and best-so-far."""
        self.state = TrainerState(
            global_epoch=self.state.global_epoch, step_scale=self.state.step_scale, history=self.state.history
        )

    # --- checkpoints -------------------------------------------------------------------------------------

    def state_dict(self) -> dict[str, Any]:
        """Model, optimiser, config and trainer state: only tensors, numbers, strings, lists and dicts, so it
        loads with ``torch.load(weights_only=True)``."""
        st = asdict(self.state)
        st["best_parameters"] = copy.copy(self.state.best_parameters)
        return {
            "model": self.layer.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "config": asdict(self.config),
            "trainer": st,
        }

    def load_state_dict(self, state: dict[str, Any], optimizer: bool = True) -> None:
        """Load what :meth:`state_dict` saved. ``optimizer=False`` keeps this trainer's fresh optimiser (built
        from its own config, e.g. a smaller ``lr`` after a :class:`NumericalError`), with the saved step scale
        of Jang's rule applied."""
        self.layer.load_state_dict(state["model"])
        self.state = TrainerState(**state["trainer"])
        if optimizer:
            self.optimizer.load_state_dict(state["optimizer"])
            return
        for group in self.optimizer.param_groups:
            group["lr"] = group["base_lr"] * self.state.step_scale
