"""Gymnasium environment throughput: single-environment steps/s beside gymnasium's CartPole-v1, in one run.

    python bench/bench_env.py [--steps 20000] [--repeats 3] [--num-envs 1000] [--vector-only] [--disc-only]

Both environments come from ``gymnasium.make`` (so both carry gymnasium's default wrappers) and take random
actions drawn from their action spaces before the clock starts (``Box.sample()`` alone costs ~35 us, more than a
step), resetting when an episode ends; the median over ``--repeats`` is printed, and their ratio.
Also: ``neurofuzzy/ObstacleAvoidance-v0`` driven by the paper's Table 1 as a numpy policy
(:func:`neurofuzzy.envs.environment.numpy_controller`), and the vector environment's robot-steps/s with
``--num-envs`` robots: on the default cluttered suite (discs), and unless ``--disc-only`` also in the rooms suite
(walls and polygons) with the point robot, a car's body (2.6 x 1.2, rear overhang 0.3) and the simulated scan
(181 beams, noiseless and noisy: sigma 0.05, 2 % dropouts), and on the cluttered suite with the scan.
``--vector-only`` skips the single environments. Timings on a shared machine: compare within one run.
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import numpy as np
import torch

import neurofuzzy.envs  # noqa: F401  (registers the id)
from neurofuzzy.envs.environment import numpy_controller
from neurofuzzy.fuzzy.controller_file import paper_controller
from neurofuzzy.world.navigation import RobotConfig
from neurofuzzy.world.scenarios import SCENARIO_DIR

ROOMS = SCENARIO_DIR / "rooms-train.csv"
CAR = RobotConfig(length=2.6, width=1.2, rear_overhang=0.3)
SCAN = RobotConfig(perception="scan")
NOISY = RobotConfig(perception="scan", scan_noise_std=0.05, scan_dropout=0.02)
#: (label, make_vec keyword arguments) of the vector env's rows beyond the default one.
SHAPE_CASES = [
    ("rooms, point", {"scenarios": ROOMS}),
    ("rooms, car body", {"scenarios": ROOMS, "config": CAR}),
    ("rooms, scan", {"scenarios": ROOMS, "config": SCAN}),
    ("rooms, noisy scan", {"scenarios": ROOMS, "config": NOISY}),
    ("cluttered, scan", {"config": SCAN}),
]


def steps_per_second(env: gym.Env, steps: int, policy=None) -> float:
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(steps)] if policy is None else None
    obs, _ = env.reset(seed=0)
    t0 = time.perf_counter()
    for i in range(steps):
        action = actions[i] if policy is None else policy(obs)
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            obs, _ = env.reset()
    return steps / (time.perf_counter() - t0)


def median_rate(make, steps: int, repeats: int, policy=None) -> float:
    return statistics.median(steps_per_second(make(), steps, policy) for _ in range(repeats))


def vector_rate(num_envs: int, steps: int, repeats: int, **kwargs) -> float:
    env = gym.make_vec("neurofuzzy/ObstacleAvoidance-v0", num_envs=num_envs, vectorization_mode="vector_entry_point",
                       **kwargs)  # fmt: skip
    env.reset(seed=0)
    env.action_space.seed(0)
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(steps):
            env.step(env.action_space.sample())
        rates.append(num_envs * steps / (time.perf_counter() - t0))
    return statistics.median(rates)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--num-envs", type=int, default=1000)
    ap.add_argument("--vector-only", action="store_true", help="skip the single environments")
    ap.add_argument("--disc-only", action="store_true", help="the vector env on the default (disc) suite only")
    a = ap.parse_args()
    torch.set_num_threads(1)
    print(f"gymnasium {gym.__version__}, median of {a.repeats} repeats, 1 torch thread")
    if not a.vector_only:
        ours = median_rate(lambda: gym.make("neurofuzzy/ObstacleAvoidance-v0"), a.steps, a.repeats)
        cart = median_rate(lambda: gym.make("CartPole-v1"), a.steps, a.repeats)
        table = numpy_controller(paper_controller(dtype=torch.float64))

        def fuzzy(obs: np.ndarray) -> np.ndarray:
            return np.array([table(float(obs[0]), float(obs[1]))], dtype=np.float32)

        driven = median_rate(lambda: gym.make("neurofuzzy/ObstacleAvoidance-v0"), a.steps, a.repeats, fuzzy)
        print(f"{a.steps:,d} steps each")
        print(f"CartPole-v1                                 {cart:10,.0f} steps/s")
        print(f"neurofuzzy/ObstacleAvoidance-v0 (random)    {ours:10,.0f} steps/s   CartPole/ours {cart / ours:.2f}x")
        print(
            f"neurofuzzy/ObstacleAvoidance-v0 (Table 1)   {driven:10,.0f} steps/s   CartPole/ours {cart / driven:.2f}x"
        )
    vec = vector_rate(a.num_envs, 200, a.repeats)
    print(f"vector env, {a.num_envs:,d} robots, 200 steps       {vec:10,.0f} robot-steps/s   (cluttered, discs)")
    for label, kwargs in [] if a.disc_only else SHAPE_CASES:
        rate = vector_rate(a.num_envs, 200, a.repeats, **kwargs)
        print(f"vector env, {a.num_envs:,d} robots, 200 steps       {rate:10,.0f} robot-steps/s   ({label})")


if __name__ == "__main__":
    main()
