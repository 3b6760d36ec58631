"""The static-world stepper: the same drive as IR-SIM's env.step, its LiDAR to the same ranges (headless)."""

import dataclasses

import numpy as np
import pytest
import torch

pytest.importorskip("irsim")

from neurofuzzy.irsim.bridge import LawPolicy, drive_many, open_worlds  # noqa: E402
from neurofuzzy.irsim.conventions import Car, action  # noqa: E402
from neurofuzzy.irsim.fast import StaticStepper, static_problem  # noqa: E402
from neurofuzzy.irsim.generate import make_world  # noqa: E402
from neurofuzzy.irsim.worlds import write_worlds  # noqa: E402
from neurofuzzy.world.navigation import DEFAULT_CONFIG  # noqa: E402

#: Short drives (the first obstacle is in view from the start): a timeout after this many steps.
SHORT = dataclasses.replace(DEFAULT_CONFIG, max_steps=120)
#: Shorter still where IR-SIM's env.step moves pedestrians.
SHORTER = dataclasses.replace(DEFAULT_CONFIG, max_steps=40)


def worlds(tmp_path, kinds, seed=3):
    rng = np.random.default_rng(seed)
    return write_worlds([make_world(k, rng, f"{k}-{i}", Car()) for i, k in enumerate(kinds)], tmp_path)


def swerve(inputs):
    """A repulsive controller that turns away from what it sees, harder when nearer (deg)."""
    theta, d = inputs[:, 0], inputs[:, 1]
    return (-torch.sign(theta) * 60.0 * torch.exp(-d / 10.0)).unsqueeze(-1)


def test_the_stepper_drives_as_env_step(tmp_path):
    paths = worlds(tmp_path, ["open", "rooms"])
    policy = LawPolicy(swerve, SHORT)
    fast = drive_many(paths, policy, config=SHORT, record=True)
    slow = drive_many(paths, policy, config=SHORT, record=True, fast=False)
    for a, b in zip(fast, slow, strict=True):
        assert (a.outcome, a.steps) == (b.outcome, b.steps)
        assert a.path_length == pytest.approx(b.path_length, abs=1e-9)
        assert a.min_clearance == pytest.approx(b.min_clearance, abs=1e-9)
        np.testing.assert_allclose(a.record["x"], b.record["x"], atol=1e-9)
        np.testing.assert_allclose(a.record["theta"], b.record["theta"], atol=1e-9)
        np.testing.assert_allclose(a.record["d_obs"], b.record["d_obs"], atol=1e-9)
        assert a.record["seen"] == b.record["seen"]
    assert any(any(r.record["seen"]) for r in fast)  # the scans saw something


def test_the_stepper_scans_as_irsims_lidar(tmp_path):
    (path,) = worlds(tmp_path, ["rooms"])
    ours, theirs = open_worlds([path, path])
    try:
        stepper = StaticStepper(ours)
        lidar = theirs.robot_list[0].lidar
        for k in range(40):
            phi = 0.4 * np.sin(k / 5.0)
            stepper.step(action(phi))
            theirs.step(action(phi))
            np.testing.assert_allclose(ours.robot_list[0].state, theirs.robot_list[0].state, atol=1e-12)
            np.testing.assert_array_equal(stepper.valid, lidar.valid)
            np.testing.assert_allclose(stepper.ranges, lidar.range_data, atol=1e-9)
        assert stepper.valid.any() and not stepper.valid.all()  # walls in view, some beams miss
        assert stepper.collision == theirs.robot_list[0].collision
    finally:
        ours.end(0)
        theirs.end(0)


def test_a_moving_world_drives_as_env_step(tmp_path):
    paths = worlds(tmp_path, ["moving"], seed=5)
    policy = LawPolicy(swerve, SHORTER)
    (fast,) = drive_many(paths, policy, config=SHORTER, record=True)  # env.step, the LiDAR cast by Caster
    (slow,) = drive_many(paths, policy, config=SHORTER, record=True, fast=False)
    assert (fast.outcome, fast.steps) == (slow.outcome, slow.steps)
    np.testing.assert_allclose(fast.record["x"], slow.record["x"], atol=1e-9)
    np.testing.assert_allclose(fast.record["d_obs"], slow.record["d_obs"], atol=1e-9)
    moved = [g.centroid.y for g in fast.record["moving"][0]], [g.centroid.y for g in fast.record["moving"][-1]]
    assert moved[0] != pytest.approx(moved[1], abs=0.5)  # the pedestrians walked
    ped = [[g.centroid.y for g in m] for m in fast.record["moving"]]
    np.testing.assert_allclose(ped, [[g.centroid.y for g in m] for m in slow.record["moving"]], atol=1e-9)


def test_a_moving_world_is_stepped_by_irsim(tmp_path):
    (path,) = worlds(tmp_path, ["moving"])
    (env,) = open_worlds([path])
    try:
        assert "moves" in static_problem(env)
        with pytest.raises(ValueError, match="not a static world"):
            StaticStepper(env)
    finally:
        env.end(0)


def test_reused_environments_drive_as_fresh_ones(tmp_path):
    paths = worlds(tmp_path, ["open", "moving"])
    policy = LawPolicy(swerve, SHORTER)
    envs = open_worlds(paths)
    try:
        first = drive_many(paths, policy, config=SHORTER, envs=envs)
        again = drive_many(paths, policy, config=SHORTER, envs=envs)
    finally:
        for env in envs:
            env.end(0)
    fresh = drive_many(paths, policy, config=SHORTER)
    for a, b, c in zip(first, again, fresh, strict=True):
        assert a.outcome == b.outcome == c.outcome and a.steps == b.steps == c.steps
        assert a.path_length == pytest.approx(b.path_length, abs=1e-9)
        assert a.path_length == pytest.approx(c.path_length, abs=1e-9)


def test_a_collision_names_what_was_hit_and_where(tmp_path):
    from neurofuzzy.irsim.bridge import body_part
    from neurofuzzy.irsim.generate import wall
    from neurofuzzy.irsim.worlds import circle, world_dict, write_worlds

    ahead = world_dict((0.0, 0.0, 0.0), (40.0, 0.0), [circle(8.0, 0.0, 2.0)], Car())
    beside = world_dict((0.0, 0.0, 0.0), (40.0, 0.0), [wall([(-5.0, 0.9), (30.0, 0.9)])], Car())  # 0.3 off the side
    paths = write_worlds([ahead, beside], tmp_path)
    straight = LawPolicy(lambda x: torch.zeros(x.shape[0], 1, dtype=x.dtype), SHORT)
    for fast in (True, False):
        head_on = drive_many(paths[:1], straight, config=SHORT, fast=fast)
        assert head_on[0].outcome == "collision" and head_on[0].hit == "circle/front"
    # turning left into a wall 0.3 beside the body
    left = LawPolicy(lambda x: torch.full((x.shape[0], 1), -90.0, dtype=x.dtype), SHORT)
    (run,) = drive_many(paths[1:], left, config=SHORT)
    assert run.outcome == "collision" and run.hit.startswith("wall/")
    assert body_part(2.2, 2.6, 0.3) == "front" and body_part(1.0, 2.6, 0.3) == "side"
    assert body_part(-0.1, 2.6, 0.3) == "rear"
