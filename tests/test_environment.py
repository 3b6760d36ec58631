"""The Gymnasium environment (neurofuzzy.envs.environment, registered by neurofuzzy.envs)."""

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

import neurofuzzy.envs
from neurofuzzy.envs.environment import ObstacleAvoidanceEnv, ObstacleAvoidanceVectorEnv, numpy_controller
from neurofuzzy.fuzzy.controller_file import paper_controller
from neurofuzzy.world.scenarios import CLUTTERED_TEST_PATH, TEST_PATH, load_scenarios
from neurofuzzy.world.simulator import simulate


@pytest.mark.parametrize("action_type", ["theta_rep", "steering"])
def test_passes_gymnasiums_checker(action_type):
    env = gym.make(neurofuzzy.envs.ENV_ID, action_type=action_type, render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)


def test_random_policy_episode_ends_and_is_reproducible():
    def episode(seed):
        env = gym.make(neurofuzzy.envs.ENV_ID, render_mode="rgb_array")
        env.action_space.seed(seed)
        obs, info = env.reset(seed=seed)
        total, steps = 0.0, 0
        while True:
            assert env.observation_space.contains(obs)
            obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
            total, steps = total + reward, steps + 1
            if terminated or truncated:
                break
        frame = env.render()
        return total, steps, info, frame

    total, steps, info, frame = episode(3)
    assert info["outcome"] in ("goal", "collision", "timeout") and info["steps"] == steps
    assert frame.shape == (400, 400, 3) and frame.dtype == np.uint8 and (frame == 170).any()  # obstacles drawn
    assert episode(3)[:2] == (total, steps)


def test_the_paper_table_as_a_policy_drives_like_the_simulator():
    suite = load_scenarios(CLUTTERED_TEST_PATH).select(list(range(8)))
    sim = simulate(suite, paper_controller(dtype=torch.float64))
    env = ObstacleAvoidanceEnv(suite)
    table = numpy_controller(paper_controller(dtype=torch.float64))
    for i in range(len(suite)):
        obs, info = env.reset(seed=0, options={"index": i})
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(np.array([table(env._theta_obs, env._d_obs)]))
            done = terminated or truncated
        assert info["steps"] == int(sim.steps[i])
        assert info["outcome"] == ("running", "goal", "collision", "timeout")[int(sim.outcome[i])]
        assert info["min_clearance"] == pytest.approx(float(sim.min_clearance[i]), abs=1e-6)


def test_reward_is_progress_plus_the_goal_bonus():
    env = ObstacleAvoidanceEnv(TEST_PATH)
    obs, _ = env.reset(seed=1, options={"index": 0})
    obs2, reward, *_ = env.step(np.array([0.0], dtype=np.float32))
    assert reward == pytest.approx(float(obs[4]) - float(obs2[4]), abs=1e-5)


def test_vector_env_steps_and_autoresets():
    env = ObstacleAvoidanceVectorEnv(16, TEST_PATH)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (16, 5)
    ended = np.zeros(16, dtype=bool)
    for _ in range(1500):  # no repulsion: attraction alone takes every robot to its goal or into the obstacle
        obs, reward, terminated, truncated, info = env.step(np.zeros((16, 1), dtype=np.float32))
        if terminated.any():
            assert set(info["final_info"]["outcome"][terminated]) <= {"goal", "collision"}
            assert bool((obs[terminated, 4] > 30).all())  # already the first observation of a new episode
        ended |= terminated
        assert env.observation_space.contains(obs)
    assert ended.all()


def test_numpy_controller_matches_the_layer():
    layer = paper_controller(dtype=torch.float64)
    with torch.no_grad():
        layer.centres.add_(torch.randn_like(layer.centres))  # off the preset terms, so every parameter matters
    f = numpy_controller(layer)
    g = torch.Generator().manual_seed(0)
    x = torch.stack([torch.rand(200, generator=g, dtype=torch.float64) * 180 - 90,
                     torch.rand(200, generator=g, dtype=torch.float64) * 35 - 2], -1)  # fmt: skip
    want = layer(x)[:, 0].detach()
    got = torch.tensor([f(float(a), float(b)) for a, b in x], dtype=torch.float64)
    torch.testing.assert_close(got, want, rtol=0, atol=1e-9)
