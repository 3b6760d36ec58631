"""scikit-learn's base classes and checks when it is installed, a small fallback with the same API when not."""

from __future__ import annotations

import inspect
from typing import Any

import numpy as np
import torch

try:  # scikit-learn is optional
    from sklearn.base import BaseEstimator, ClassifierMixin, RegressorMixin
    from sklearn.utils.validation import check_is_fitted, validate_data

    HAVE_SKLEARN = True
except ImportError:  # pragma: no cover - exercised in a subprocess by the tests
    HAVE_SKLEARN = False
    validate_data = None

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
            y = np.asarray(to_numpy(y), dtype=np.float64)
            pred = self.predict(X).reshape(y.shape)
            w = np.ones(len(y)) if sample_weight is None else np.asarray(sample_weight, dtype=np.float64)
            y2, p2 = y.reshape(len(y), -1), pred.reshape(len(y), -1)
            mean = np.average(y2, axis=0, weights=w)
            ss_res = (w[:, None] * (y2 - p2) ** 2).sum(axis=0)
            ss_tot = (w[:, None] * (y2 - mean) ** 2).sum(axis=0)
            return float(np.mean(np.where(ss_tot > 0, 1 - ss_res / np.where(ss_tot > 0, ss_tot, 1), 0.0)))

    class ClassifierMixin:  # type: ignore[no-redef]
        def score(self, X, y, sample_weight=None) -> float:
            """Accuracy of ``predict(X)`` (weighted by ``sample_weight``)."""
            y = np.asarray(to_numpy(y))
            hit = (self.predict(X) == y).astype(np.float64)
            return float(np.average(hit, weights=sample_weight))

    def check_is_fitted(estimator) -> None:  # type: ignore[no-redef]
        if not hasattr(estimator, "layer_"):
            raise AttributeError(f"this {type(estimator).__name__} is not fitted yet; call fit first")


def to_numpy(a: Any) -> Any:
    if isinstance(a, torch.Tensor):
        return a.detach().cpu().numpy()
    return a


def validate_fallback(X: Any, y: Any = None, numeric_y: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    """X as float64 ``(n, M)`` and y ``(n,)`` / ``(n, K)``, checked, without scikit-learn."""
    X = np.asarray(to_numpy(X), dtype=np.float64)
    if X.ndim != 2 or X.shape[0] < 1 or X.shape[1] < 1:
        raise ValueError(f"expected X of shape (n_samples, n_features) with both >= 1, got {X.shape}")
    if not np.isfinite(X).all():
        raise ValueError("X contains NaN or infinity")
    if y is None:
        return X, None
    y = np.asarray(to_numpy(y), dtype=np.float64 if numeric_y else None)
    if y.ndim not in (1, 2) or y.shape[0] != X.shape[0]:
        raise ValueError(f"y must have shape ({X.shape[0]},) or ({X.shape[0]}, K), got {y.shape}")
    if numeric_y and not np.isfinite(y).all():
        raise ValueError("y contains NaN or infinity")
    return X, y
