"""The scripted expert (neurofuzzy.world.expert)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from neurofuzzy.fuzzy.controller_file import paper_controller
from neurofuzzy.world.drives import load_demonstrations, read_drive
from neurofuzzy.world.expert import ScriptedExpert, label_trajectory, main, seeded_subset, write_drives
from neurofuzzy.world.metrics import optimal_lengths
from neurofuzzy.world.navigation import RobotConfig, attraction_angle, compose, steer, wrap_angle
from neurofuzzy.world.obstacles import Obstacles
from neurofuzzy.world.scenarios import TRAIN_PATH, Scenarios, canonical_scenario, load_scenarios
from neurofuzzy.world.scene import Scene
from neurofuzzy.world.simulator import Outcome, simulate

DT = torch.float64
CONFIG = RobotConfig()
EXPERT = ScriptedExpert(CONFIG, margin=2.0, recovery_gain=0.5)
DEMOS = Path(__file__).resolve().parent.parent / "data" / "demos"


def t(*values: float) -> torch.Tensor:
    return torch.tensor(values, dtype=DT)


def one_disc(x, y, theta, gx, gy, ox, oy, r) -> Scene:
    """The one-disc scene of ``(R,)`` tensors (the disc's columns broadcast to the poses)."""
    ox, oy, r = (v.expand_as(x) for v in (ox, oy, r))
    return Scene(x, y, theta, gx.expand_as(x), gy.expand_as(x), Obstacles.disc(ox, oy, r))


def theta_rep_label(*columns):
    return EXPERT.scene_label(one_disc(*columns))


def label(x, y, gx, gy, ox, oy, r, theta=0.0):
    return float(theta_rep_label(t(x), t(y), t(theta), t(gx), t(gy), t(ox), t(oy), t(r))[0])


def test_heads_for_the_target_when_the_way_is_clear():
    # obstacle far off the line: theta_rep is exactly 0 whatever the heading
    for theta in (0.0, 1.0, -2.5):
        assert label(0, 0, 10, 0, 5, 10, 2, theta) == 0.0
    # radius 1 + margin 2: rho = 3. The line passing 3.5 units from the centre is clear ...
    assert label(0, 0, 20, 0, 10, 3.5, 1.0) == 0.0
    # ... at 2.5 units it is inside the margin (the obstacle is left of the line: turn right, theta_rep > 0)
    assert label(0, 0, 20, 0, 10, 2.5, 1.0) > 0.0


def test_blocked_heads_for_the_tangent_point_on_the_shorter_side():
    # Obstacle slightly LEFT of the line (y = +0.5): pass it on the right, i.e. turn clockwise, theta_rep > 0.
    d = math.hypot(10.0, 0.5)
    theta_des = math.atan2(0.5, 10.0) - math.asin(5.0 / d)  # rho = 3 + margin 2; ccw around the centre
    assert label(0, 0, 20, 0, 10, 0.5, 3) == pytest.approx(math.degrees(0.0 - theta_des), abs=1e-9)
    assert label(0, 0, 20, 0, 10, -0.5, 3) == pytest.approx(-math.degrees(0.0 - theta_des), abs=1e-9)


def test_a_tie_keeps_to_the_side_the_robot_heads_for():
    # Robot, centre and target in line: both ways are equally short. Heading 0.3 rad to the left of the centre:
    # pass it on the left (clockwise round the centre, theta_rep < 0); heading to the right: the other way.
    theta_des = 0.0 + math.asin(5.0 / 10.0)
    assert label(0, 0, 20, 0, 10, 0, 3, theta=0.3) == pytest.approx(-math.degrees(theta_des), abs=1e-9)
    assert label(0, 0, 20, 0, 10, 0, 3, theta=-0.3) == pytest.approx(math.degrees(theta_des), abs=1e-9)
    # float32 agrees with float64 there (the side is not left to rounding)
    args = [torch.tensor([v], dtype=torch.float32) for v in (-43.0, 17.0, 0.3, 57.0, -33.0, 7.0, -8.0, 4.0)]
    mid = [(a + b) / 2 for a, b in ((-43.0, 57.0), (17.0, -33.0))]  # the centre, exactly between in float32
    args[5], args[6] = torch.tensor([mid[0]]), torch.tensor([mid[1]])
    assert float(theta_rep_label(*args)[0]) == pytest.approx(
        float(theta_rep_label(*(a.double() for a in args))[0]), abs=1e-3
    )


def test_recovery_inside_the_margin_turns_outwards():
    # Robot 4 units below the centre of a radius-3 obstacle (rho = 5, depth 1): tangent (ccw: +x) turned
    # outwards by beta = 0.5 * 1 rad, i.e. theta_des = -0.5 rad.
    theta_att = math.atan2(4.0, 10.0)
    assert label(10, -4, 20, 0, 10, 0, 3) == pytest.approx(math.degrees(theta_att + 0.5), abs=1e-9)
    # Deep inside (depth 4 -> beta capped at pi/2): straight away from the centre, theta_des = -pi/2.
    theta_att = math.atan2(1.0, 10.0)
    assert label(10, -1, 20, 0, 10, 0, 3) == pytest.approx(math.degrees(theta_att + math.pi / 2), abs=1e-9)


@settings(max_examples=200, deadline=None)
@given(
    angle=st.floats(-math.pi, math.pi),
    r=st.floats(1.0, 15.0),
    gx=st.floats(-80, 80),
    gy=st.floats(-80, 80),
)
def test_heading_is_continuous_across_the_margin(angle, r, gx, gy):
    rho = r + EXPERT.margin
    centre = (3.0, -2.0)
    if math.hypot(gx - centre[0], gy - centre[1]) < rho + 1:
        return
    # just outside and just inside the inflated circle, at the same bearing
    eps = 1e-7
    xs = [centre[0] + (rho + s) * math.cos(angle) for s in (eps, -eps)]
    ys = [centre[1] + (rho + s) * math.sin(angle) for s in (eps, -eps)]
    n = 2
    heading = EXPERT.scene_heading(
        one_disc(
            torch.tensor(xs, dtype=DT),
            torch.tensor(ys, dtype=DT),
            torch.zeros(n, dtype=DT),
            t(gx),
            t(gy),
            t(centre[0]),
            t(centre[1]),
            t(r),
        )
    )
    assert abs(float(wrap_angle(heading[0] - heading[1]))) < 1e-3


def random_states(n: int, seed: int):
    g = torch.Generator().manual_seed(seed)

    def u(lo, hi):
        return lo + (hi - lo) * torch.rand(n, generator=g, dtype=DT)

    return u(-40, 40), u(-40, 40), u(-math.pi, math.pi), u(-60, 60), u(-60, 60), u(-10, 10), u(-10, 10), u(2, 12)


def test_label_through_the_navigation_law_commands_the_experts_steering():
    x, y, theta, gx, gy, ox, oy, r = random_states(2000, seed=1)
    lab = theta_rep_label(x, y, theta, gx, gy, ox, oy, r)
    assert torch.isfinite(lab).all() and (lab.abs() <= 180).all()
    theta_or = compose(attraction_angle(x, y, gx, gy), lab)  # the law's own composition
    phi_law = steer(theta_or, theta, CONFIG)
    phi_expert = EXPERT.steering(one_disc(x, y, theta, gx, gy, ox, oy, r))
    torch.testing.assert_close(phi_law, phi_expert, atol=1e-12, rtol=0)
    assert (phi_expert.abs() <= CONFIG.phi_max + 1e-15).all()


def test_recovers_from_states_off_the_plan():
    # Start right next to the obstacle surface (0.3 units), facing it or grazing it: it must get away and arrive.
    angles = torch.linspace(-math.pi, math.pi, 13, dtype=DT)[:-1]
    n = angles.numel()
    r = 6.0
    sx, sy = (r + 0.3) * torch.cos(angles), (r + 0.3) * torch.sin(angles)
    s = Scenarios(
        start_x=sx,
        start_y=sy,
        start_theta=wrap_angle(angles + math.pi / 2 + 0.3),  # grazing, slightly inwards
        goal_x=torch.full((n,), 60.0, dtype=DT),
        goal_y=torch.full((n,), 5.0, dtype=DT),
        obstacle_x=torch.zeros(n, dtype=DT),
        obstacle_y=torch.zeros(n, dtype=DT),
        obstacle_r=torch.full((n,), r, dtype=DT),
        ids=[f"a{i}" for i in range(n)],
    )
    result = simulate(s, steering=EXPERT.steering, config=CONFIG)
    assert (result.outcome == Outcome.GOAL).all(), result.outcome


@pytest.mark.slow
def test_expert_reaches_every_training_scenario_with_short_paths():
    suite = load_scenarios(TRAIN_PATH)
    result = simulate(suite, steering=EXPERT.steering, config=CONFIG)
    assert (result.outcome == Outcome.GOAL).all()
    assert float(result.min_clearance.min()) >= EXPERT.margin - 0.05  # it keeps its margin
    ratio = result.path_length / optimal_lengths(suite, CONFIG)
    # within a few percent of L_opt (below 1 by up to the goal tolerance, which ends the run early)
    assert float(ratio.max()) < 1.03 and float(ratio.mean()) < 1.01
    assert float(ratio.min()) > 1.0 - (CONFIG.goal_tolerance + 0.1) / 60.0


def test_written_drives_load_with_labels_equal_to_the_experts(tmp_path):
    suite = Scenarios.concat([canonical_scenario(), load_scenarios(TRAIN_PATH).select([14, 44, 78, 143, 213])])
    result, paths = write_drives(EXPERT, suite, tmp_path / "full", decimals=None)
    assert (result.outcome == Outcome.GOAL).all() and len(paths) == 6
    data = load_demonstrations(tmp_path / "full", CONFIG)
    for d, path in enumerate(data.paths):
        drive = read_drive(path)
        rows = data.row_index[data.drive_index == d]
        scene = [
            torch.full((rows.numel(),), getattr(drive, c), dtype=DT)
            for c in ("goal_x", "goal_y", "obstacle_x", "obstacle_y", "obstacle_r")
        ]
        expected = theta_rep_label(drive.x[rows], drive.y[rows], drive.theta[rows], *scene)
        torch.testing.assert_close(data.targets[data.drive_index == d, 0], expected, atol=1e-6, rtol=0)
    assert data.summary.saturated_dropped == 0 and data.summary.samples == data.summary.seen
    assert data.saturated.any()  # the intent labels the saturated steps too (checked above with the rest)
    # The shipped rounding (1e-4 units, 1e-6 rad) keeps every sample and moves labels by < 0.01 deg.
    write_drives(EXPERT, suite, tmp_path / "rounded")
    rounded = load_demonstrations(tmp_path / "rounded", CONFIG)
    assert torch.equal(rounded.row_index, data.row_index)
    torch.testing.assert_close(rounded.targets, data.targets, atol=0.01, rtol=0)
    torch.testing.assert_close(rounded.inputs, data.inputs, atol=0.01, rtol=0)


def test_label_trajectory_asks_the_expert_in_the_states_another_controller_visited():
    suite = load_scenarios(TRAIN_PATH).select([0, 7, 14])
    result = simulate(suite, paper_controller(dtype=DT), config=CONFIG, record=True)
    tr = result.trajectory
    labels = label_trajectory(EXPERT, tr, suite)
    for k in range(3):
        rows = (tr.active[:, k] & tr.seen[:, k]).nonzero().reshape(-1)
        mine = labels.scenario == k
        assert labels.step[mine].tolist() == rows.tolist() and rows.numel() > 0
        one = suite.select(k)
        scene = [
            getattr(one, c).expand(rows.numel()) for c in ("goal_x", "goal_y", "obstacle_x", "obstacle_y", "obstacle_r")
        ]
        expected = theta_rep_label(tr.x[rows, k], tr.y[rows, k], tr.theta[rows, k], *scene)
        # the labels are computed in one batch, `expected` on this scenario's rows: equal within rounding
        torch.testing.assert_close(labels.targets[mine, 0], expected, atol=1e-9, rtol=0)
        torch.testing.assert_close(labels.inputs[mine, 0], tr.theta_obs[rows, k], atol=1e-12, rtol=0)
        torch.testing.assert_close(labels.inputs[mine, 1], tr.d_obs[rows, k], atol=1e-12, rtol=0)
    # the paper's table drives differently from the expert: the labels are not its own theta_rep
    own = tr.theta_rep.T[(tr.active & tr.seen).T]
    assert float((own - labels.targets[:, 0]).abs().max()) > 5.0


def test_command_line_records_the_seeded_choice(tmp_path):
    out = tmp_path / "demos"
    code = main(["--scenarios", str(TRAIN_PATH), "--out", str(out), "--count", "3", "--seed", "5"])
    assert code == 0
    ids = load_scenarios(TRAIN_PATH).ids
    assert sorted(p.name for p in out.iterdir()) == [f"{ids[i]}.csv" for i in seeded_subset(300, 3, 5)]
    assert seeded_subset(300, 3, 5) != seeded_subset(300, 3, 6)
    assert seeded_subset(10, None, 0) == list(range(10))


def test_shipped_demonstrations():
    # The 40 one-obstacle drives (train-*.csv); the 40 cluttered ones are checked in test_expert_cluttered.py.
    everything = load_demonstrations(DEMOS, CONFIG)
    data = everything.subset([i for i, p in enumerate(everything.paths) if Path(p).name.startswith("train-")])
    ids = load_scenarios(TRAIN_PATH).ids
    assert sorted(Path(p).stem for p in data.paths) == [ids[i] for i in seeded_subset(300, 40, 0)]
    s = data.summary
    assert s.drives == 40 and s.samples > 10_000 and s.saturated_dropped == 0
    assert sum(p.stat().st_size for p in DEMOS.glob("train-*.csv")) < 5_000_000
    # The drives are the training scenarios' own: first pose and scene as in train.csv (to the rounding).
    suite = load_scenarios(TRAIN_PATH).select(seeded_subset(300, 40, 0))
    mine = data.scenarios()
    for c in ("start_x", "start_y", "start_theta", "goal_x", "obstacle_r"):
        torch.testing.assert_close(getattr(mine, c), getattr(suite, c), atol=1e-4, rtol=0)


def test_the_deprecated_loose_calls_warn_and_agree_with_the_scene_calls():
    x, y, theta, gx, gy, ox, oy, r = random_states(300, seed=5)
    with pytest.warns(DeprecationWarning, match="scene_label"):
        old = EXPERT.theta_rep_label(x, y, theta, gx, gy, ox, oy, r)
    torch.testing.assert_close(old, theta_rep_label(x, y, theta, gx, gy, ox, oy, r), atol=1e-9, rtol=0)
    with pytest.warns(DeprecationWarning, match="scene_heading"):
        old = EXPERT.desired_heading(x, y, gx, gy, ox, oy, r, heading=theta)
    torch.testing.assert_close(old, EXPERT.scene_heading(one_disc(x, y, theta, gx, gy, ox, oy, r)), atol=1e-9, rtol=0)
