"""Issue 19: the simulated demonstrators (world/demonstrators.py) and DAgger's decaying demonstrator share."""

import math

import pytest
import torch

from neurofuzzy.learn.aggregation import demo_share_weights
from neurofuzzy.learn.training import TrainingData
from neurofuzzy.world.demonstrators import DEMONSTRATORS, Demonstrator, record_drives
from neurofuzzy.world.drives import load_demonstrations, read_drive
from neurofuzzy.world.navigation import DEFAULT_CONFIG
from neurofuzzy.world.scenarios import TRAIN_PATH, load_scenarios


@pytest.fixture(scope="module")
def scenarios():
    return load_scenarios(TRAIN_PATH).select(range(4))


def drives_of(who, scenarios, folder, seed=0):
    _, paths = record_drives(DEMONSTRATORS[who] if isinstance(who, str) else who, scenarios, folder, seed=seed)
    assert paths, f"{who} reached no goal"
    return [read_drive(p) for p in paths]


def test_keyboard_steers_in_7_degree_notches(scenarios, tmp_path):
    for d in drives_of("keyboard", scenarios, tmp_path):
        notches = torch.rad2deg(d.phi) / 7.0
        assert (notches - notches.round()).abs().max() < 1e-3  # the files round phi to 1e-6 rad
        assert torch.rad2deg(d.phi).abs().max() <= 28.0 + 1e-3 and d.theta_des is None


def test_human_is_late_delayed_and_rate_limited(scenarios, tmp_path):
    for d in drives_of("human", scenarios, tmp_path):
        # 0.3 s of reaction delay: the first 3 steps command only noise (sigma 2 deg), then it steers
        assert torch.rad2deg(d.phi[:3]).abs().max() < 8.0 and d.theta_des is None
        rate = torch.rad2deg(d.phi.diff()).abs() / DEFAULT_CONFIG.dt
        assert rate.max() <= 60.0 + 1e-2


def test_a_foreign_car_steers_past_our_limit_and_the_loader_leaves_those_rows_out(scenarios, tmp_path):
    drives = drives_of("car-35", scenarios, tmp_path)
    peak = max(float(torch.rad2deg(d.phi).abs().max()) for d in drives)
    assert 30.0 < peak <= 35.0 + 1e-3
    summary = load_demonstrations(tmp_path, DEFAULT_CONFIG).summary  # our robot: 30 deg
    assert summary.saturated_dropped == summary.saturated  # no intent column: every saturated row is left out
    assert summary.samples == summary.seen - summary.saturated_dropped


def test_expert_2_is_the_scripted_expert(scenarios, tmp_path):
    from neurofuzzy.world.expert import ScriptedExpert, write_drives

    ours = drives_of("expert-2", scenarios, tmp_path / "a")
    _, paths = write_drives(ScriptedExpert(DEFAULT_CONFIG), scenarios, tmp_path / "b")
    theirs = [read_drive(p) for p in paths]
    assert len(ours) == len(theirs)
    for a, b in zip(ours, theirs, strict=True):
        assert torch.allclose(a.x, b.x, atol=1e-9) and torch.allclose(a.theta_des, b.theta_des, atol=1e-9)


def side_passed(d):
    """+1 when the obstacle centre stays left of the path where the robot is nearest to it, -1 right."""
    i = int(torch.argmin(torch.hypot(d.x - d.scene("obstacle_x"), d.y - d.scene("obstacle_y"))))
    ox, oy = d.scene("obstacle_x")[i], d.scene("obstacle_y")[i]
    return math.copysign(1.0, float(math.cos(d.theta[i]) * (oy - d.y[i]) - math.sin(d.theta[i]) * (ox - d.x[i])))


def test_far_side_passes_the_other_way(scenarios, tmp_path):
    expert = drives_of("expert-2", scenarios, tmp_path / "near")
    far = drives_of(Demonstrator("always-far", far_side_share=1.0), scenarios, tmp_path / "far")
    by_id = {d.path.stem: d for d in far}
    pairs = [(side_passed(e), side_passed(by_id[e.path.stem])) for e in expert if e.path.stem in by_id]
    assert pairs and sum(a != b for a, b in pairs) >= len(pairs) - 1  # (one may pass both ways the same)
    assert all(d.theta_des is not None for d in far)
    load_demonstrations(tmp_path / "far", DEFAULT_CONFIG)  # its intent column is its own: the loader's check holds


def test_demo_share_caps_the_demonstrations_weight_on_a_hand_made_set():
    demos = TrainingData(torch.zeros(10, 2, dtype=torch.float64), torch.ones(10, 1, dtype=torch.float64))
    agg = [TrainingData(torch.zeros(30, 2, dtype=torch.float64), torch.zeros(30, 1, dtype=torch.float64),
                        torch.full((30,), 2.0, dtype=torch.float64))]  # fmt: skip
    capped = demo_share_weights(demos, agg, 0.1)  # 10 of 70 = 0.14 > 0.1: scaled down
    assert float(capped.weights.sum()) / (float(capped.weights.sum()) + 60.0) == pytest.approx(0.1, rel=1e-12)
    assert torch.equal(capped.targets, demos.targets) and torch.equal(capped.inputs, demos.inputs)
    assert demo_share_weights(demos, agg, 0.5) is demos  # a share they do not reach is left as it is
    # the fit follows: weighted least squares of a constant is the weighted mean of the targets (1 and 0)
    both = TrainingData.concat([capped, *agg])
    mean = float((both.weights * both.targets[:, 0]).sum() / both.weights.sum())
    assert mean == pytest.approx(0.1, rel=1e-12)
