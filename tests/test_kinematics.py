"""Eq. 1 over one step (neurofuzzy.world.kinematics): the float path of the one-robot environment equals the tensor
path of the batched simulator, and both equal a fine numerical integration of the ODE."""

import math

import numpy as np
import pytest
import torch

from neurofuzzy.world.kinematics import integrate, wrap_float
from neurofuzzy.world.navigation import DEFAULT_CONFIG, RobotConfig


def random_states(n=2000, seed=0):
    g = np.random.default_rng(seed)
    x, y = g.uniform(-100, 100, n), g.uniform(-100, 100, n)
    theta = g.uniform(-math.pi, math.pi, n)
    phi = g.uniform(-DEFAULT_CONFIG.phi_max, DEFAULT_CONFIG.phi_max, n)
    phi[:20] = 0.0  # straight ahead: the sinc's removable singularity
    phi[20:40] = g.uniform(-1e-9, 1e-9, 20)
    theta[40:60] = math.pi - 1e-12  # a turn that crosses the wrap at +-pi
    return x, y, theta, phi


@pytest.mark.parametrize("config", [DEFAULT_CONFIG, RobotConfig(speed=2.0, dt=0.2, wheelbase=0.5)])
def test_the_float_path_equals_the_tensor_path(config):
    x, y, theta, phi = random_states()
    batched = integrate(*(torch.tensor(v, dtype=torch.float64) for v in (x, y, theta, phi)), config)
    one = np.array([integrate(*map(float, s), config) for s in zip(x, y, theta, phi, strict=True)])  # (n, 3)
    np.testing.assert_allclose(one[:, 0], batched[0].numpy(), rtol=0, atol=1e-12)
    np.testing.assert_allclose(one[:, 1], batched[1].numpy(), rtol=0, atol=1e-12)
    turned = np.array([wrap_float(a - b) for a, b in zip(one[:, 2], batched[2].tolist(), strict=True)])
    np.testing.assert_allclose(turned, 0.0, atol=1e-12)  # headings compared across the wrap
    assert all(isinstance(v, float) for v in one[0].tolist())


def rk4(x, y, theta, phi, config, n=200):
    """Eq. 1, x' = v cos(theta), y' = v sin(theta), theta' = v tan(phi) / L, by RK4 in n sub-steps."""
    v, omega, h = config.speed, config.speed * math.tan(phi) / config.wheelbase, config.dt / n
    s = np.array([x, y, theta])

    def f(s):
        return np.array([v * math.cos(s[2]), v * math.sin(s[2]), omega])

    for _ in range(n):
        k1 = f(s)
        k2 = f(s + 0.5 * h * k1)
        k3 = f(s + 0.5 * h * k2)
        k4 = f(s + h * k3)
        s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return s


def test_both_paths_solve_eq_1():
    x, y, theta, phi = random_states(200, seed=1)
    for s in zip(x, y, theta, phi, strict=True):
        expected = rk4(*s, DEFAULT_CONFIG)
        got = integrate(*map(float, s), DEFAULT_CONFIG)
        assert got[0] == pytest.approx(expected[0], abs=1e-9) and got[1] == pytest.approx(expected[1], abs=1e-9)
        assert wrap_float(got[2] - expected[2]) == pytest.approx(0.0, abs=1e-9)
    got = integrate(*(torch.tensor(v, dtype=torch.float32) for v in (x, y, theta, phi)), DEFAULT_CONFIG)
    assert got[0].dtype == torch.float32  # dtype follows the inputs
    assert bool((got[2] >= -math.pi).all() and (got[2] <= math.pi).all())
