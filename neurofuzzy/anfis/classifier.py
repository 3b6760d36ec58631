"""``ANFISClassifier``: a Takagi–Sugeno classifier (one consequent per class, a softmax over the rule outputs)."""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from torch.nn import functional

from neurofuzzy.anfis.base import ANFISBase, check_scale, torch_threads
from neurofuzzy.anfis.compat import HAVE_SKLEARN, BaseEstimator, ClassifierMixin, check_is_fitted
from neurofuzzy.fuzzy.consequents import regressors
from neurofuzzy.fuzzy.gradients import consequent_parameters
from neurofuzzy.fuzzy.grid import to_raw_units_
from neurofuzzy.fuzzy.shared_layer import FuzzyLayer, constrain_
from neurofuzzy.fuzzy.variables import attach_variables
from neurofuzzy.learn.least_squares import least_squares_consequents, ridge_lambda, set_consequents_


class ANFISClassifier(ANFISBase, ClassifierMixin, BaseEstimator):
    """Takagi–Sugeno fuzzy classifier: rule n gives one score f_nk(x) per class k (order 0: a constant; order 1:
    linear in x), the class scores are z_k = sum_n w_n f_nk(x) and the probabilities softmax(z).

    Training: the consequents start from the ridge least squares on the one-hot classes; then every parameter
    (premise and consequents) follows L-BFGS with a strong-Wolfe line search (no step size to tune) on the
    weighted cross-entropy plus the ridge ``alpha`` on the consequents (the same relative definition as the
    regressor's: lam = alpha x trace(A^T S A) / P / sum S for the initial regressors A), keeping the iteration with
    the lowest validation cross-entropy.

    Args: as :class:`~neurofuzzy.anfis.regressor.ANFISRegressor` (rule base, ``alpha``, validation, threads,
    device), with ``epochs`` the most L-BFGS iterations and ``optimizer`` ``"lbfgs"`` or a ``torch.optim`` class
    name (then ``lr`` is its step).

    Attributes: ``classes_``, ``layer_`` (raw inputs to the class scores z, ``(B, M) -> (B, n_classes)``),
    ``rules_``, ``history_`` (``loss``, ``val_loss``), ``best_epoch_``, ``n_rules_``, ``n_parameters_``,
    ``fit_time_``.
    """

    def __init__(
        self,
        n_terms: int | Sequence[int] | str = "auto",
        membership: str = "gaussian",
        order: int = 1,
        rules: str = "auto",
        n_rules: int | None = None,
        radius: float = 0.5,
        shared_terms: bool = True,
        epochs: int = 100,
        lr: float = 1.0,
        optimizer: str = "lbfgs",
        alpha: float = 1e-3,
        validation_fraction: float = 0.1,
        patience: int | None = 10,
        random_state: int | None = 0,
        n_threads: int | None = None,
        device: str | None = None,
    ) -> None:
        self.n_terms = n_terms
        self.membership = membership
        self.order = order
        self.rules = rules
        self.n_rules = n_rules
        self.radius = radius
        self.shared_terms = shared_terms
        self.epochs = epochs
        self.lr = lr
        self.optimizer = optimizer
        self.alpha = alpha
        self.validation_fraction = validation_fraction
        self.patience = patience
        self.random_state = random_state
        self.n_threads = n_threads
        self.device = device

    def fit(self, X: Any, y: Any, sample_weight: Any = None) -> ANFISClassifier:
        """Fit on ``X`` ``(n_samples, n_features)``, class labels ``y`` ``(n_samples,)`` and optional
        ``sample_weight``; returns self."""
        self._check_common()
        if self.alpha == "auto":
            raise ValueError("alpha='auto' is for ANFISRegressor; give ANFISClassifier a number >= 0")
        if self.optimizer != "lbfgs" and not isinstance(getattr(torch.optim, str(self.optimizer), None), type):
            raise ValueError(f"optimizer must be 'lbfgs' or a torch.optim class name, got {self.optimizer!r}")
        X, y = self._validate(X, y, reset=True, numeric_y=False)
        if HAVE_SKLEARN:
            from sklearn.utils.multiclass import check_classification_targets

            check_classification_targets(y)
        self.classes_, y_index = np.unique(y, return_inverse=True)
        if len(self.classes_) < 2:
            raise ValueError(f"{type(self).__name__} needs at least 2 classes in y, got 1 class "
                             f"({self.classes_[0]!r})")  # fmt: skip
        check_scale(X, None)
        weights = self._sample_weight(sample_weight, len(X))
        start = time.perf_counter()
        with torch_threads(self.n_threads):
            self._fit(X, y_index.reshape(-1), weights)
        self.fit_time_ = time.perf_counter() - start
        return self

    def _fit(self, X: np.ndarray, labels: np.ndarray, weights: np.ndarray | None) -> None:
        tensor = self._tensor
        n_classes = len(self.classes_)
        x_all = torch.tensor(X, **tensor)
        t_all = torch.tensor(labels, dtype=torch.long, device=x_all.device)
        w_all = torch.ones(len(X), **tensor) if weights is None else torch.tensor(weights, **tensor)
        train_idx, val_idx = self._split(len(X))
        x_mean, x_scale = x_all[train_idx].mean(0), x_all[train_idx].std(0, correction=0)
        x_scale = torch.where(x_scale > 0, x_scale, torch.ones_like(x_scale))
        xs = (x_all - x_mean) / x_scale
        xt, tt, wt = xs[train_idx], t_all[train_idx], w_all[train_idx]
        layer = self._build_layer(xt.cpu().numpy(), n_classes)
        onehot = functional.one_hot(tt, n_classes).to(xt)
        set_consequents_(layer, *least_squares_consequents(layer, xt, onehot, wt, float(self.alpha), prior="zero"))
        with torch.no_grad():
            a = regressors(layer.firing_strengths(xt), xt, layer.order) * wt.sqrt().unsqueeze(1)
            lam = ridge_lambda(a, float(self.alpha)) / float(wt.sum()) if self.alpha > 0 else 0.0
        self.alpha_ = float(self.alpha)
        self._warn_if_overparameterised(layer, len(train_idx), float(self.alpha))
        val = (xs[val_idx], t_all[val_idx]) if len(val_idx) else None
        self.history_, self.best_epoch_ = self._train(layer, xt, tt, wt, lam, val)
        to_raw_units_(layer, x_mean, x_scale, torch.zeros(n_classes, **tensor), torch.ones(n_classes, **tensor))
        names = getattr(self, "feature_names_in_", None)
        if names is not None:
            attach_variables(layer, input_names=[str(n) for n in names], universes=layer.variables.universes)
        self._finish(layer, x_all)

    def _train(self, layer: FuzzyLayer, x, t, w, lam: float, val) -> tuple[list[dict[str, float]], int]:
        params = [p for p in layer.parameters() if p.requires_grad]
        consequents = list(consequent_parameters(layer).values())
        if self.optimizer == "lbfgs":
            opt = torch.optim.LBFGS(params, lr=float(self.lr), max_iter=1, history_size=20,
                                    line_search_fn="strong_wolfe")  # fmt: skip
        else:
            opt = getattr(torch.optim, self.optimizer)(params, lr=float(self.lr))
        w_sum = float(w.sum())

        def objective() -> torch.Tensor:
            ce = (functional.cross_entropy(layer(x), t, reduction="none") * w).sum() / w_sum
            return ce + lam * sum(p.square().sum() for p in consequents)

        def closure() -> torch.Tensor:
            opt.zero_grad()
            loss = objective()
            loss.backward()
            return loss

        history, best = [], (math.inf, None, 0)
        for epoch in range(int(self.epochs) + 1):
            with torch.no_grad():
                loss = float(objective())
                record = {"epoch": epoch, "loss": loss}
                if val is not None:
                    record["val_loss"] = float(functional.cross_entropy(layer(val[0]), val[1]))
            if not math.isfinite(loss):
                raise FloatingPointError(f"epoch {epoch}: the loss became {loss} ({self.optimizer} with lr "
                                         f"{self.lr:g} too large?)")  # fmt: skip
            history.append(record)
            score = record.get("val_loss", loss)
            if score < best[0] - 1e-12 or best[1] is None:
                best = (score, copy.deepcopy(layer.state_dict()), epoch)
            if epoch == self.epochs or (self.patience is not None and val is not None
                                        and epoch - best[2] >= self.patience):  # fmt: skip
                break
            opt.step(closure)
            constrain_(layer)
        layer.load_state_dict(best[1])
        return history, best[2]

    def _output_names(self) -> list[str]:
        return [str(c) for c in self.classes_]

    def decision_function(self, X: Any) -> np.ndarray:
        """Class scores z ``(n_samples, n_classes)``; for two classes z_1 - z_0 ``(n_samples,)``."""
        check_is_fitted(self)
        X, _ = self._validate(X, reset=False)
        with torch.no_grad():
            z = self.layer_(torch.tensor(X, dtype=torch.float64)).numpy()
        return z[:, 1] - z[:, 0] if z.shape[1] == 2 else z

    def predict_proba(self, X: Any) -> np.ndarray:
        """Class probabilities softmax(z): ``(n_samples, n_classes)``, columns in the order of ``classes_``."""
        check_is_fitted(self)
        X, _ = self._validate(X, reset=False)
        with torch.no_grad():
            return torch.softmax(self.layer_(torch.tensor(X, dtype=torch.float64)), dim=1).numpy()

    def predict(self, X: Any) -> np.ndarray:
        """The most probable class of each row: ``(n_samples,)``, labels of ``classes_``."""
        proba = self.predict_proba(X)  # checks that the model is fitted before classes_ is read
        return self.classes_[np.argmax(proba, axis=1)]
