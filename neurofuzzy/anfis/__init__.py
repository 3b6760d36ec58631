"""ANFIS estimators with scikit-learn's API: :class:`ANFISRegressor`, :class:`ANFISClassifier` (rules from a grid
or from clusters, ridge-regularised consequents, early stopping); see docs/estimator.md."""

from neurofuzzy.anfis.classifier import ANFISClassifier
from neurofuzzy.anfis.compat import HAVE_SKLEARN
from neurofuzzy.anfis.regressor import ANFISRegressor

__all__ = ["HAVE_SKLEARN", "ANFISClassifier", "ANFISRegressor"]
