"""A population of controllers driven in one batch of the simulator: P candidates × S scenarios robots.

The simulator (:func:`neurofuzzy.world.simulator.simulate`) drives R robots with one controller callable
``(R, 2) -> (R, 1)``. To score P candidate controllers on the same S scenarios at once, the suite is repeated
P times, candidate-major (robot ``r = p * S + s`` is candidate p on scenario s), and the callable routes each
block of S robots to its own candidate's parameters:

==========================  ===============  ==================================================================
object                      shape            meaning
==========================  ===============  ==================================================================
``centres``, ``widths``     ``(P, N, M)``    each candidate's Gaussian centres a and widths b (input units)
``singletons``              ``(P, N, K)``    each candidate's rule consequents c (output units)
controller input            ``(P*S, M)``     [theta_obs (deg), d_obs (units)] of every robot
controller output           ``(P*S, K)``     theta_rep (deg) of every robot
:class:`PopulationResult`   ``(P, S)``       outcome, steps, path length, clearance, effort per candidate
==========================  ===============  ==================================================================

Nothing here changes the simulator: it only sees a longer suite and an ordinary controller callable.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import torch

from neurofuzzy.fuzzy.layer import INPUT_LIMIT
from neurofuzzy.world.metrics import optimal_lengths
from neurofuzzy.world.navigation import DEFAULT_CONFIG, RepulsiveController, RobotConfig
from neurofuzzy.world.scenarios import Scenarios
from neurofuzzy.world.simulator import Outcome, simulate

#: Outside float64, shifted log firing strengths (log of a rule's weight relative to the sample's strongest
#: rule) are clamped here before the exponential: weights below e^-80 (1.8e-35 of the largest) count as e^-80.
#: Far below float32 rounding (6e-8), and it keeps the exponential out of the subnormal range (below e^-87),
#: which costs ~25x a normal result on x86 (measured: 1.7 ms instead of 0.05 ms per call at 16 x 300 robots).
LOG_WEIGHT_FLOOR = -80.0


class TSPopulation:
    """P zero-order Takagi–Sugeno systems, candidate p evaluated on robots ``p*S .. p*S + S - 1``.

    The same system as :meth:`neurofuzzy.fuzzy.layer.TSFuzzyLayer.infer` (Gaussian memberships, product AND,
    height method, normalised in the log domain after subtracting each sample's largest log firing strength),
    with one more leading dimension: P candidates, each with its own parameters, each on its own robots.

    Args:
        centres: ``(P, N, M)``.
        widths: ``(P, N, M)``, > 0.
        singletons: ``(P, N, K)``.

    Shape:
        - Input: ``(P*S, M)`` for any S (the robots of candidate p are the p-th block of S rows)
        - Output: ``(P*S, K)``, in the parameters' dtype and on their device
    """

    def __init__(self, centres: torch.Tensor, widths: torch.Tensor, singletons: torch.Tensor) -> None:
        if centres.dim() != 3 or widths.shape != centres.shape:
            raise ValueError(f"centres and widths must both be (P, N, M), got {tuple(centres.shape)}, "
                             f"{tuple(widths.shape)}")  # fmt: skip
        if singletons.dim() != 3 or singletons.shape[:2] != centres.shape[:2]:
            raise ValueError(f"singletons must be (P, N, K) with P, N of centres {tuple(centres.shape)}, "
                             f"got {tuple(singletons.shape)}")  # fmt: skip
        self.centres = centres.detach()
        self.neg_half_inv_var = (-0.5 / widths.detach().square()).unsqueeze(-1)  # (P, N, M, 1)
        self.singletons_t = singletons.detach().transpose(1, 2)  # (P, K, N)

    @property
    def n_candidates(self) -> int:
        return self.centres.shape[0]

    @torch.no_grad()
    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        p, n, m = self.centres.shape
        if x.dim() != 2 or x.shape[1] != m or x.shape[0] % p:
            raise ValueError(f"expected input of shape (P*S, {m}) with P = {p}, got {tuple(x.shape)}")
        x = x.to(self.centres).clamp(-INPUT_LIMIT, INPUT_LIMIT)
        # (M, P, 1, S): contiguous input columns broadcast against (P, N, 1) far faster than x[..., j]
        cols = x.T.contiguous().reshape(m, p, 1, -1)
        a = self.centres.unsqueeze(-1)  # (P, N, M, 1)
        k = self.neg_half_inv_var
        log_u = (cols[0] - a[:, :, 0]).square_().mul_(k[:, :, 0])  # (P, N, S)
        for j in range(1, m):
            log_u.addcmul_((cols[j] - a[:, :, j]).square_(), k[:, :, j])
        log_u = log_u.sub_(log_u.amax(dim=1, keepdim=True))
        if log_u.dtype != torch.float64:
            # exp below -87 gives a float32 subnormal, ~25x slower than a normal result on x86: clamp first
            # (a float64 result is subnormal only in the narrow band -745 < log u < -708, so float64 is left exact)
            log_u = log_u.clamp_min_(LOG_WEIGHT_FLOOR)
        w = log_u.exp_()  # (P, N, S), max 1 per sample
        y = torch.bmm(self.singletons_t, w)  # (P, K, N) @ (P, N, S) -> (P, K, S)
        y = y.div_(w.sum(dim=1, keepdim=True))
        return y.transpose(1, 2).reshape(-1, y.shape[1])  # (P, S, K) -> (P*S, K)


class PopulationResult(NamedTuple):
    """What a population run gives a cost function; every per-run field is ``(P, S)``.

    ===================  ======  ===============================================================
    field                unit    meaning
    ===================  ======  ===============================================================
    ``outcome``          --      int8 :class:`~neurofuzzy.world.simulator.Outcome`
    ``steps``            steps   steps taken (time = steps * dt)
    ``path_length``      units   distance driven
    ``min_clearance``    units   smallest distance to the obstacle surface (negative: collided)
    ``steering_effort``  deg     mean abs(phi) over the run
    ``l_opt``            units   ``(S,)`` shortest collision-free path of each scenario
    ``scenarios``        --      the S scenarios (not repeated)
    ===================  ======  ===============================================================
    """

    outcome: torch.Tensor
    steps: torch.Tensor
    path_length: torch.Tensor
    min_clearance: torch.Tensor
    steering_effort: torch.Tensor
    l_opt: torch.Tensor
    scenarios: Scenarios

    @property
    def success(self) -> torch.Tensor:
        """``(P, S)`` bool: reached the goal."""
        return self.outcome == Outcome.GOAL

    @property
    def collided(self) -> torch.Tensor:
        """``(P, S)`` bool: hit the obstacle."""
        return self.outcome == Outcome.COLLISION

    @property
    def spl(self) -> torch.Tensor:
        """``(P, S)``: success * L_opt / max(L_opt, L), docs/design.md §5 (its mean over S is the suite's SPL)."""
        l_opt = self.l_opt.to(self.path_length)
        return torch.where(self.success, l_opt / torch.maximum(l_opt, self.path_length), 0.0)

    def summary(self) -> dict[str, torch.Tensor]:
        """Per-candidate suite figures, each ``(P,)`` float64: success, collision and timeout rates, SPL,
        smallest and mean clearance (units), steering effort (deg)."""
        f64 = torch.float64
        clearance = self.min_clearance.to(f64)
        return {
            "success_rate": self.success.to(f64).mean(1),
            "collision_rate": self.collided.to(f64).mean(1),
            "timeout_rate": (self.outcome == Outcome.TIMEOUT).to(f64).mean(1),
            "spl": self.spl.to(f64).mean(1),
            "min_clearance": clearance.amin(1),
            "mean_clearance": clearance.mean(1),
            "steering_effort": self.steering_effort.to(f64).mean(1),
        }


#: Builds the controller callable for P candidates (``(P*S, M) -> (P*S, K)``), e.g. a :class:`TSPopulation`.
PopulationController = Callable[[torch.Tensor], torch.Tensor]


def repeat_scenarios(scenarios: Scenarios, n_candidates: int) -> Scenarios:
    """The suite repeated ``n_candidates`` times, candidate-major: ``(S,) -> (P*S,)``."""
    index = torch.arange(len(scenarios)).repeat(n_candidates)
    return scenarios.select(index)


def simulate_population(
    controller: RepulsiveController,
    n_candidates: int,
    scenarios: Scenarios,
    config: RobotConfig = DEFAULT_CONFIG,
    *,
    dtype: torch.dtype | None = None,
    threads: int | None = None,
    l_opt: torch.Tensor | None = None,
) -> PopulationResult:
    """Drive ``n_candidates`` controllers (one callable over the P*S robots) through the same S scenarios.

    Args:
        controller: ``(P*S, M) -> (P*S, K)``, candidate-major (e.g. :class:`TSPopulation`).
        n_candidates: P.
        scenarios: S scenarios; the simulation runs on their device and in ``dtype`` (default theirs).
        config: the robot.
        dtype: floating dtype of the simulation (float32 is about twice as fast, see docs/tuning.md).
        threads: as in :func:`~neurofuzzy.world.simulator.simulate`.
        l_opt: ``(S,)`` shortest paths, if already known (they are computed otherwise).

    Returns:
        a :class:`PopulationResult` with ``(P, S)`` fields.
    """
    s = len(scenarios)
    if l_opt is None:
        l_opt = optimal_lengths(scenarios.to("cpu", torch.float64), config)
    robots = repeat_scenarios(scenarios, n_candidates).to(dtype=dtype)
    result = simulate(robots, controller, config=config, threads=threads)
    p = n_candidates
    return PopulationResult(
        result.outcome.reshape(p, s),
        result.steps.reshape(p, s),
        result.path_length.reshape(p, s),
        result.min_clearance.reshape(p, s),
        result.steering_effort.reshape(p, s),
        l_opt,
        scenarios,
    )
