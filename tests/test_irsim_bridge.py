"""The IR-SIM bridge: its sign, frame, lag and sensor conventions on hand cases, and its command line (headless)."""

import math
import sys

import numpy as np
import pytest
import torch

pytest.importorskip("irsim")

from neurofuzzy.export.fis import write_fis  # noqa: E402
from neurofuzzy.fuzzy.controller_file import paper_controller  # noqa: E402
from neurofuzzy.irsim import MISSING, IrsimMissingError, require_irsim  # noqa: E402
from neurofuzzy.irsim.__main__ import main  # noqa: E402
from neurofuzzy.irsim.bridge import LawPolicy, drive, load_policy  # noqa: E402
from neurofuzzy.irsim.conventions import (  # noqa: E402
    POINT_CAR,
    Car,
    law_pose,
    rear_pose,
    robot_problems,
    scan_from_message,
)
from neurofuzzy.irsim.worlds import circle, dump_world, world_dict  # noqa: E402
from neurofuzzy.world.navigation import DEFAULT_CONFIG  # noqa: E402


def write(tmp_path, name, world):
    path = tmp_path / f"{name}.yaml"
    path.write_text(dump_world(world))
    return path


def constant(theta_rep_deg):
    """A repulsive controller that always answers ``theta_rep_deg``."""
    return lambda inputs: torch.full((inputs.shape[0], 1), float(theta_rep_deg), dtype=inputs.dtype)


@pytest.fixture
def left_world(tmp_path):
    """The car at the origin heading +x, a disc of radius 2 centred at (10, 5): ahead and to the left."""
    return write(tmp_path, "left", world_dict((0.0, 0.0, 0.0), (40.0, 0.0), [circle(10.0, 5.0, 2.0)], Car()))


def first_row(run):
    return {k: v[0] for k, v in run.record.items()}


def test_an_obstacle_on_the_left_gives_a_negative_theta_obs(left_world):
    run = drive(left_world, LawPolicy(constant(0.0)), record=True)
    row = first_row(run)
    # the nearest surface point of the disc lies on the line to its centre: bearing atan2(5, 10) left of ahead
    bearing = math.degrees(math.atan2(5.0, 10.0))
    assert row["seen"] and row["theta_obs"] < 0
    assert row["theta_obs"] == pytest.approx(-bearing, abs=1.0)  # one beam spacing
    assert row["d_obs"] == pytest.approx(math.hypot(10.0, 5.0) - 2.0, abs=0.05)
    exact = first_row(drive(left_world, LawPolicy(constant(0.0)), record=True, sensing="exact"))
    assert exact["theta_obs"] == pytest.approx(-bearing, abs=1e-9)


def test_a_positive_theta_rep_turns_the_car_clockwise_in_irsim(left_world):
    run = drive(left_world, LawPolicy(constant(20.0)), record=True)
    rec = run.record
    assert rec["phi_command"][0] < 0  # theta_or = theta_att - 20 deg: steer right
    # native lag: the first step turns with the initial steering angle 0, the next ones with the command
    assert rec["theta"][1] == pytest.approx(0.0, abs=1e-12)
    assert rec["theta"][5] < -0.01 and rec["y"][10] < 0


def test_the_lag_native_applies_the_previous_command_compensate_this_one(left_world):
    native = drive(left_world, LawPolicy(constant(20.0)), record=True).record
    assert native["phi"][0] == 0.0
    np.testing.assert_allclose(native["phi"][1:40], native["phi_command"][:39], atol=1e-15)
    comp = drive(left_world, LawPolicy(constant(20.0)), record=True, lag="compensate").record
    np.testing.assert_allclose(comp["phi"][:40], comp["phi_command"][:40], atol=1e-15)
    # compensated, the heading after one step is eq. 1's with the command: v tan(phi) / l * dt
    expect = DEFAULT_CONFIG.speed * math.tan(comp["phi_command"][0]) / DEFAULT_CONFIG.wheelbase * DEFAULT_CONFIG.dt
    assert comp["theta"][1] == pytest.approx(expect, rel=1e-12)


def test_the_law_point_ahead_of_the_rear_axle(tmp_path):
    car = Car(law_offset=2.0)
    world = world_dict((5.0, 1.0, 0.5), (40.0, 0.0), [circle(20.0, 20.0, 2.0)], car)
    xr, yr, _ = world["robot"][0]["state"][:3]
    assert (xr, yr) == pytest.approx((5.0 - 2.0 * math.cos(0.5), 1.0 - 2.0 * math.sin(0.5)))
    assert law_pose(np.array([[xr], [yr], [0.5], [0.0]]), 2.0) == pytest.approx((5.0, 1.0, 0.5))
    assert rear_pose(5.0, 1.0, 0.5, 0.0) == (5.0, 1.0, 0.5)
    run = drive(write(tmp_path, "ahead", world), LawPolicy(constant(0.0)), record=True)
    assert run.start == pytest.approx((5.0, 1.0, 0.5))  # read back from the world's custom block
    assert run.record["rear_x"][0] == pytest.approx(xr)


def test_scan_message_invalid_beams_are_inf_and_ranges_are_copied():
    ranges = np.array([3.0, 30.0, 4.0])
    valid = np.array([True, False, True])
    msg = {"ranges": ranges, "valid": valid, "angle_min": -0.1, "angle_increment": 0.1, "range_min": 0.0,
           "range_max": 30.0}  # fmt: skip
    scan = scan_from_message(msg)
    ranges[0], valid[2] = 99.0, False  # IR-SIM rewrites its arrays in place at the next step
    assert scan.ranges.tolist() == [3.0, math.inf, 4.0]


def test_a_world_that_leaves_the_wheelbase_and_the_steering_limit_to_irsim_is_named(tmp_path):
    world = world_dict((0.0, 0.0, 0.0), (20.0, 0.0), [circle(10.0, 8.0, 2.0)], POINT_CAR)
    robot = world["robot"][0]
    del robot["kinematics"]["wheelbase"], robot["vel_min"], robot["vel_max"]
    irsim = require_irsim()
    env = irsim.make(str(write(tmp_path, "bare", world)), display=False, log_level="ERROR")
    try:
        problems = robot_problems(env.robot_list[0])
    finally:
        env.end(0)
    assert any("wheelbase is 1" in p for p in problems)
    assert any("+-57.3 deg" in p for p in problems)


def test_arrival_is_at_the_law_point_within_the_goal_tolerance(tmp_path):
    world = world_dict((0.0, 0.0, 0.0), (12.0, 0.0), [circle(6.0, 20.0, 1.0)], POINT_CAR)
    run = drive(write(tmp_path, "short", world), LawPolicy(constant(0.0)), sensing="exact")
    assert run.outcome == "goal"
    # 12 - 1 units at 0.1 units per step, straight ahead (the 110th step may end a rounding error short)
    assert run.steps in (110, 111)
    assert run.path_length == pytest.approx(0.1 * run.steps, abs=1e-9)


def test_a_collision_ends_the_run(tmp_path):
    world = world_dict((0.0, 0.0, 0.0), (30.0, 0.0), [circle(10.0, 0.0, 3.0)], Car())
    run = drive(write(tmp_path, "wall", world), LawPolicy(constant(0.0)), sensing="exact")
    assert run.outcome == "collision"
    # the nose (2.3 ahead of the rear axle) meets the disc at x = 7: the rear axle reaches 4.7
    assert run.steps == pytest.approx(47, abs=1)
    assert run.min_clearance == 0.0


def test_cli_json_and_fis_drive_alike_and_write_the_csv_and_a_picture(tmp_path, left_world, capsys):
    fis = write_fis(paper_controller(dtype=torch.float64), tmp_path / "paper.fis")
    out = tmp_path / "rows.csv"
    code = main([str(left_world), "--controller", "shipped:paper_controller.json", "--controller", str(fis),
                 "--csv", str(out), "--render", str(tmp_path / "drive.png")])  # fmt: skip
    assert code == 0
    lines = out.read_text().splitlines()
    assert lines[0].startswith("world,controller,outcome,steps,path_length,straight,path_ratio,l_opt")
    a, b = (line.split(",") for line in lines[1:])
    assert a[2] == b[2] == "goal" and a[3] == b[3]  # the same outcome and steps from the .json and the .fis
    assert (tmp_path / "drive.png").stat().st_size > 1000
    assert "paper_controller.json" in capsys.readouterr().out


def test_cli_bad_input_is_one_line(tmp_path, capsys):
    assert main([str(tmp_path / "missing.yaml")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("neurofuzzy.irsim: ") and "\n" not in err


def test_expert_refuses_a_world_with_a_polygon(tmp_path):
    poly = {"shape": {"name": "polygon", "vertices": [[8, -2], [12, -2], [12, 2]]}}
    world = world_dict((0.0, 0.0, 0.0), (20.0, 0.0), [poly], Car())
    with pytest.raises(ValueError, match="static circles only"):
        drive(write(tmp_path, "poly", world), load_policy("expert"))


def test_without_irsim_one_line_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "irsim", None)
    with pytest.raises(IrsimMissingError, match="neurofuzzy\\[irsim\\]") as e:
        require_irsim()
    assert str(e.value) == MISSING


def test_importing_the_bridge_does_not_import_irsim():
    import subprocess

    code = "import sys, neurofuzzy.irsim.bridge, neurofuzzy.irsim.worlds; assert 'irsim' not in sys.modules"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr


def test_beyond_goal_ignore_drives_straight_past_a_wall_behind_the_goal(tmp_path):
    from dataclasses import replace

    from neurofuzzy.irsim.generate import wall

    world = world_dict((0.0, 0.0, 0.0), (30.0, 0.0), [wall([(37.0, -20.0), (37.0, 20.0)])], Car())
    path = write(tmp_path, "behind", world)
    short = replace(DEFAULT_CONFIG, max_steps=400)
    ignore_config = replace(short, beyond_goal="ignore")
    ignore = drive(path, LawPolicy(constant(60.0), ignore_config), config=ignore_config)
    assert ignore.outcome == "goal" and ignore.path_length == pytest.approx(29.0, abs=0.2)
    repel_config = replace(short, beyond_goal="repel")
    repel = drive(path, LawPolicy(constant(60.0), repel_config), config=repel_config)
    assert repel.outcome != "goal"  # the wall, 7 behind the goal and in range, turns the car off it


def test_cli_and_bench_drive_under_the_law_they_are_given(tmp_path):
    from neurofuzzy.fuzzy.controller_writer import save_controller
    from neurofuzzy.irsim.generate import wall

    layer = paper_controller(dtype=torch.float64)
    with torch.no_grad():
        layer.singletons.fill_(60.0)  # every rule +60 degrees: the controller always answers +60
    save_controller(layer, tmp_path / "turn60.json")
    world = world_dict((0.0, 0.0, 0.0), (30.0, 0.0), [wall([(37.0, -20.0), (37.0, 20.0)])], Car())
    path = write(tmp_path, "behind", world)
    outcomes = {}
    for law in ("ignore", "repel"):
        out = tmp_path / f"{law}.csv"
        assert main([str(path), "--controller", str(tmp_path / "turn60.json"), "--beyond-goal", law,
                     "--csv", str(out)]) == 0  # fmt: skip
        outcomes[law] = out.read_text().splitlines()[1].split(",")[2]
    assert outcomes["ignore"] == "goal" and outcomes["repel"] != "goal"
