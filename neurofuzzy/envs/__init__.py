"""Gymnasium environments: ``import neurofuzzy.envs`` registers ``neurofuzzy/ObstacleAvoidance-v0``.

    import gymnasium as gym
    import neurofuzzy.envs  # noqa: F401  (registers the id)

    env = gym.make("neurofuzzy/ObstacleAvoidance-v0", render_mode="rgb_array")
    obs, info = env.reset(seed=0)

Keyword arguments of ``gym.make`` go to :class:`neurofuzzy.envs.environment.ObstacleAvoidanceEnv`
(``scenarios``, ``action_type``, ``config``, ``render_mode``); ``gym.make_vec(..., vectorization_mode=
"vector_entry_point")`` gives the batched :class:`~neurofuzzy.envs.vector_environment.ObstacleAvoidanceVectorEnv`.
Both classes are importable from here (``from neurofuzzy.envs import ObstacleAvoidanceVectorEnv``, loaded on first
use) and from :mod:`neurofuzzy.envs.environment`.
"""

from neurofuzzy.extras import require

registration = require("gymnasium.envs.registration", "envs", "the Gymnasium environment")
register, registry = registration.register, registration.registry

ENV_ID = "neurofuzzy/ObstacleAvoidance-v0"

if ENV_ID not in registry:
    register(
        id=ENV_ID,
        entry_point="neurofuzzy.envs.environment:ObstacleAvoidanceEnv",
        vector_entry_point="neurofuzzy.envs.vector_environment:ObstacleAvoidanceVectorEnv",
        max_episode_steps=None,  # the environment truncates itself after RobotConfig.max_steps
    )

__all__ = ["ENV_ID", "ObstacleAvoidanceEnv", "ObstacleAvoidanceVectorEnv"]

_LAZY = {
    "ObstacleAvoidanceEnv": "neurofuzzy.envs.environment",
    "ObstacleAvoidanceVectorEnv": "neurofuzzy.envs.vector_environment",
}


def __getattr__(name: str):  # noqa: ANN202 - PEP 562: the classes load on first use, not at registration
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
