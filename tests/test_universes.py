"""The untrained controller's d_obs universe follows the sensor's range (neurofuzzy.fuzzy.universes)."""

from __future__ import annotations

import pytest
import torch

from neurofuzzy.fuzzy.controller_file import build_controller, controller_document
from neurofuzzy.fuzzy.universes import sensor_controller, sensor_reach

F64 = torch.float64


@pytest.mark.parametrize("terms", ["shared", "per-rule"])
def test_the_paper_range_is_todays_controller(terms):
    a, b = sensor_controller(terms, sensor_range=30.0, dtype=F64), build_controller(terms, dtype=F64)
    assert type(a) is type(b)
    for (name, p), (_, q) in zip(a.named_parameters(), b.named_parameters(), strict=True):
        assert torch.equal(p, q), name  # one code path: the same call


@pytest.mark.parametrize("terms", ["shared", "per-rule"])
@pytest.mark.parametrize("reach", [12.0, 80.0])
def test_a_shorter_or_longer_sensor_stretches_the_distance_terms(terms, reach):
    """The stretched controller at (theta, d * reach / 30) answers what the paper's answers at (theta, d)."""
    scaled, paper = sensor_controller(terms, sensor_range=reach, dtype=F64), build_controller(terms, dtype=F64)
    theta = torch.linspace(-100, 100, 41, dtype=F64)
    d = torch.linspace(-2, 35, 38, dtype=F64)
    grid = torch.cartesian_prod(theta, d)  # (B, 2)
    stretched = grid * torch.tensor([1.0, reach / 30.0], dtype=F64)
    torch.testing.assert_close(scaled(stretched), paper(grid), rtol=0, atol=1e-9)
    doc = controller_document(scaled)
    d_obs = next(v for v in doc["inputs"] if v["name"] == "d_obs")
    assert d_obs["universe"] == [0.0, reach]
    theta_obs = next(v for v in doc["inputs"] if v["name"] == "theta_obs")
    assert theta_obs["universe"] == [-90.0, 90.0]


def test_a_run_starts_from_the_sensors_universe(six_drives_root):
    from neurofuzzy.learn.config import DataConfig, RunConfig
    from neurofuzzy.learn.pipeline import load_inputs
    from neurofuzzy.world.navigation import RobotConfig

    cfg = RunConfig(data=DataConfig(demos=str(six_drives_root / "demos")), robot=RobotConfig(sensor_range=20.0))
    start = load_inputs(cfg).start
    assert start.rulebase.inputs[1].name == "d_obs" and start.rulebase.inputs[1].universe == (0.0, 20.0)
    assert [t.centre for t in start.rulebase.inputs[1].terms] == pytest.approx([0.0, 10.0, 20.0])


def test_the_reach_is_the_nearer_of_sensor_range_and_scan_range():
    from types import SimpleNamespace

    assert sensor_reach(SimpleNamespace(sensor_range=30.0)) == 30.0  # no scan settings
    assert sensor_reach(SimpleNamespace(sensor_range=30.0, perception="geometry", scan_range=12.0)) == 30.0
    assert sensor_reach(SimpleNamespace(sensor_range=30.0, perception="scan", scan_range=12.0)) == 12.0
    assert sensor_reach(SimpleNamespace(sensor_range=8.0, perception="scan", scan_range=12.0)) == 8.0
