"""``ANFISRegressor``: a Takagi–Sugeno / ANFIS model for anyone's data, with scikit-learn's estimator API.

    from neurofuzzy import ANFISRegressor
    model = ANFISRegressor(n_terms=2, membership="gbell", order=1).fit(X, y)   # Jang's ANFIS
    y_hat = model.predict(X_new); model.score(X_test, y_test); model.layer_     # the fitted nn.Module

``fit`` builds a grid partition from the data (:func:`neurofuzzy.fuzzy.grid.grid_layer`), trains it on
standardised inputs and targets (so that ``lr`` is in units of each input's standard deviation, whatever the data's
scale) with :func:`neurofuzzy.learn.hybrid.fit_layer`, then rewrites the layer in the data's own units
(:func:`neurofuzzy.fuzzy.grid.to_raw_units_`): ``layer_`` maps raw ``(B, M)`` inputs to raw ``(B, K)`` targets
and exports as it is (``neurofuzzy.export.to_onnx``). scikit-learn is optional: when it is installed the class
is a ``BaseEstimator`` / ``RegressorMixin`` and validates its inputs with scikit-learn's own checks (it passes
``check_estimator``); without it, the same API is provided by a small fallback.
"""

from __future__ import annotations

import inspect
import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from neurofuzzy.devices import device_problem
from neurofuzzy.fuzzy.grid import grid_layer, to_raw_units_
from neurofuzzy.fuzzy.memberships import check_membership
from neurofuzzy.fuzzy.variables import attach_variables
from neurofuzzy.learn.hybrid import METHODS, fit_layer

try:  # scikit-learn is optional
    from sklearn.base import BaseEstimator, RegressorMixin
    from sklearn.utils.validation import check_is_fitted, validate_data

    HAVE_SKLEARN = True
except ImportError:  # pragma: no cover - exercised in a subprocess by the tests
    HAVE_SKLEARN = False

    class BaseEstimator:  # type: ignore[no-redef]
        """get_params / set_params from the constructor's signature, as scikit-learn's BaseEstimator."""

        @classmethod
        def _get_param_names(cls) -> list[str]:
            sig = inspect.signature(cls.__init__)
            return sorted(p.name for p in sig.parameters.values() if p.name != "self")

        def get_params(self, deep: bool = True) -> dict[str, Any]:
            return {name: getattr(self, name) for name in self._get_param_names()}

        def set_params(self, **params: Any):
            valid = self._get_param_names()
            for key, value in params.items():
                if key not in valid:
                    raise ValueError(f"invalid parameter {key!r} for {type(self).__name__}; valid: {valid}")
                setattr(self, key, value)
            return self

        def __repr__(self) -> str:
            args = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
            return f"{type(self).__name__}({args})"

    class RegressorMixin:  # type: ignore[no-redef]
        def score(self, X, y, sample_weight=None) -> float:
            """Coefficient of determination R^2 of ``predict(X)`` against y (averaged over outputs)."""
            y = _to_numpy(y).astype(np.float64)
            pred = self.predict(X).reshape(y.shape)
            w = np.ones(len(y)) if sample_weight is None else np.asarray(sample_weight, dtype=np.float64)
            y2, p2 = y.reshape(len(y), -1), pred.reshape(len(y), -1)
            mean = np.average(y2, axis=0, weights=w)
            ss_res = (w[:, None] * (y2 - p2) ** 2).sum(axis=0)
            ss_tot = (w[:, None] * (y2 - mean) ** 2).sum(axis=0)
            return float(np.mean(np.where(ss_tot > 0, 1 - ss_res / np.where(ss_tot > 0, ss_tot, 1), 0.0)))

    def check_is_fitted(estimator) -> None:  # type: ignore[no-redef]
        if not hasattr(estimator, "layer_"):
            raise AttributeError(f"this {type(estimator).__name__} is not fitted yet; call fit first")


def _to_numpy(a: Any) -> Any:
    if isinstance(a, torch.Tensor):
        return a.detach().cpu().numpy()
    return a


def _validate_fallback(X: Any, y: Any = None) -> tuple[np.ndarray, np.ndarray | None]:
    X = np.asarray(_to_numpy(X), dtype=np.float64)
    if X.ndim != 2 or X.shape[0] < 1 or X.shape[1] < 1:
        raise ValueError(f"expected X of shape (n_samples, n_features) with both >= 1, got {X.shape}")
    if not np.isfinite(X).all():
        raise ValueError("X contains NaN or infinity")
    if y is None:
        return X, None
    y = np.asarray(_to_numpy(y), dtype=np.float64)
    if y.ndim not in (1, 2) or y.shape[0] != X.shape[0]:
        raise ValueError(f"y must have shape ({X.shape[0]},) or ({X.shape[0]}, K), got {y.shape}")
    if not np.isfinite(y).all():
        raise ValueError("y contains NaN or infinity")
    return X, y


class ANFISRegressor(RegressorMixin, BaseEstimator):
    """Takagi–Sugeno fuzzy regressor on a grid partition of the inputs (ANFIS with ``order=1``).

    Args:
        n_terms: terms per input (an int, or one per input); the grid has prod(n_terms) rules.
        membership: ``"gaussian"`` or ``"gbell"``.
        order: 0 (singleton consequents) or 1 (linear consequents, Jang's ANFIS).
        shared_terms: rules share each input's terms (a grid partition, 2 sum T premise parameters, 3 sum T for
            gbell); ``False``: every rule owns copies of its cell's terms (the paper's per-rule layout).
        method: ``"hybrid"`` (least-squares consequents + premise step, Jang), ``"autograd"`` or ``"manual"``
            (eq. 17) gradients for every parameter.
        epochs: full-batch epochs.
        lr: step size of the premise (hybrid) or of every parameter, in standardised units.
        optimizer: ``"Adam"`` (default), any other ``torch.optim`` class name, or ``"jang"`` (Jang's
            normalised step of length ``lr``).
        step_adaptation: Jang's x1.1 / x0.9 step-size rule on the training error.
        validation_fraction: share of the rows held out (chosen with ``seed``) to pick the best epoch, as
            MATLAB's checking data; 0 keeps the last epoch.
        seed: for the validation split.
        device: torch device to fit on (``None``: CPU); ``layer_`` ends on CPU either way.

    Attributes:
        layer_: the fitted :class:`~neurofuzzy.fuzzy.layer.TSFuzzyLayer` or
            :class:`~neurofuzzy.fuzzy.shared_layer.SharedTermLayer`, float64, in the data's units.
        history_: per epoch ``loss`` (V on standardised targets), ``rmse`` and ``val_rmse`` in the target's unit.
        best_epoch_, n_features_in_, fit_time_ (seconds), feature_ranges_ (``[(min, max)]`` of each input on the
        training rows: the universes for :func:`neurofuzzy.export.fis.write_layer_fis`).
    """

    def __init__(
        self,
        n_terms: int | Sequence[int] = 2,
        membership: str = "gaussian",
        order: int = 1,
        shared_terms: bool = True,
        method: str = "hybrid",
        epochs: int = 100,
        lr: float = 0.01,
        optimizer: str = "Adam",
        step_adaptation: bool = False,
        validation_fraction: float = 0.0,
        seed: int = 0,
        device: str | None = None,
    ) -> None:
        self.n_terms = n_terms
        self.membership = membership
        self.order = order
        self.shared_terms = shared_terms
        self.method = method
        self.epochs = epochs
        self.lr = lr
        self.optimizer = optimizer
        self.step_adaptation = step_adaptation
        self.validation_fraction = validation_fraction
        self.seed = seed
        self.device = device

    def _validate(self, X: Any, y: Any = None, reset: bool = True):
        """X (and y when fitting, ``reset=True``) as float64 arrays, checked; n_features_in_ set or compared."""
        X, y = _to_numpy(X), _to_numpy(y)
        if HAVE_SKLEARN:
            if not reset:
                return validate_data(self, X, reset=False, dtype=np.float64), None
            return validate_data(self, X, y, reset=True, dtype=np.float64, y_numeric=True, multi_output=True)
        if reset and y is None:
            raise ValueError(f"{type(self).__name__} requires y to be passed, but the target y is None")
        X, y = _validate_fallback(X, y)
        if reset:
            self.n_features_in_ = X.shape[1]
        elif X.shape[1] != self.n_features_in_:
            raise ValueError(f"X has {X.shape[1]} features, but {type(self).__name__} is expecting "
                             f"{self.n_features_in_} features as input.")  # fmt: skip
        return X, y

    def _check_parameters(self) -> None:
        check_membership(self.membership)
        if self.order not in (0, 1):
            raise ValueError(f"order must be 0 or 1, got {self.order!r}")
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        if not (isinstance(self.epochs, int | np.integer) and self.epochs >= 0):
            raise ValueError(f"epochs must be an int >= 0, got {self.epochs!r}")
        if not 0.0 <= self.validation_fraction < 1.0:
            raise ValueError(f"validation_fraction must lie in [0, 1), got {self.validation_fraction!r}")
        if not (isinstance(self.lr, int | float | np.floating) and math.isfinite(self.lr) and self.lr > 0):
            raise ValueError(f"lr must be a finite number > 0, got {self.lr!r}")
        if self.device is not None and (problem := device_problem(str(self.device))) is not None:
            raise ValueError(f"device: {problem}")

    def fit(self, X: Any, y: Any) -> ANFISRegressor:
        """Fit on ``X`` ``(n_samples, n_features)`` and ``y`` ``(n_samples,)`` or ``(n_samples, K)``; returns self."""
        self._check_parameters()
        X, y = self._validate(X, y, reset=True)
        start = time.perf_counter()
        y2 = y.reshape(len(y), -1)
        device = torch.device(self.device) if self.device is not None else torch.device("cpu")
        tensor = {"dtype": torch.float64, "device": device}
        x_all, y_all = torch.tensor(X, **tensor), torch.tensor(y2, **tensor)
        n_val = min(int(round(self.validation_fraction * len(X))), len(X) - 1) if len(X) > 2 else 0
        order = np.random.default_rng(self.seed).permutation(len(X))
        train_idx, val_idx = np.sort(order[n_val:]), np.sort(order[:n_val])
        x_train, y_train = x_all[train_idx], y_all[train_idx]
        x_mean, x_scale = x_train.mean(0), x_train.std(0, correction=0)
        y_mean, y_scale = y_train.mean(0), y_train.std(0, correction=0)
        x_scale = torch.where(x_scale > 0, x_scale, torch.ones_like(x_scale))
        y_scale = torch.where(y_scale > 0, y_scale, torch.ones_like(y_scale))

        def standard(x, yy):
            return (x - x_mean) / x_scale, (yy - y_mean) / y_scale

        xs, ys = standard(x_train, y_train)
        xv, yv = standard(x_all[val_idx], y_all[val_idx]) if n_val else (None, None)
        layer = grid_layer(
            xs.amin(0).tolist(), xs.amax(0).tolist(), self.n_terms, y2.shape[1],
            membership=self.membership, order=self.order, shared_terms=self.shared_terms, width_floor=1e-3, **tensor,
        )  # fmt: skip
        result = fit_layer(
            layer, xs, ys, method=self.method, epochs=int(self.epochs), optimizer=self.optimizer, lr=float(self.lr),
            step_adaptation=self.step_adaptation, x_val=xv, y_val=yv, target_scale=y_scale,
        )  # fmt: skip
        to_raw_units_(layer, x_mean, x_scale, y_mean, y_scale)
        self.layer_ = layer.cpu().eval()
        names = getattr(self, "feature_names_in_", None)  # scikit-learn sets it for a DataFrame X
        if names is not None:
            attach_variables(self.layer_, input_names=[str(n) for n in names], universes=layer.variables.universes)
        self.history_ = result.history
        self.best_epoch_ = result.best_epoch
        lows, highs = x_train.amin(0).tolist(), x_train.amax(0).tolist()
        self.feature_ranges_ = list(zip(lows, highs, strict=True))
        self.fit_time_ = time.perf_counter() - start
        self._y_ndim = y.ndim
        return self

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
