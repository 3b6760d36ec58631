"""``ANFISRegressor``: a Takagi–Sugeno / ANFIS regressor for anyone's data, with scikit-learn's estimator API."""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from neurofuzzy.anfis.base import ALPHA_GRID, ANFISBase, check_scale, torch_threads
from neurofuzzy.anfis.compat import BaseEstimator, RegressorMixin, check_is_fitted
from neurofuzzy.fuzzy.grid import to_raw_units_
from neurofuzzy.fuzzy.variables import attach_variables
from neurofuzzy.learn.hybrid import fit_layer, rmse
from neurofuzzy.learn.least_squares import least_squares_consequents, set_consequents_
from neurofuzzy.learn.training import METHODS


class ANFISRegressor(ANFISBase, RegressorMixin, BaseEstimator):
    """Takagi–Sugeno fuzzy regressor (ANFIS with ``order=1``) whose defaults need no tuning.

    Args:
        n_terms: terms per input of the grid (an int, or one per input; ``"auto"``: 6 for one or two inputs, 3 for
            three, 2 from four on); the grid has prod(n_terms) rules.
        membership: ``"gbell"`` (Jang's) or ``"gaussian"``.
        order: 0 (singleton consequents) or 1 (linear consequents, Jang's ANFIS).
        rules: ``"auto"`` (the grid while it has at most 64 rules and no more parameters than training rows,
            else FCM clusters), ``"grid"``, ``"subtractive"`` (Chiu; ``radius`` sets the count, ``n_rules`` caps
            it), ``"fcm"`` or ``"kmeans"`` (``n_rules`` clusters, 3 when None; kmeans needs scikit-learn).
            Cluster rules own their terms.
        n_rules: number of clusters (fcm, kmeans) or the most (subtractive); unused by the grid.
        radius: subtractive clustering's range of influence, a share of each input's range.
        shared_terms: grid rules share each input's terms (``False``: each rule owns copies); clusters: unused.
        method: ``"hybrid"`` (least-squares consequents + premise step, Jang), ``"autograd"`` or ``"manual"``
            (eq. 17) gradients for every parameter.
        epochs: most full-batch epochs (early stopping on the validation rows usually ends sooner).
        lr: initial premise step (hybrid) or step of every parameter, in standardised units; with the default
            ``optimizer="jang"`` and ``step_adaptation`` the step adapts by itself.
        optimizer: ``"jang"`` (Jang's normalised step of length ``lr``) or a ``torch.optim`` class name.
        step_adaptation: Jang's x1.1 / x0.9 step-size rule on the training error.
        alpha: ridge of the consequents' least squares (hybrid), towards zero, relative to the mean squared column
            norm of the regressors (:mod:`neurofuzzy.learn.least_squares`); ``"auto"``: chosen on the
            validation rows among 1e-6 ... 1 for the initial premise.
        validation_fraction: share of the rows held out (chosen with ``random_state``) for early stopping and the
            best epoch (MATLAB's checking data); 0 keeps the last epoch. The consequents are solved again on all
            rows at the end.
        patience: epochs without a lower validation error before stopping (None: run every epoch).
        random_state: seed of the validation split and of the clustering.
        n_threads: torch threads during fit (None: leave torch's setting; 1 is fastest for small data).
        device: torch device to fit on (``None``: CPU); ``layer_`` ends on CPU either way.

    Attributes:
        layer_: the fitted layer, float64, in the data's units (exports as it is).
        rules_: each rule's terms, consequents and share of the training rows (see ``prune``).
        history_, best_epoch_, alpha_ (the ridge used), n_rules_, n_parameters_, n_features_in_, fit_time_,
        feature_ranges_ (``[(min, max)]`` per input on the training rows).
    """

    def __init__(
        self,
        n_terms: int | Sequence[int] | str = "auto",
        membership: str = "gbell",
        order: int = 1,
        rules: str = "auto",
        n_rules: int | None = None,
        radius: float = 0.5,
        shared_terms: bool = True,
        method: str = "hybrid",
        epochs: int = 500,
        lr: float = 0.01,
        optimizer: str = "jang",
        step_adaptation: bool = True,
        alpha: float | str = "auto",
        validation_fraction: float = 0.1,
        patience: int | None = 100,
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
        self.method = method
        self.epochs = epochs
        self.lr = lr
        self.optimizer = optimizer
        self.step_adaptation = step_adaptation
        self.alpha = alpha
        self.validation_fraction = validation_fraction
        self.patience = patience
        self.random_state = random_state
        self.n_threads = n_threads
        self.device = device

    def fit(self, X: Any, y: Any, sample_weight: Any = None) -> ANFISRegressor:
        """Fit on ``X`` ``(n_samples, n_features)``, ``y`` ``(n_samples,)`` or ``(n_samples, K)`` and optional
        ``sample_weight`` ``(n_samples,)``; returns self.

        Raises:
            ScaleError (a ValueError): inputs beyond +-1e6 or targets whose squared errors overflow (refused,
                never rescaled silently).
        """
        self._check_common()
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        X, y = self._validate(X, y, reset=True)
        check_scale(X, y)
        weights = self._sample_weight(sample_weight, len(X))
        start = time.perf_counter()
        with torch_threads(self.n_threads):
            self._fit(X, y.reshape(len(y), -1), weights)
        self._y_ndim = y.ndim
        self.fit_time_ = time.perf_counter() - start
        return self

    def _fit(self, X: np.ndarray, y2: np.ndarray, weights: np.ndarray | None) -> None:
        tensor = self._tensor
        x_all, y_all = torch.tensor(X, **tensor), torch.tensor(y2, **tensor)
        w_all = None if weights is None else torch.tensor(weights, **tensor)
        train_idx, val_idx = self._split(len(X))
        x_mean, x_scale = x_all[train_idx].mean(0), x_all[train_idx].std(0, correction=0)
        y_mean, y_scale = y_all[train_idx].mean(0), y_all[train_idx].std(0, correction=0)
        x_scale = torch.where(x_scale > 0, x_scale, torch.ones_like(x_scale))
        y_scale = torch.where(y_scale > 0, y_scale, torch.ones_like(y_scale))
        xs, ys = (x_all - x_mean) / x_scale, (y_all - y_mean) / y_scale
        xt, yt = xs[train_idx], ys[train_idx]
        wt = None if w_all is None else w_all[train_idx]
        xv, yv = (xs[val_idx], ys[val_idx]) if len(val_idx) else (None, None)
        layer = self._build_layer(xt.cpu().numpy(), y2.shape[1])
        alpha = self._choose_alpha(layer, xt, yt, wt, xv, yv)
        self.alpha_ = alpha
        self._warn_if_overparameterised(layer, len(train_idx), alpha)
        result = fit_layer(
            layer, xt, yt, method=self.method, epochs=int(self.epochs), optimizer=self.optimizer, lr=float(self.lr),
            step_adaptation=bool(self.step_adaptation), weights=wt, x_val=xv, y_val=yv, ridge=alpha, prior="zero",
            patience=self.patience if xv is not None else None, target_scale=y_scale,
        )  # fmt: skip
        if self.method == "hybrid" and xv is not None:  # the chosen premise, consequents from every row
            set_consequents_(layer, *least_squares_consequents(layer, xs, ys, w_all, alpha, prior="zero"))
        to_raw_units_(layer, x_mean, x_scale, y_mean, y_scale)
        names = getattr(self, "feature_names_in_", None)  # scikit-learn sets it for a DataFrame X
        if names is not None:
            attach_variables(layer, input_names=[str(n) for n in names], universes=layer.variables.universes)
        self.history_ = result.history
        self.best_epoch_ = result.best_epoch
        self._finish(layer, x_all)

    def _choose_alpha(self, layer, xt, yt, wt, xv, yv) -> float:
        """``alpha`` as given, or (``"auto"``) the one of ALPHA_GRID with the lowest validation RMSE for the initial
        premise (without validation rows: 1e-4)."""
        if self.alpha != "auto":
            return float(self.alpha)
        if xv is None or self.method != "hybrid":
            return 1e-4
        scores = []
        for a in ALPHA_GRID:
            set_consequents_(layer, *least_squares_consequents(layer, xt, yt, wt, a, prior="zero"))
            scores.append(rmse(layer, xv, yv))
        return float(ALPHA_GRID[int(np.argmin(scores))])

    def predict(self, X: Any) -> np.ndarray:
        """Predictions for ``X`` ``(n_samples, n_features)`` (numpy or torch): ``(n_samples,)`` numpy array, or
        ``(n_samples, K)`` when fitted on a 2-D y."""
        check_is_fitted(self)
        X, _ = self._validate(X, reset=False)
        with torch.no_grad():
            y = self.layer_(torch.tensor(X, dtype=torch.float64)).numpy()
        return y[:, 0] if self._y_ndim == 1 else y

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        tags.target_tags.single_output = True
        return tags
