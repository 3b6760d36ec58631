"""The estimators' old home: ``from neurofuzzy.estimator import ANFISRegressor`` keeps working (the code lives in
:mod:`neurofuzzy.anfis`)."""

from neurofuzzy.anfis import HAVE_SKLEARN, ANFISClassifier, ANFISRegressor

__all__ = ["HAVE_SKLEARN", "ANFISClassifier", "ANFISRegressor"]
