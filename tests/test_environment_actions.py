"""Careless use of the Gymnasium environment is one clear error, never a poisoned episode or a torch traceback."""

import gymnasium as gym
import numpy as np
import pytest

import neurofuzzy.envs
from neurofuzzy.envs.environment import ObstacleAvoidanceEnv, ObstacleAvoidanceVectorEnv
from neurofuzzy.world.scenarios import TEST_PATH, load_scenarios


@pytest.fixture(scope="module")
def one_row():
    return load_scenarios(TEST_PATH).select(range(1))


def started(suite, **kw):
    env = ObstacleAvoidanceEnv(suite, **kw)
    env.reset(seed=0)
    return env


@pytest.mark.parametrize("action_type", ["theta_rep", "steering"])
@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_a_non_finite_action_is_refused_and_the_episode_is_untouched(one_row, action_type, value):
    env = started(one_row, action_type=action_type)
    pose = (env.x, env.y, env.theta, env.steps)
    with pytest.raises(ValueError, match=rf"^action is {value} \({action_type}\): actions must be finite$"):
        env.step(np.array([value], dtype=np.float32))
    assert (env.x, env.y, env.theta, env.steps) == pose
    obs, reward, *_ = env.step(np.array([0.0]))  # the episode goes on, finite
    assert np.isfinite(obs).all() and np.isfinite(reward)


@pytest.mark.parametrize("action", [[1.0, 2.0, 3.0], [], [[1.0, 2.0]]])
def test_an_action_of_the_wrong_shape_is_refused_naming_it(one_row, action):
    env = started(one_row)
    shape = np.asarray(action).shape
    with pytest.raises(ValueError, match=rf"^action: expected one value, shape \(1,\); got shape {re_shape(shape)}$"):
        env.step(action)
    assert env.steps == 0


def re_shape(shape):
    return str(shape).replace("(", r"\(").replace(")", r"\)")


def test_a_scalar_or_one_element_action_is_accepted(one_row):
    env = started(one_row)
    for action in (0.0, [0.0], np.zeros((1, 1), dtype=np.float32)):
        env.step(action)
    assert env.steps == 3


def test_step_before_reset_says_so(one_row):
    with pytest.raises(RuntimeError, match=r"^step\(\) before reset\(\): call reset\(\) to start an episode$"):
        ObstacleAvoidanceEnv(one_row).step(np.array([0.0]))
    with pytest.raises(RuntimeError, match=r"^step\(\) before reset\(\)"):
        ObstacleAvoidanceVectorEnv(2, one_row).step(np.zeros((2, 1)))


@pytest.mark.parametrize("index", [5, -1, 1])
def test_an_index_outside_the_suite_names_the_index_and_the_suite_size(one_row, index):
    env = ObstacleAvoidanceEnv(one_row)
    message = rf"^options\['index'\] = {index} is outside the suite of 1 scenario\(s\) \(0\.\.0\)$"
    with pytest.raises(ValueError, match=message):
        env.reset(options={"index": index})
    assert env.reset(options={"index": 0})[1]["scenario"] == one_row.ids[0]


def test_an_index_that_is_not_a_whole_number_or_without_a_suite_is_refused(one_row):
    with pytest.raises(ValueError, match=r"^options\['index'\] must be a whole number, got 0\.5$"):
        ObstacleAvoidanceEnv(one_row).reset(options={"index": 0.5})
    with pytest.raises(ValueError, match="this environment has none"):
        ObstacleAvoidanceEnv(None).reset(options={"index": 0})


@pytest.mark.parametrize("num_envs", [-1, 0, 2.5])
def test_make_vec_with_a_bad_num_envs_names_num_envs(num_envs):
    with pytest.raises(ValueError, match=rf"^num_envs must be a whole number >= 1, got {num_envs}$"):
        gym.make_vec(neurofuzzy.envs.ENV_ID, num_envs=num_envs, vectorization_mode="vector_entry_point")


def test_a_vector_env_stepped_with_too_few_actions_says_how_many_it_needs(one_row):
    env = ObstacleAvoidanceVectorEnv(3, one_row)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"^action: expected 3 actions, shape \(3, 1\), one per robot; got shape "
                                         r"\(2, 1\)$"):  # fmt: skip
        env.step(np.zeros((2, 1)))
    before = env.steps.clone()
    with pytest.raises(ValueError, match=r"^action of robot 1 is nan \(theta_rep\): actions must be finite$"):
        env.step(np.array([[0.0], [np.nan], [0.0]]))
    assert (env.steps == before).all()  # nothing moved
    obs, reward, *_ = env.step(np.zeros(3))  # (N,) is accepted too
    assert np.isfinite(obs).all() and np.isfinite(reward).all()
