"""The one trainer (docs/design.md §7) of the robot's run and of the estimator: gradients from the paper's eq. 17
or from autograd, the consequents stepped or solved by least squares (Jang's hybrid rule), mini-batches or the
full batch as one batch.

Both gradient sources fill ``p.grad`` — autograd by ``loss.backward()``, the paper's rule by writing eq. 17 into
``p.grad`` under ``no_grad`` — so one ``optimizer.step()`` loop serves both, over one parameter group per named
parameter of the layer (:func:`neurofuzzy.learn.optimizers.make_optimizer`). With ``method="manual"`` the
optimiser is plain SGD with the Gammas as its rates: exactly eq. 14–16. ``method="hybrid"`` solves the consequents
by ridge least squares (:func:`neurofuzzy.learn.least_squares.least_squares_consequents`, the one ridge definition)
at the start of every epoch, then steps the premise with ``torch.optim.<optimizer>`` (Adam by default, learning
rate ``lr``; ``"jang"``: Jang's normalised step) on its eq. 17 gradients: plain eq. 14–15 steps with Gamma_a,
Gamma_b barely moved the premise (issue 14: test RMSE 5.3 after 20 epochs against 2.06 with Adam).

Like MATLAB's ``anfis`` with checking data, the trainer keeps the parameters of the epoch with the lowest
validation loss, stops early after ``patience`` epochs without improvement, and (optional) adapts the step size
by Jang's rule (:func:`neurofuzzy.learn.least_squares.jang_step_factor`): x1.1 after four decreases of the
training loss in a row, x0.9 after two up-down oscillations (the count restarts after each change).

The estimator's choices beyond :class:`TrainConfig` (the full batch with least squares before every evaluation,
an epoch-0 evaluation, selection on the validation RMSE in the target's units) are :class:`FitOptions`; its
keyword entry is :func:`neurofuzzy.learn.hybrid.fit_layer`.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

import torch

from neurofuzzy.fuzzy.equations import LearningRates, weighted_loss
from neurofuzzy.fuzzy.gradients import eq17
from neurofuzzy.fuzzy.layer_base import CONSEQUENTS
from neurofuzzy.fuzzy.shared_layer import FuzzyLayer, constrain_, eq17_gradients
from neurofuzzy.learn.least_squares import Prior, jang_step_factor, least_squares_consequents, set_consequents_
from neurofuzzy.learn.optimizers import make_optimizer, optimizer_problem
from neurofuzzy.learn.training_data import TrainingData, TrainingDataError
from neurofuzzy.settings import check_fields, setting

Method = Literal["manual", "autograd", "hybrid"]
METHODS = ("hybrid", "autograd", "manual")
#: The parameter groups of the paper's layer, in order (a gbell or first-order layer adds slopes, coefficients).
GROUPS = ("centres", "widths", "singletons")
#: The Gamma of eq. 14-16 that steps each group with ``method="manual"``.
GAMMA_OF = {"centres": "gamma_a", "widths": "gamma_b", "slopes": "gamma_b", "singletons": "gamma_c",
            "coefficients": "gamma_c"}  # fmt: skip


class NumericalError(FloatingPointError):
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
    optimizer: str = setting("Adam", "torch.optim class, or jang (Jang's normalised step) (autograd: every "
                             "parameter; hybrid: centres and widths)", check=optimizer_problem,
                             **_uses("autograd", "hybrid"))  # fmt: skip
    gamma_a: float = setting(0.05, "eq. 14 rate Gamma_a, centres", "1", minimum=0, **_uses("manual"))
    gamma_b: float = setting(0.02, "eq. 15 rate Gamma_b, widths", "1", minimum=0, **_uses("manual"))
    gamma_c: float = setting(0.5, "eq. 16 rate Gamma_c, singletons", "1", minimum=0, **_uses("manual"))
    step_adaptation: bool = setting(False, "Jang's step-size rule: x1.1 after 4 decreases of the training loss "
                                    "in a row, x0.9 after 2 up-down oscillations",
                                    **_uses("manual", "hybrid"))  # fmt: skip
    patience: int = setting(4, "early stopping: epochs without a better validation loss (0: never)", "epochs",
                            minimum=0)  # fmt: skip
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


#: Rows per forward pass in :func:`evaluate_loss`: its ``(rows, N, M)`` intermediates stay in cache (about 2.8 MB
#: in float64 for the paper's 21 rules; 65,536 rows made them 22 MB and the forward 2-3x slower per row).
FORWARD_CHUNK = 8192


@torch.no_grad()
def evaluate_loss(
    layer: FuzzyLayer, data: TrainingData, chunk: int = 65536, scale: torch.Tensor | None = None
) -> tuple[float, float]:
    """Weighted loss V and unweighted RMSE (the targets' unit: degrees for the robot; each output's error times
    ``scale`` ``(K,)`` when given) of the layer on ``data``, summed in chunks of ``chunk`` rows.

    The outputs of a chunk are computed :data:`FORWARD_CHUNK` rows at a time (each row's output is its own: the
    same values as one pass over the chunk), the sums over the chunk as before."""
    if len(data) == 0:
        return math.nan, math.nan
    loss_sum, sq_sum = 0.0, 0.0
    for start in range(0, len(data), chunk):
        part = data.subset(slice(start, start + chunk))
        x = part.inputs
        y = torch.cat([layer(x[i : i + FORWARD_CHUNK]) for i in range(0, len(x), FORWARD_CHUNK)])
        target = part.targets.to(y)
        loss_sum += float(weighted_loss(y, target, part.weights)) * len(part)
        err = y - target if scale is None else (y - target) * scale.to(y)
        sq_sum += float(err.square().sum())
    return loss_sum / len(data), math.sqrt(sq_sum / (len(data) * layer.n_outputs))


@dataclass(frozen=True)
class FitOptions:
    """How the loop serves the estimator beyond :class:`TrainConfig` (not command-line settings: the defaults
    are the robot's run).

    Attributes:
        manual_optimizer: ``method="manual"`` steps with ``config.optimizer`` at ``config.lr`` (as the other
            methods) instead of SGD with the Gammas.
        prior: where the least-squares ridge pulls the consequents (:data:`~neurofuzzy.learn.least_squares.Prior`).
        solve_before_evaluation: hybrid: solve the consequents again after an epoch's steps, so that the layer
            scored, kept and returned has consequents for its own premise (right for the full batch; with
            ``train.py``'s mini-batches the robot's validation preferred the epoch-start solve alone: bench/README).
        initial_evaluation: score the start as epoch 0 (history, callbacks, best epoch) before any step.
        select_on: keep the epoch with the lowest validation ``"loss"`` (weighted V) or ``"rmse"``.
        keep_last_without_validation: without validation rows keep the last epoch (no early stop), instead of
            selecting on the training loss.
        output_scale: ``(K,)``, multiplies each output's error in the reported RMSEs (the raw target's unit).
    """

    manual_optimizer: bool = False
    prior: Prior = "current"
    solve_before_evaluation: bool = False
    initial_evaluation: bool = False
    select_on: Literal["loss", "rmse"] = "loss"
    keep_last_without_validation: bool = False
    output_scale: torch.Tensor | None = None


def _gradient_source(layer: FuzzyLayer, batch: TrainingData) -> list[torch.Tensor]:
    """Eq. 17 for every parameter group, in the order of the layer's ``named_parameter_groups``: the paper's
    specialised form (:func:`~neurofuzzy.fuzzy.equations.manual_gradients`) for a Gaussian zero-order layer, the
    general one (:func:`~neurofuzzy.fuzzy.gradients.eq17`) otherwise."""
    if layer.membership == "gaussian" and layer.order == 0:
        return list(eq17_gradients(layer, batch.inputs, batch.targets, batch.weights))
    return list(eq17(layer, batch.inputs, batch.targets, batch.weights).values())


class Trainer:
    """Fits any fuzzy layer (per rule or shared terms, Gaussian or gbell, order 0 or 1) to samples.

    After every update (each optimiser step and each least-squares solve) the layer's constraints are applied:
    the width floor, the singletons' output universe, and for shared terms the strong partition
    (:func:`constrain_`).

    Args:
        layer: the layer to train, in place.
        config: a :class:`TrainConfig`.
        callbacks: objects with ``on_epoch_end(epoch, layer, scalars)``, called after every epoch (the
            protocol is :class:`neurofuzzy.learn.callbacks.TrainingCallback`).
        seed: seeds the shuffling of every epoch (with the epoch number), never a global generator.
        options: :class:`FitOptions` (the estimator's; the defaults are the robot's run).
    """

    def __init__(
        self,
        layer: FuzzyLayer,
        config: TrainConfig,
        callbacks: Iterable[Any] = (),
        *,
        seed: int = 0,
        options: FitOptions = FitOptions(),
    ) -> None:
        self.layer, self.config, self.seed, self.options = layer, config, seed, options
        self.callbacks = list(callbacks)
        self.params = {n.removeprefix("term_"): p for n, p in layer.named_parameter_groups().items()}
        self.optimizer = make_optimizer(self.params, *self._optimizer_choice())
        self.state = TrainerState()
        self._fresh = False  # the consequents were solved for the current premise (no step since)
        self._started = False  # this fit's epoch 0 was scored (FitOptions.initial_evaluation)

    def _optimizer_choice(self) -> tuple[str, dict[str, float]]:
        """(optimiser name, lr per group): SGD with the Gammas for manual; ``optimizer`` at ``lr`` otherwise, the
        hybrid's consequents held (lr 0: least squares sets them)."""
        cfg = self.config
        if cfg.method == "manual" and not self.options.manual_optimizer:
            return "SGD", {n: getattr(cfg, GAMMA_OF[n]) for n in self.params}
        held = cfg.method == "hybrid"
        return cfg.optimizer, {n: 0.0 if held and n in CONSEQUENTS else cfg.lr for n in self.params}

    @property
    def _least_squares(self) -> bool:
        return self.config.method == "hybrid"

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
        for p, g in zip(self.params.values(), _gradient_source(layer, batch), strict=True):
            p.grad = g
        return None

    def solve_consequents(self, data: TrainingData) -> None:
        """The hybrid rule's least-squares step: the consequents for the current premise, then the constraints.

        Raises:
            NumericalError: the firing strengths or the solution are not finite.
        """
        layer = self.layer
        try:
            solution = least_squares_consequents(
                layer, data.inputs, data.targets, data.weights, self.config.ridge, self.options.prior
            )
        except FloatingPointError as error:
            raise self._stop(str(error), "singletons") from None
        set_consequents_(layer, *solution)
        constrain_(layer)
        if not all(bool(p.isfinite().all()) for n, p in self.params.items() if n in CONSEQUENTS):
            raise self._stop("the least-squares singletons became non-finite", "singletons")
        self._fresh = True

    # --- one epoch ---------------------------------------------------------------------------------------

    def _rates_of(self, group: str | None) -> tuple[str, ...]:
        """The settings whose step sizes moved ``group`` (every group's for None)."""
        if self.config.method == "manual" and not self.options.manual_optimizer:
            gammas = tuple(dict.fromkeys(GAMMA_OF[n] for n in self.params))
            return (GAMMA_OF[group],) if group else gammas
        if group in CONSEQUENTS and self._least_squares:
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
        names, n = list(self.params), len(params)
        if not math.isfinite(values[-1]):
            raise self._stop(f"the loss became {_non_finite(values[-1])}", None)
        for g, p, sq in zip(names, params, values[:n], strict=True):
            if not math.isfinite(sq) and not bool(p.grad.isfinite().all()):
                raise self._stop(f"the gradient of the {g} became {_non_finite(sq)}", None)
        for g, p, ok in zip(names, params, values[n : 2 * n], strict=True):
            if not ok:
                kind = "nan" if bool(p.isnan().any()) else "inf"
                raise self._stop(f"the {g} became {kind} after an optimiser step", g)
        return values[:n]

    def train_epoch(self, data: TrainingData) -> dict[str, float]:
        """One pass over ``data``: shuffled mini-batches, or (``batch_size`` >= the samples) the whole data as one
        batch in its order, after the hybrid's least-squares solve; returns per-group gradient norms (RMS over
        batches).

        Raises:
            NumericalError: a batch's loss, a gradient or a parameter after a step is not finite.
        """
        cfg, layer = self.config, self.layer
        params = list(self.params.values())
        if self._least_squares and not self._fresh:
            self.solve_consequents(data)
        if cfg.batch_size < len(data):
            generator = torch.Generator().manual_seed(self.seed * 1_000_003 + self.state.global_epoch)
            order = torch.randperm(len(data), generator=generator).to(data.inputs.device)
            # one gather per epoch, then contiguous slices: the same batches as gathering each batch's rows
            shuffled = data.subset(order)
            batches = (shuffled.subset(slice(s, s + cfg.batch_size)) for s in range(0, len(data), cfg.batch_size))
        else:
            batches = iter([data])
        grad_sq = [0.0] * len(params)
        n_batches = 0
        for batch in batches:
            loss = self._write_gradients(batch)
            batch_sq = torch.stack([p.grad.square().sum() for p in params])
            self.optimizer.step()
            self._fresh = False
            finite = within_range(params)  # before the constraints, which would clip an overflow back into range
            constrain_(layer)
            grad_sq = [a + b for a, b in zip(grad_sq, self._check_batch(loss, batch_sq, params, finite), strict=True)]
            n_batches += 1
        return {f"grad_norm/{g}": math.sqrt(v / max(n_batches, 1)) for g, v in zip(self.params, grad_sq, strict=True)}

    def adapt_step_size(self, train_loss: float) -> None:
        """Jang's rule on the training loss: every group's lr becomes its ``base_lr`` times the step scale."""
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

        The layer ends with the parameters of the best validation epoch (without ``val``, or with an empty one:
        of the best training epoch, or with ``keep_last_without_validation`` of the last). May be called again
        (e.g. after adding aggregated data): it continues from ``self.state``.

        Raises:
            NumericalError: a loss, gradient or parameter became non-finite; the layer and the optimiser are then
                mid-epoch and should be discarded (a checkpoint of the last completed epoch is what to resume).
        """
        cfg, st = self.config, self.state
        if len(train) == 0:
            raise TrainingDataError("training data: no sample to fit")
        val = val if val is not None and len(val) else None
        target_epochs = cfg.epochs if epochs is None else epochs
        if self.options.initial_evaluation and st.epoch == 0 and not self._started:
            if self._least_squares:
                self.solve_consequents(train)
            self._end_epoch(train, val, {}, stepped=False)
        self._started = True
        while st.epoch < target_epochs and not st.stopped_early:
            grad_norms = self.train_epoch(train)
            if self._least_squares and self.options.solve_before_evaluation:
                self.solve_consequents(train)
            self._end_epoch(train, val, grad_norms, stepped=True)
        self.restore_best()
        return st

    def _end_epoch(
        self, train: TrainingData, val: TrainingData | None, grad_norms: dict[str, float], stepped: bool
    ) -> None:
        """Score the layer; count the epoch (``stepped``); Jang's rule, the best epoch, early stopping; log."""
        cfg, st, opts = self.config, self.state, self.options
        train_loss, train_rmse = evaluate_loss(self.layer, train, scale=opts.output_scale)
        if val is not None:
            val_loss, val_rmse = evaluate_loss(self.layer, val, scale=opts.output_scale)
        else:
            val_loss, val_rmse = train_loss, train_rmse
        for name, value in (("training", train_loss), ("validation", val_loss)):
            if not math.isfinite(value):
                raise self._stop(f"the {name} loss became {_non_finite(value)}", None)
        if stepped:
            st.epoch += 1
            st.global_epoch += 1
        if cfg.step_adaptation:
            self.adapt_step_size(train_loss)
        score = val_rmse if opts.select_on == "rmse" else val_loss
        if val is None and opts.keep_last_without_validation:
            st.best_epoch = st.global_epoch  # best_parameters stays None: the layer keeps its last epoch
        elif score < st.best_val_loss:
            st.best_val_loss, st.best_epoch, st.epochs_since_best = score, st.global_epoch, 0
            st.best_parameters = {k: v.detach().clone() for k, v in self.layer.state_dict().items()}
        else:
            st.epochs_since_best += 1
            st.stopped_early = bool(cfg.patience) and st.epochs_since_best >= cfg.patience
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

    def restore_best(self) -> None:
        if self.state.best_parameters is not None:
            self.layer.load_state_dict(self.state.best_parameters)

    def new_fit(self) -> None:
        """Start a new fit (e.g. the next aggregation round): fresh epoch count, patience and best-so-far."""
        self.state = TrainerState(
            global_epoch=self.state.global_epoch, step_scale=self.state.step_scale, history=self.state.history
        )
        self._fresh = self._started = False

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
        self._fresh = False
        if optimizer:
            self.optimizer.load_state_dict(state["optimizer"])
            return
        for group in self.optimizer.param_groups:
            group["lr"] = group["base_lr"] * self.state.step_scale


__all__ = [
    "FitOptions",
    "NumericalError",
    "TrainConfig",
    "Trainer",
    "TrainerState",
    "TrainingData",
    "TrainingDataError",
    "evaluate_loss",
    "least_squares_consequents",
    "within_range",
]
