"""The scripted expert among several obstacles: plans on the tangent graph, labels any state, succeeds."""

import math

import pytest
import torch

from neurofuzzy.world.expert import ScriptedExpert, label_trajectory
from neurofuzzy.world.metrics import suite_metrics
from neurofuzzy.world.navigation import RobotConfig, compose, steer
from neurofuzzy.world.obstacles import Obstacles
from neurofuzzy.world.scenarios import (
    CLUTTERED_TEST_PATH,
    CLUTTERED_TRAIN_PATH,
    CLUTTERED_VALIDATION_PATH,
    generate_cluttered,
    load_scenarios,
)
from neurofuzzy.world.scene import Scene
from neurofuzzy.world.simulator import simulate

CFG = RobotConfig()
EXPERT = ScriptedExpert(CFG)
F64 = torch.float64


def _scene(x, y, theta, goal, discs):
    obs = torch.tensor([discs], dtype=F64).expand(len(x), -1, -1)
    t = lambda v: torch.as_tensor(v, dtype=F64)  # noqa: E731
    n = len(x)
    return Scene(t(x), t(y), t(theta), t([goal[0]] * n), t([goal[1]] * n), Obstacles.from_discs(obs))


def test_one_disc_formula_agrees_with_the_tangent_graph_on_one_disc():
    g = torch.Generator().manual_seed(3)
    x, y, th = (torch.randn(100, generator=g, dtype=F64) * 30 for _ in range(3))
    gx, gy, ox, oy = torch.full_like(x, 60.0), torch.full_like(x, 5.0), torch.full_like(x, 20.0), torch.zeros_like(x)
    r = torch.full_like(x, 6.0)
    scene = Scene(x, y, th, gx, gy, Obstacles.disc(ox, oy, r))
    assert scene.obstacles.single
    formula = EXPERT.scene_label(scene)  # the module table's formula (the fast path)
    graph = EXPERT.plan_graph(gx, gy, scene.obstacles.discs, scene.obstacles.disc_mask)
    # Outside the inflated disc (rho = 6 + margin 2) both plan the same tangent; inside, each recovers its own way.
    outside = torch.hypot(x - 20.0, y) > 6.0 + EXPERT.margin + 0.1
    assert int(outside.sum()) > 80
    torch.testing.assert_close(EXPERT.scene_label(scene, graph)[outside], formula[outside], rtol=0, atol=1e-6)


def test_free_line_means_no_repulsion_and_a_blocked_one_heads_for_a_tangent():
    discs = [(30.0, 0.0, 5.0), (60.0, 30.0, 5.0)]
    # from (0, 20) the line to the goal (100, 0) passes 17 units from the first disc: free -> theta_rep = 0
    # from (0, 0) it runs through the first disc's centre: the expert heads for a tangent of the inflated disc
    s = _scene([0.0, 0.0], [20.0, 0.0], [0.0, 0.0], (100.0, 0.0), discs)
    lab = EXPERT.scene_label(s)
    assert float(lab[0]) == 0.0
    rho = 5.0 + EXPERT.margin
    assert abs(float(lab[1])) == pytest.approx(math.degrees(math.asin(rho / 30.0)), abs=1e-9)


def test_labels_reproduce_the_experts_steering_through_the_law():
    s = generate_cluttered(20, seed=5)
    res = simulate(s, steering=EXPERT.steering, config=CFG, record=True)
    labels = label_trajectory(EXPERT, res.trajectory, s, stride=5)
    tr = res.trajectory
    assert labels.inputs.shape[0] > 500
    step, k = labels.step, labels.scenario
    theta_att = torch.atan2(s.goal_y[k] - tr.y[step, k], s.goal_x[k] - tr.x[step, k])
    phi = steer(compose(theta_att, labels.targets[:, 0]), tr.theta[step, k], CFG)
    torch.testing.assert_close(phi, tr.phi[step, k], rtol=0, atol=1e-9)


def test_a_shared_graph_gives_the_same_label_as_a_graph_per_state():
    s = generate_cluttered(6, seed=8)
    world = s.obstacles()
    graph = EXPERT.plan_graph(s.goal_x, s.goal_y, world.discs, world.disc_mask)
    g = torch.Generator().manual_seed(0)
    rows = torch.arange(6).repeat_interleave(20)
    x = s.start_x[rows] + 30 * torch.rand(120, generator=g, dtype=F64)
    y = s.start_y[rows] + 30 * torch.rand(120, generator=g, dtype=F64)
    th = torch.rand(120, generator=g, dtype=F64) * 6 - 3
    scene = Scene(x, y, th, s.goal_x[rows], s.goal_y[rows], world.select(rows))
    shared = EXPERT.scene_label(scene, graph, rows)
    alone = EXPERT.scene_label(scene)
    torch.testing.assert_close(shared, alone, rtol=0, atol=1e-9)
    assert bool(torch.isfinite(shared).all())


def test_shipped_cluttered_drives_are_the_experts_own():
    from pathlib import Path

    from neurofuzzy.world.drives import load_demonstrations
    from neurofuzzy.world.expert import seeded_subset

    demos = Path(__file__).resolve().parent.parent / "data" / "demos-cluttered"
    everything = load_demonstrations(demos, CFG)
    assert len(everything.paths) == 40
    picked = [i for i, p in enumerate(everything.paths) if Path(p).name.startswith("cluttered-train-")]
    data = everything.subset(picked)
    ids = load_scenarios(CLUTTERED_TRAIN_PATH).ids
    assert sorted(Path(p).stem for p in data.paths) == [ids[i] for i in seeded_subset(300, 40, 0)]
    assert data.summary.saturated_dropped == 0 and data.summary.samples > 20_000
    suite = load_scenarios(CLUTTERED_TRAIN_PATH).select(seeded_subset(300, 40, 0))
    mine = data.scenarios()
    assert mine.n_obstacles.tolist() == suite.n_obstacles.tolist()
    torch.testing.assert_close(mine.obstacles().discs, suite.obstacles().discs, atol=1e-4, rtol=0)
    assert sum(p.stat().st_size for p in demos.glob("cluttered-train-*.csv")) < 6_000_000


@pytest.mark.slow
@pytest.mark.parametrize("path", [CLUTTERED_TRAIN_PATH, CLUTTERED_VALIDATION_PATH, CLUTTERED_TEST_PATH])
def test_expert_succeeds_on_the_shipped_cluttered_suites(path):
    s = load_scenarios(path)
    m = suite_metrics(simulate(s, steering=EXPERT.steering, config=CFG), s, CFG)
    assert m["success_rate"] >= 0.995 and m["collision_rate"] == 0.0
    assert m["min_clearance"] > 1.5  # it keeps (about) its margin of 2 from every surface
