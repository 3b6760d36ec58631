"""Perception among several obstacles: the nearest obstacle surface in view (hand cases)."""

import math

import pytest
import torch

from neurofuzzy.world.navigation import RobotConfig, command, command_scene, perceive, perceive_scene
from neurofuzzy.world.obstacles import Obstacles
from neurofuzzy.world.scene import Scene

CFG = RobotConfig()
F64 = torch.float64


def scene(obstacles, x=0.0, y=0.0, theta=0.0, goal=(100.0, 0.0)):
    obs = torch.tensor([obstacles], dtype=F64)  # (1, K, 3)
    t = lambda v: torch.tensor([v], dtype=F64)  # noqa: E731
    return Scene(t(x), t(y), t(theta), t(goal[0]), t(goal[1]), Obstacles.from_discs(obs))


def test_nearest_surface_in_view_is_chosen_by_hand():
    # A big disc far ahead-left (surface 10 away), a small one right (surface 5 away), one behind (surface 1 away)
    p = perceive_scene(scene([(20.0, 10.0, 12.36068), (3.0, -4.0, 0.0001), (-3.0, 0.0, 2.0)]), CFG)
    assert bool(p.seen[0])
    assert float(p.d_obs[0]) == pytest.approx(5.0 - 0.0001)  # the small one, not the one behind
    assert float(p.theta_obs[0]) == pytest.approx(math.degrees(math.atan2(4.0, 3.0)))  # right: positive


def test_nothing_in_view_reports_the_nearest_unseen():
    p = perceive_scene(scene([(-10.0, 0.0, 2.0), (-3.0, 1.0, 1.0), (60.0, 0.0, 5.0)]), CFG)  # last: 55 away
    assert not bool(p.seen[0])
    assert float(p.d_obs[0]) == pytest.approx(math.hypot(3.0, 1.0) - 1.0)


def test_padding_is_ignored():
    s = scene([(20.0, 0.0, 5.0), (3.0, 0.0, 1.0)])
    s = s._replace(obstacles=s.obstacles._replace(disc_mask=torch.tensor([[True, False]])))
    assert float(perceive_scene(s, CFG).d_obs[0]) == pytest.approx(15.0)


def test_one_disc_scene_agrees_with_the_padded_disc_code_and_the_deprecated_calls():
    g = torch.Generator().manual_seed(0)
    x, y, th, ox, oy = (torch.randn(200, generator=g, dtype=F64) * 20 for _ in range(5))
    r = torch.rand(200, generator=g, dtype=F64) * 5 + 1
    gx, gy = torch.full_like(x, 50.0), torch.full_like(x, 3.0)
    one = Scene(x, y, th, gx, gy, Obstacles.disc(ox, oy, r))  # the fast path (Obstacles.single)
    b = perceive_scene(one, CFG)
    # The same disc twice is no longer "single": the padded disc code must perceive the same.
    twice = Obstacles.from_discs(one.obstacles.discs.expand(-1, 2, -1))
    p2 = perceive_scene(one._replace(obstacles=twice), CFG)
    assert torch.equal(b.seen, p2.seen)
    torch.testing.assert_close(b.d_obs, p2.d_obs, rtol=0, atol=1e-12)
    torch.testing.assert_close(b.theta_obs, p2.theta_obs, rtol=0, atol=1e-9)
    with pytest.warns(DeprecationWarning, match="perceive_scene"):
        a = perceive(x, y, th, ox, oy, r, CFG)
    assert torch.equal(a.seen, b.seen)
    torch.testing.assert_close(a.d_obs, b.d_obs, rtol=0, atol=1e-12)

    def constant(z):
        return torch.full((z.shape[0], 1), 30.0, dtype=z.dtype)

    with pytest.warns(DeprecationWarning, match="command_scene"):
        c1 = command(constant, x, y, th, gx, gy, ox, oy, r, CFG)
    c2 = command_scene(constant, one, CFG)
    for u, v in zip(c1, c2, strict=True):
        torch.testing.assert_close(u, v, rtol=0, atol=1e-9)


def test_several_obstacles_agree_with_perceiving_each_and_taking_the_nearest_seen():
    g = torch.Generator().manual_seed(1)
    R, K = 300, 5
    centres = torch.randn(R, K, 2, generator=g, dtype=F64) * 25
    obs = torch.cat([centres, torch.rand(R, K, 1, generator=g, dtype=F64) * 4 + 0.5], -1)  # (R, K, 3)
    x, y, th = (torch.randn(R, generator=g, dtype=F64) * s for s in (1, 1, 3))
    s = Scene(x, y, th, x + 50, y, Obstacles.from_discs(obs))
    got = perceive_scene(s, CFG)
    for i in range(R):
        pose = (x[i : i + 1], y[i : i + 1], th[i : i + 1])
        alone = [Obstacles.from_discs(obs[i : i + 1, k : k + 1]) for k in range(K)]  # one disc each
        each = [perceive_scene(Scene(*pose, x[i : i + 1], y[i : i + 1], w), CFG) for w in alone]
        seen = [(float(p.d_obs[0]), float(p.theta_obs[0])) for p in each if bool(p.seen[0])]
        if seen:
            d, t = min(seen)
            assert bool(got.seen[i]) and float(got.d_obs[i]) == pytest.approx(d, abs=1e-12)
            assert float(got.theta_obs[i]) == pytest.approx(t, abs=1e-9)
        else:
            assert not bool(got.seen[i])
            assert float(got.d_obs[i]) == pytest.approx(min(float(p.d_obs[0]) for p in each), abs=1e-12)
