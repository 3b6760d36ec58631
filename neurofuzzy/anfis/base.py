"""What the regressor and the classifier share: parameter checks, input validation, the scale checks, the
standardisation, the rule base (grid or clusters), the over-parameterisation warning, ``rules_`` and ``prune``."""

from __future__ import annotations

import contextlib
import math
import numbers
import warnings
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
import torch

from neurofuzzy.anfis.clustering import CLUSTERINGS, cluster_layer, fuzzy_c_means, kmeans, subtractive_clustering
from neurofuzzy.anfis.compat import HAVE_SKLEARN, check_is_fitted, to_numpy, validate_data, validate_fallback
from neurofuzzy.anfis.rules import firing_summary, keep_rules, rule_table
from neurofuzzy.devices import device_problem
from neurofuzzy.fuzzy.grid import grid_layer
from neurofuzzy.fuzzy.layer import INPUT_LIMIT
from neurofuzzy.fuzzy.memberships import check_membership
from neurofuzzy.fuzzy.shared_layer import FuzzyLayer

RULES = ("auto", "grid", *CLUSTERINGS)
#: rules="auto" keeps the grid up to this many rules (Jang's Mackey-Glass grid has 16) and clusters beyond.
AUTO_GRID_MAX = 64
#: Clusters of rules="auto" (FCM) and of "fcm" / "kmeans" when ``n_rules`` is None.
DEFAULT_CLUSTERS = 3
#: Smallest width of a cluster's term, in standard deviations of its input.
CLUSTER_WIDTH_FLOOR = 0.1
ALPHA_GRID = (1e-10, 1e-8, 1e-6, 1e-4, 1e-3, 1e-2, 1e-1, 1.0)


class ScaleError(ValueError):
    """Inputs or targets whose scale would make the fit non-finite or meaningless (refused, not rescaled)."""


def _is_int(v: Any) -> bool:
    return isinstance(v, numbers.Integral) and not isinstance(v, bool)


def auto_terms(n_inputs: int) -> int:
    """``n_terms="auto"``: the most terms per input, at most 6, whose grid has at most 36 rules, and at least 2
    (6 x 6 for two inputs, 3 for three, 2 from four on: Jang's 16-rule Mackey-Glass grid)."""
    t = 6
    while t > 2 and t**n_inputs > 36:
        t -= 1
    return t


def term_counts(n_terms: Any, n_inputs: int) -> list[int]:
    """``n_terms`` as one count per input; TypeError for a non-integer, ValueError for a wrong length or < 1."""
    if isinstance(n_terms, str) and n_terms == "auto":
        return [auto_terms(n_inputs)] * n_inputs
    if _is_int(n_terms):
        counts = [int(n_terms)] * n_inputs
    elif isinstance(n_terms, Sequence | np.ndarray) and not isinstance(n_terms, str):
        if not all(_is_int(t) for t in n_terms):
            raise TypeError(f"n_terms must be an int or a sequence of ints, got {n_terms!r}")
        counts = [int(t) for t in n_terms]
        if len(counts) != n_inputs:
            raise ValueError(f"n_terms has {len(counts)} entries but X has {n_inputs} columns: give one int, or "
                             f"one count per column")  # fmt: skip
    else:
        raise TypeError(f"n_terms must be 'auto', an int or a sequence of ints (one per column), got {n_terms!r}")
    if min(counts) < 1:
        raise ValueError(f"n_terms must be >= 1 for every input, got {n_terms!r}")
    return counts


@contextlib.contextmanager
def torch_threads(n: int | None) -> Iterator[None]:
    """``torch.set_num_threads(n)`` for the block (None: leave it), restored after."""
    if n is None:
        yield
        return
    old = torch.get_num_threads()
    torch.set_num_threads(int(n))
    try:
        yield
    finally:
        torch.set_num_threads(old)


def check_scale(X: np.ndarray, y: np.ndarray | None) -> None:
    """Refuse (:class:`ScaleError`) inputs the layer would clip (|x| > INPUT_LIMIT) and targets whose spread
    overflows float64 in the squared errors; the message names the column and a remedy."""
    big = np.abs(X).max(0)
    if (big > INPUT_LIMIT).any():
        j = int(np.argmax(big))
        raise ScaleError(f"X column {j} reaches {big[j]:.3g} in magnitude, but the fuzzy layer clips inputs to "
                         f"+-{INPUT_LIMIT:g}: divide X by a power of ten (or put a StandardScaler before the "
                         f"estimator in a Pipeline)")  # fmt: skip
    if y is None:
        return
    with np.errstate(over="ignore", invalid="ignore"):
        spread = np.float64(np.abs(y - y.mean(0)).max()) if y.size else np.float64(0.0)
        ok = bool(np.isfinite(spread) and np.isfinite(spread * spread * max(len(y), 1)))
    if not ok:
        raise ScaleError(f"y reaches {np.abs(y).max():.3g}: its squared errors overflow float64; divide y by a "
                         f"power of ten")  # fmt: skip


class ANFISBase:
    """Shared machinery; subclasses set ``_n_outputs_for(y)`` and ``fit``."""

    # --- parameters ------------------------------------------------------------------------------------------

    def _check_common(self) -> None:
        check_membership(self.membership)
        if self.order not in (0, 1):
            raise ValueError(f"order must be 0 or 1, got {self.order!r}")
        if self.rules not in RULES:
            raise ValueError(f"rules must be one of {RULES}, got {self.rules!r}")
        if self.n_rules is not None and not (_is_int(self.n_rules) and self.n_rules >= 1):
            raise ValueError(f"n_rules must be None or an int >= 1, got {self.n_rules!r}")
        if not (isinstance(self.radius, numbers.Real) and 0 < self.radius <= 10):
            raise ValueError(f"radius must be a number in (0, 10], got {self.radius!r}")
        if not (_is_int(self.epochs) and self.epochs >= 0):
            raise ValueError(f"epochs must be an int >= 0, got {self.epochs!r}")
        if not (isinstance(self.validation_fraction, numbers.Real) and 0.0 <= self.validation_fraction < 1.0):
            raise ValueError(f"validation_fraction must lie in [0, 1), got {self.validation_fraction!r}")
        if not (isinstance(self.lr, numbers.Real) and math.isfinite(self.lr) and self.lr > 0):
            raise ValueError(f"lr must be a finite number > 0, got {self.lr!r}")
        alpha = self.alpha
        if not (alpha == "auto" or (isinstance(alpha, numbers.Real) and math.isfinite(alpha) and alpha >= 0)):
            raise ValueError(f"alpha must be a finite number >= 0 or 'auto', got {alpha!r}")
        if self.patience is not None and not (_is_int(self.patience) and self.patience >= 1):
            raise ValueError(f"patience must be None or an int >= 1, got {self.patience!r}")
        if self.n_threads is not None and not (_is_int(self.n_threads) and self.n_threads >= 1):
            raise ValueError(f"n_threads must be None or an int >= 1, got {self.n_threads!r}")
        if self.device is not None and (problem := device_problem(str(self.device))) is not None:
            raise ValueError(f"device: {problem}")

    # --- data -----------------------------------------------------------------------------------------------

    def _validate(self, X: Any, y: Any = None, reset: bool = True, numeric_y: bool = True):
        """X (and y when fitting, ``reset=True``) as arrays, checked; n_features_in_ set or compared."""
        X, y = to_numpy(X), to_numpy(y)
        if HAVE_SKLEARN:
            if not reset:
                return validate_data(self, X, reset=False, dtype=np.float64), None
            return validate_data(self, X, y, reset=True, dtype=np.float64, y_numeric=numeric_y,
                                 multi_output=numeric_y)  # fmt: skip
        if reset and y is None:
            raise ValueError(f"{type(self).__name__} requires y to be passed, but the target y is None")
        X, y = validate_fallback(X, y, numeric_y)
        if reset:
            self.n_features_in_ = X.shape[1]
        elif X.shape[1] != self.n_features_in_:
            raise ValueError(f"X has {X.shape[1]} features, but {type(self).__name__} is expecting "
                             f"{self.n_features_in_} features as input.")  # fmt: skip
        return X, y

    def _sample_weight(self, sample_weight: Any, n: int) -> np.ndarray | None:
        if sample_weight is None:
            return None
        w = np.asarray(to_numpy(sample_weight), dtype=np.float64).reshape(-1)
        if w.shape != (n,):
            raise ValueError(f"sample_weight must have shape ({n},), got {np.shape(sample_weight)}")
        if not np.isfinite(w).all() or (w < 0).any():
            raise ValueError("sample_weight must be finite and >= 0")
        if not w.sum() > 0:
            raise ValueError("sample_weight: every weight is zero, no row to fit")
        return w

    def _split(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Training and validation row indices (``validation_fraction`` of at least 10 rows, else none)."""
        n_val = int(round(self.validation_fraction * n)) if n >= 10 else 0
        n_val = min(n_val, n - 2)
        order = np.random.default_rng(self.random_state).permutation(n)
        return np.sort(order[n_val:]), np.sort(order[:n_val])

    @property
    def _tensor(self) -> dict[str, Any]:
        device = torch.device(self.device) if self.device is not None else torch.device("cpu")
        return {"dtype": torch.float64, "device": device}

    # --- the rule base --------------------------------------------------------------------------------------

    def grid_parameters(self, n_inputs: int, n_outputs: int) -> int:
        """Parameters of the grid that ``n_terms`` makes (premise + consequents)."""
        counts = term_counts(self.n_terms, n_inputs)
        per_term = 3 if self.membership == "gbell" else 2
        premise = per_term * (sum(counts) if self.shared_terms else math.prod(counts) * n_inputs)
        return premise + math.prod(counts) * n_outputs * (1 + n_inputs * self.order)

    def rule_kind(self, n_inputs: int, n_outputs: int = 1, n_rows: int | None = None) -> str:
        """``"grid"`` or the clustering that ``rules`` means: ``"auto"`` keeps the grid while it has at most
        :data:`AUTO_GRID_MAX` rules and (given ``n_rows``) no more parameters than training rows, else FCM."""
        counts = term_counts(self.n_terms, n_inputs)
        if self.rules == "grid":
            return "grid"
        if self.rules == "auto":
            small = math.prod(counts) <= AUTO_GRID_MAX
            if small and (n_rows is None or self.grid_parameters(n_inputs, n_outputs) <= n_rows):
                return "grid"
            return "fcm"
        return self.rules

    def _build_layer(self, xs: np.ndarray, n_outputs: int) -> FuzzyLayer:
        """The initial layer on standardised rows ``xs`` ``(B, M)``: a grid of n_terms, or one rule per cluster."""
        kind = self.rule_kind(xs.shape[1], n_outputs, len(xs))
        tensor = self._tensor
        if kind == "grid":
            lows, highs = xs.min(0).tolist(), xs.max(0).tolist()
            return grid_layer(lows, highs, term_counts(self.n_terms, xs.shape[1]), n_outputs,
                              membership=self.membership, order=self.order, shared_terms=self.shared_terms,
                              width_floor=1e-3, **tensor)  # fmt: skip
        n = DEFAULT_CLUSTERS if self.n_rules is None else int(self.n_rules)
        if kind == "subtractive":
            centres, widths = subtractive_clustering(xs, radius=float(self.radius), max_clusters=self.n_rules)
        elif kind == "fcm":
            centres, widths, _ = fuzzy_c_means(xs, n, random_state=self.random_state)
        else:
            centres, widths = kmeans(xs, n, random_state=self.random_state)
        widths = np.maximum(widths, CLUSTER_WIDTH_FLOOR)
        universes = [
            (float(a), float(b) if b > a else float(a) + 1.0) for a, b in zip(xs.min(0), xs.max(0), strict=True)
        ]
        return cluster_layer(centres, widths, n_outputs, membership=self.membership, order=self.order,
                             width_floor=1e-3, universes=universes, **tensor)  # fmt: skip

    def _warn_if_overparameterised(self, layer: FuzzyLayer, n_rows: int, alpha: float) -> None:
        n_params = sum(p.numel() for p in layer.parameters())
        self.n_parameters_ = n_params
        if alpha == 0 and n_params > n_rows:
            warnings.warn(f"{type(self).__name__}: {n_params} parameters ({layer.n_rules} rules) for {n_rows} "
                          f"training rows without regularisation (alpha=0): the fit will interpolate the training "
                          f"rows; set alpha > 0, fewer rules (n_rules, rules='fcm') or order=0",
                          UserWarning, stacklevel=3)  # fmt: skip

    def _finish(self, layer: FuzzyLayer, x_train_raw: torch.Tensor) -> None:
        """Keep the raw-unit layer, refuse a non-finite one, record names, ranges and each rule's firing."""
        bad = [name for name, p in layer.named_parameters() if not bool(p.isfinite().all())]
        if bad:
            raise FloatingPointError(f"the fitted {', '.join(bad)} are not finite (a step size far too large, or "
                                     f"data at the edge of float64)")  # fmt: skip
        self.layer_ = layer.cpu().eval()
        self.max_firing_, self.rule_share_ = firing_summary(self.layer_, x_train_raw.cpu())
        lows, highs = x_train_raw.amin(0).tolist(), x_train_raw.amax(0).tolist()
        self.feature_ranges_ = list(zip(lows, highs, strict=True))
        self.n_rules_ = self.layer_.n_rules

    # --- reading and pruning --------------------------------------------------------------------------------

    def _output_names(self) -> list[str]:
        return [f"y{k}" for k in range(self.layer_.n_outputs)]

    @property
    def rules_(self) -> list[dict[str, Any]]:
        """Each rule's terms (data units), consequents and share of the training rows it fires most on."""
        check_is_fitted(self)
        names = getattr(self, "feature_names_in_", None)
        names = [str(n) for n in names] if names is not None else [f"x{m}" for m in range(self.n_features_in_)]
        return rule_table(self.layer_, self.rule_share_, names, self._output_names())

    def prune(self, threshold: float = 1e-3, X: Any = None, y: Any = None):
        """Remove the rules whose normalised firing stays below ``threshold`` on every training row (at least one
        rule is kept). With ``X``, ``y``: ``prune_report_`` holds the score before and after. Returns self.

        Each training prediction then moves by at most the pruned rules' summed firing times the largest
        difference between their outputs and the new prediction."""
        check_is_fitted(self)
        before = self.score(X, y) if X is not None else None
        keep = np.flatnonzero(self.max_firing_ >= threshold)
        if len(keep) == 0:
            keep = np.array([int(np.argmax(self.max_firing_))])
        removed = self.layer_.n_rules - len(keep)
        if removed:
            self.layer_ = keep_rules(self.layer_, keep).eval()
            self.max_firing_, self.rule_share_ = self.max_firing_[keep], self.rule_share_[keep]
            self.n_rules_ = self.layer_.n_rules
        after = self.score(X, y) if X is not None else None
        self.prune_report_ = {"removed": removed, "rules": self.n_rules_, "score_before": before,
                              "score_after": after}  # fmt: skip
        return self
