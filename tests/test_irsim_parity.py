"""Parity on a dozen disc scenarios: our simulator and IR-SIM (point body, exact sensing, lag compensated) agree."""

import pytest

pytest.importorskip("irsim")

from neurofuzzy.irsim.parity import parity_rows, parity_summary  # noqa: E402
from neurofuzzy.world.scenarios import TEST_PATH, load_scenarios  # noqa: E402

#: The twelve shortest scenarios of the shipped test suite (start-goal 60-63 units, about 600 steps each).
DOZEN = [196, 250, 149, 13, 245, 15, 109, 93, 207, 92, 199, 257]
#: The stated tolerance (docs/irsim.md): IR-SIM's explicit Euler against our exact arc keeps the two
#: trajectories within this distance at equal steps, units.
TOLERANCE = 0.25


@pytest.mark.slow
@pytest.mark.parametrize("controller, picked", [("paper", DOZEN), ("expert", DOZEN[:4])])
def test_same_outcomes_and_trajectories_within_tolerance(controller, picked):
    rows = parity_rows(load_scenarios(TEST_PATH).select(picked), controller)
    summary = parity_summary(rows)
    assert summary["same_outcome"] == len(picked), [r for r in rows if r["ours"] != r["irsim"]]
    assert summary["max_deviation"] < TOLERANCE
    assert summary["max_step_difference"] <= 2
    # not trivially equal: IR-SIM's integration really differs from ours
    assert summary["max_deviation"] > 1e-4
