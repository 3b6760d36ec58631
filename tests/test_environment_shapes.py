"""The Gymnasium environments among walls and polygons, with a car's body and the simulated scan: the vector env
against the one-robot env, both against shapely, and the disc-only vector env against its recorded outputs."""

import math
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
import torch
from shapely import wkt
from shapely.geometry import LineString, Point, Polygon

import neurofuzzy.envs
from neurofuzzy.envs import ObstacleAvoidanceVectorEnv
from neurofuzzy.envs.environment import ObstacleAvoidanceEnv
from neurofuzzy.world.navigation import RobotConfig
from neurofuzzy.world.scenarios import SCENARIO_DIR, load_scenarios

CAR = RobotConfig(length=2.6, width=1.2, rear_overhang=0.3)
SCAN = RobotConfig(perception="scan")
NOISY = replace(SCAN, scan_noise_std=0.05, scan_dropout=0.02)
#: Rooms where a straight drive ends soon (a wall, a polygon or a disc within 100-240 steps).
SHORT_ROOMS = [0, 5, 6, 11]


@pytest.fixture(scope="module")
def rooms():
    return load_scenarios(SCENARIO_DIR / "rooms-train.csv").select(SHORT_ROOMS)


def drive_one(suite, i, config, actions):
    """The one-robot env on row i with ``actions(k)`` (steering, rad) until the episode ends: (observations
    (T+1, 5), info, path)."""
    env = ObstacleAvoidanceEnv(suite, action_type="steering", config=config)
    obs, _ = env.reset(seed=0, options={"index": i})
    seq, k = [obs], 0
    while True:
        obs, _, terminated, truncated, info = env.step(np.array([actions(k, 0)]))
        seq.append(obs)
        k += 1
        if terminated or truncated:
            return np.array(seq), info, env.path


def drive_vector(suite, n, config, actions, seed=0):
    """The vector env with ``actions(k, robot)`` until every robot's first episode has ended: each robot's suite
    row, observations (T+1, 5) and first final info (outcome, steps)."""
    env = ObstacleAvoidanceVectorEnv(n, suite, action_type="steering", config=config)
    obs, _ = env.reset(seed=seed)
    rows = env.index.tolist()
    seqs, ends, k = [[o] for o in obs], [None] * n, 0
    while any(e is None for e in ends):
        a = np.array([[actions(k, r)] for r in range(n)])
        obs, _, terminated, truncated, info = env.step(a)
        k += 1
        last = info.get("final_obs", obs)
        for r in range(n):
            if ends[r] is None:
                seqs[r].append(last[r])
                if terminated[r] or truncated[r]:
                    ends[r] = (str(info["final_info"]["outcome"][r]), int(info["final_info"]["steps"][r]))
    return rows, [np.array(s) for s in seqs], ends


def straight(k, r):
    return 0.0


def world_of(suite, i):
    """Shapely's view of row i: (walls and polygons, [(centre, r), ...] discs)."""
    shapes = list(wkt.loads(suite.shapes[i]).geoms)
    first = [(suite.obstacle_x[i], suite.obstacle_y[i], suite.obstacle_r[i])]
    extra = [] if suite.extra_obstacles is None else [tuple(e) for e in suite.extra_obstacles[i]]
    discs = [(Point(float(x), float(y)), float(r)) for x, y, r in first + extra if not math.isnan(float(r))]
    return shapes, discs


def clearance(geom, shapes, discs):
    """Shapely distance from ``geom`` to the nearest wall, polygon or disc (0 when touching)."""
    return min([geom.distance(s) for s in shapes] + [max(geom.distance(c) - r, 0.0) for c, r in discs])


def car_box(x, y, theta, config=CAR):
    c, s = math.cos(theta), math.sin(theta)
    ahead, behind, half = config.length - config.rear_overhang, -config.rear_overhang, config.width / 2
    return Polygon([(x + c * u - s * v, y + s * u + c * v) for u, v in
                    ((behind, -half), (ahead, -half), (ahead, half), (behind, half))])  # fmt: skip


def test_the_vector_env_hits_the_walls_the_one_robot_env_hits(rooms):
    rows, seqs, ends = drive_vector(rooms, 6, RobotConfig(), straight)
    alone = {i: drive_one(rooms, i, RobotConfig(), straight) for i in set(rows)}
    kinds = set()
    for r, i in enumerate(rows):
        obs, info, path = alone[i]
        assert ends[r] == (info["outcome"], info["steps"]) and info["outcome"] == "collision"
        np.testing.assert_allclose(seqs[r], obs, atol=1e-4, rtol=0)
        # shapely: the last step's chord meets an obstacle, the path before it touches none
        shapes, discs = world_of(rooms, i)
        assert clearance(LineString(path[-2:]), shapes, discs) == 0.0
        assert clearance(LineString(path[:-1]), shapes, discs) > 0.0
        kinds |= {g.geom_type for g in shapes if g.intersects(LineString(path[-2:]))}
    assert kinds == {"LineString", "Polygon"}  # rows 0 and 3 end at a wall, 1 and 2 at a polygon


def test_a_car_body_hits_the_wall_earlier_than_the_point(rooms):
    rows, _, ends = drive_vector(rooms, 4, CAR, straight)
    alone = {i: (drive_one(rooms, i, CAR, straight), drive_one(rooms, i, RobotConfig(), straight)) for i in set(rows)}
    for r, i in enumerate(rows):
        (_, car, path), (_, point, _) = alone[i]
        assert ends[r] == (car["outcome"], car["steps"]) == ("collision", car["steps"])
        assert car["steps"] < point["steps"]
        # shapely: the body swept over the last step (a translation: the hull of its two boxes) meets an obstacle;
        # the body at every earlier pose touches none
        theta = float(rooms.start_theta[i])
        shapes, discs = world_of(rooms, i)
        swept = car_box(*path[-2], theta).union(car_box(*path[-1], theta)).convex_hull
        assert clearance(swept, shapes, discs) == 0.0
        assert min(clearance(car_box(*p, theta), shapes, discs) for p in path[-12:-1]) > 0.0


def wavy(k, r):
    return 0.4 * math.sin(0.03 * k + r)


def test_scan_observations_match_the_one_robot_envs(rooms):
    rows, seqs, ends = drive_vector(rooms, 4, SCAN, wavy)
    beam = 180.0 / (SCAN.scan_beams - 1)
    for r, i in enumerate(rows):
        obs, info, _ = drive_one(rooms, i, SCAN, lambda k, _, r=r: wavy(k, r))
        assert ends[r] == (info["outcome"], info["steps"])
        close = np.abs(seqs[r] - obs).max(axis=1) <= 1e-4
        assert close.mean() >= 0.99  # a beam chosen one apart by rounding moves theta_obs by its spacing
        assert np.abs(seqs[r][:, 0] - obs[:, 0]).max() <= beam + 1e-4
        assert int(obs[:, 2].sum()) > len(obs) // 2  # the walls are in view most of the time


def test_a_noisy_scan_is_reproduced_by_the_seed_and_differs_from_the_noiseless_one(rooms):
    def run(config, seed):
        env = ObstacleAvoidanceVectorEnv(4, rooms, action_type="steering", config=config)
        out = [env.reset(seed=seed)[0]]
        out += [env.step(np.full((4, 1), 0.1))[0] for _ in range(40)]
        return np.array(out)

    a, b, other, clean = run(NOISY, 5), run(NOISY, 5), run(NOISY, 6), run(SCAN, 5)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, other)
    seen = (a[..., 2] > 0) & (clean[..., 2] > 0)
    noise = (a[..., 1] - clean[..., 1])[seen]
    assert 0.01 < noise.std() < 0.2  # sigma 0.05 on the nearest of the returns near the nearest point
    one = ObstacleAvoidanceEnv(rooms, config=NOISY)
    first = [one.reset(seed=3)[0]] + [one.step(np.array([0.0]))[0] for _ in range(20)]
    again = [one.reset(seed=3)[0]] + [one.step(np.array([0.0]))[0] for _ in range(20)]
    assert np.array_equal(np.array(first), np.array(again))


def test_d_obs_from_the_body_is_the_vector_envs_too_and_nearer_than_the_axles(rooms):
    body = replace(CAR, d_obs_from="body")
    ref, from_body = drive_one(rooms, 0, CAR, straight)[0], drive_one(rooms, 0, body, straight)[0]
    _, seqs, _ = drive_vector(rooms.select([0]), 2, body, straight)
    np.testing.assert_allclose(seqs[0], from_body, atol=1e-4, rtol=0)
    seen = (ref[:, 2] > 0) & (from_body[:, 2] > 0)
    assert seen.mean() > 0.9
    assert (from_body[seen, 1] <= ref[seen, 1] + 1e-4).all()  # the body holds the reference point
    # head-on into the wall at the end: contact for the body, its 2.3 units of reach (and a little) for the axle
    assert from_body[-1, 1] == pytest.approx(0.0, abs=0.1) and ref[-1, 1] == pytest.approx(2.3, abs=0.2)


def test_make_vec_takes_shapes_and_the_one_robot_env_draws_them(rooms):
    vec = gym.make_vec(neurofuzzy.envs.ENV_ID, num_envs=3, vectorization_mode="vector_entry_point",
                       scenarios=rooms, config=CAR)  # fmt: skip
    obs, _ = vec.reset(seed=0)
    assert obs.shape == (3, 5) and vec.observation_space.contains(obs)
    env = ObstacleAvoidanceEnv(rooms, render_mode="rgb_array")
    env.reset(seed=0, options={"index": 0})
    assert (env.render() == 90).all(axis=-1).sum() > 400  # the walls, in dark grey


# Recorded from the vector env before it took shapes (commit 8014942): 8 robots, reset(seed=7), the actions of
# _wavy_actions; after 40 and 400 steps each robot's theta_obs (deg), d_obs, d_goal (units), its suite row and
# step count; and every episode that ended: (step, robot, outcome, steps).
BEFORE = {
    40: {
        "theta_obs": [
            13.661717540953356,
            -6.253514260601414,
            85.70960785487735,
            -11.750867441059425,
            7.24221536992501,
            -28.28247795654039,
            55.25110553063488,
            -58.09696441803761,
        ],
        "d_obs": [
            16.77301866098559,
            23.42025975827709,
            22.876450048206422,
            14.398766943861354,
            22.42479756409308,
            23.13289646393047,
            17.129785899815133,
            20.597156871777706,
        ],
        "d_goal": [
            109.11054501254628,
            85.00654696011715,
            56.21446916629692,
            95.52293661398832,
            85.29496154050433,
            58.088153385752314,
            59.24268590330848,
            76.20259804595132,
        ],
        "index": [283, 187, 205, 269, 173, 232, 250, 67],
        "steps": [40, 40, 40, 40, 40, 40, 40, 40],
    },
    400: {
        "theta_obs": [
            33.35918515023634,
            -23.427242775040902,
            -12.641231668600847,
            6.103007028292926,
            43.57660155324068,
            53.743979308315566,
            -16.241583406168164,
            -42.37215720632018,
        ],
        "d_obs": [
            17.004234535989646,
            22.112356780900168,
            17.047432178980316,
            3.289824146586705,
            18.39401997198935,
            25.126599164799998,
            28.44039919413587,
            16.544839436174406,
        ],
        "d_goal": [
            76.51660020965835,
            95.53033374823991,
            57.46054001286548,
            62.974616317666836,
            80.3910068595289,
            115.99113856893703,
            93.62364535359556,
            43.60311962210096,
        ],
        "index": [283, 90, 85, 269, 16, 273, 262, 67],
        "steps": [400, 97, 57, 400, 111, 39, 44, 400],
    },
}
BEFORE_ENDS = [
    (289, 4, "collision", 289),
    (303, 1, "collision", 303),
    (343, 2, "collision", 343),
    (356, 6, "collision", 356),
    (361, 5, "collision", 361),
]


def _wavy_actions(k):
    return (40 * np.sin(0.05 * k + np.arange(8))).reshape(8, 1)


def test_the_disc_only_vector_env_gives_what_it_gave_before_shapes():
    env = ObstacleAvoidanceVectorEnv(8)
    env.reset(seed=7)
    ends = []
    for k in range(1, 401):
        obs, _, _, _, info = env.step(_wavy_actions(k))
        if "final_info" in info:
            m = info["_final_obs"]
            f = info["final_info"]
            ends += [
                (k, int(i), str(o), int(n))
                for i, o, n in zip(m.nonzero()[0], f["outcome"][m], f["steps"][m], strict=True)
            ]
        if k in BEFORE:
            want = BEFORE[k]
            p, _, d_goal = env._last
            for name, got in (("theta_obs", p.theta_obs), ("d_obs", p.d_obs), ("d_goal", d_goal)):
                np.testing.assert_allclose(got.numpy(), want[name], atol=1e-9, rtol=0, err_msg=name)
            assert env.index.tolist() == want["index"] and env.steps.tolist() == want["steps"]
            np.testing.assert_allclose(obs[:, 1], np.asarray(want["d_obs"], dtype=np.float32), rtol=1e-6)
    assert ends == BEFORE_ENDS


@pytest.mark.parametrize("radius", [0.0, 0.4])
def test_the_body_sweep_skipped_far_from_obstacles_misses_no_hit(rooms, radius):
    from neurofuzzy.envs.physics import clearance_at, swept_hits
    from neurofuzzy.world.body import swept_body_hits
    from neurofuzzy.world.kinematics import integrate

    config = replace(CAR, robot_radius=radius)
    g = torch.Generator().manual_seed(0)
    n = 4000
    world = rooms.obstacles().select(torch.randint(len(rooms), (n,), generator=g))
    seg = world.segments[torch.arange(n), torch.randint(world.segments.shape[1], (n,), generator=g)]
    t = torch.rand(n, generator=g, dtype=torch.float64)
    x0 = seg[:, 0] + t * (seg[:, 2] - seg[:, 0]) + 6 * torch.rand(n, generator=g, dtype=torch.float64) - 3
    y0 = seg[:, 1] + t * (seg[:, 3] - seg[:, 1]) + 6 * torch.rand(n, generator=g, dtype=torch.float64) - 3
    theta0 = 2 * math.pi * torch.rand(n, generator=g, dtype=torch.float64)
    phi = (2 * torch.rand(n, generator=g, dtype=torch.float64) - 1) * config.phi_max
    x, y, theta = integrate(x0, y0, theta0, phi, config)
    now = clearance_at(world, x, y, theta, config)
    every = swept_body_hits(world, (x0, y0), x, y, theta, config)
    gated = swept_hits(world, (x0, y0), x, y, theta, config, now, clearance_at(world, x0, y0, theta0, config))
    assert torch.equal(gated, every)
    assert int(every.sum()) > 100 and int((every & (now > 0)).sum()) > 0  # hits, some only on the way


@pytest.mark.parametrize("beyond_goal", ["repel", "ignore"])
def test_an_obstacle_beyond_the_target_repels_unless_ignored(beyond_goal):
    from neurofuzzy.world.scenarios import Scenarios

    t = lambda *v: torch.tensor(v, dtype=torch.float64)  # noqa: E731
    # heading at the target 5 units ahead, a disc 10 units ahead (its surface 9 away): beyond the target
    suite = Scenarios(t(0.0), t(0.0), t(0.0), t(5.0), t(0.0), t(10.0), t(0.0), t(1.0), ids=["beyond"])
    config = RobotConfig(beyond_goal=beyond_goal)
    vec = ObstacleAvoidanceVectorEnv(1, suite, config=config)
    one = ObstacleAvoidanceEnv(suite, config=config)
    vec.reset(seed=0), one.reset(seed=0)
    a, b = vec.step(np.full((1, 1), 60.0))[0][0], one.step(np.array([60.0]))[0]
    np.testing.assert_allclose(a, b, atol=1e-5, rtol=0)
    turned = abs(float(a[3])) > 0.5  # alpha_att (deg) after one step
    assert a[2] == 1.0 and turned == (beyond_goal == "repel")


def test_the_one_robot_env_with_shapes_a_body_and_a_noisy_scan_passes_gymnasiums_checker():
    from gymnasium.utils.env_checker import check_env

    env = ObstacleAvoidanceEnv(SCENARIO_DIR / "rooms-train.csv", config=replace(NOISY, length=2.6, width=1.2,
                               rear_overhang=0.3), render_mode="rgb_array")  # fmt: skip
    check_env(env, skip_render_check=False)  # reset(seed=...) determinism included


@pytest.mark.parametrize("env_class, args", [("ObstacleAvoidanceEnv", ()), ("ObstacleAvoidanceVectorEnv", (2,))])
def test_the_environments_refuse_the_plan_attractor_in_one_line(env_class, args):
    from neurofuzzy.world.navigation import DEFAULT_CONFIG

    with pytest.raises(ValueError, match=f"^{env_class}: attractor 'plan' is not supported here"):
        getattr(neurofuzzy.envs, env_class)(*args, config=replace(DEFAULT_CONFIG, attractor="plan"))
