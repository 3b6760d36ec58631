import math

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from neurofuzzy.world.navigation import (
    RobotConfig,
    attraction_angle,
    command_scene,
    compose,
    invert_steering,
    perceive_scene,
    steer,
    wrap_angle,
)
from neurofuzzy.world.obstacles import Obstacles
from neurofuzzy.world.scene import Scene

F64 = torch.float64
CFG = RobotConfig()


def t(*values):
    return torch.tensor(values, dtype=F64)


def perceive(x, y, theta, ox, oy, r, config):
    """The one-disc scene's perception (the goal plays no part in it)."""
    return perceive_scene(Scene(x, y, theta, x, y, Obstacles.disc(ox, oy, r)), config)


@settings(max_examples=200, deadline=None)
@given(st.floats(min_value=-1e4, max_value=1e4, allow_nan=False))
def test_wrap_angle_range_and_equivalence(a):
    w = wrap_angle(t(a)).item()
    assert -math.pi <= w < math.pi
    assert math.cos(w) == pytest.approx(math.cos(a), abs=1e-9) and math.sin(w) == pytest.approx(math.sin(a), abs=1e-9)


def test_perception_by_hand():
    # Robot at the origin heading +x; obstacle centre at (10, 10), radius 2: 45 deg to the LEFT (ccw).
    p = perceive(t(0.0), t(0.0), t(0.0), t(10.0), t(10.0), t(2.0), CFG)
    assert p.theta_obs.item() == pytest.approx(-45.0)  # fuzzy convention: negative = left
    assert p.d_obs.item() == pytest.approx(math.hypot(10, 10) - 2)
    assert bool(p.seen)
    # Heading +y now: the same obstacle is 45 deg to the right.
    assert perceive(t(0.0), t(0.0), t(math.pi / 2), t(10.0), t(10.0), t(2.0), CFG).theta_obs.item() == pytest.approx(45)


@pytest.mark.parametrize(
    "ox, oy, seen",
    [(31.9, 0.0, True), (32.1, 0.0, False), (0.0, 10.0, True), (-10.0, 0.1, False)],  # range 30 + r 2; fov 90
)
def test_seen_needs_range_and_field_of_view(ox, oy, seen):
    assert bool(perceive(t(0.0), t(0.0), t(0.0), t(ox), t(oy), t(2.0), CFG).seen) is seen


def test_positive_theta_rep_turns_clockwise():
    # Target straight ahead (+x): a positive repulsive angle must command a right (clockwise, negative) turn.
    theta_att = attraction_angle(t(0.0), t(0.0), t(100.0), t(0.0))
    theta_or = compose(theta_att, t(20.0))
    assert theta_or.item() == pytest.approx(-math.radians(20))
    assert steer(theta_or, t(0.0), CFG).item() < 0


@settings(max_examples=200, deadline=None)
@given(
    theta=st.floats(-math.pi, math.pi),
    theta_att=st.floats(-math.pi, math.pi),
    theta_rep=st.floats(-135.0, 135.0),
)
def test_invert_steering_gives_back_theta_rep_when_not_saturated(theta, theta_att, theta_rep):
    theta_or = compose(t(theta_att), t(theta_rep))
    phi = steer(theta_or, t(theta), CFG)
    inv = invert_steering(phi, t(theta), t(theta_att), CFG)
    if not bool(inv.saturated):
        diff = (inv.theta_rep.item() - theta_rep + 180.0) % 360.0 - 180.0
        assert abs(diff) < 1e-7
    else:
        assert abs(phi.item()) == pytest.approx(CFG.phi_max)


def test_command_ignores_the_controller_where_the_obstacle_is_unseen():
    def constant(x):
        return torch.full((x.shape[0], 1), 50.0, dtype=x.dtype)

    # Two robots heading +x to a target at (100, 0): one sees an obstacle ahead, one has it behind.
    x, y, th = t(0.0, 0.0), t(0.0, 0.0), t(0.0, 0.0)
    gx, gy = t(100.0, 100.0), t(0.0, 0.0)
    cmd = command_scene(
        constant, Scene(x, y, th, gx, gy, Obstacles.disc(t(20.0, -20.0), t(1.0, 1.0), t(3.0, 3.0))), CFG
    )
    assert cmd.seen.tolist() == [True, False]
    assert cmd.theta_rep.tolist() == [50.0, 0.0]
    assert cmd.phi[1].item() == 0.0  # heading at the target already, no repulsion
    assert cmd.phi[0].item() == pytest.approx(-CFG.phi_max)  # 50 deg to the right: saturated right turn
