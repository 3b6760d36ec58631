"""An IR-SIM run recorded as our drive file: it loads, it carries the sensor's view, and it trains."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

pytest.importorskip("irsim")

from neurofuzzy.fuzzy.controller_file import load_controller  # noqa: E402
from neurofuzzy.irsim.bridge import drive_many, load_policy  # noqa: E402
from neurofuzzy.irsim.conventions import Car  # noqa: E402
from neurofuzzy.irsim.generate import polygon  # noqa: E402
from neurofuzzy.irsim.record import lag_share, write_run_drive  # noqa: E402
from neurofuzzy.irsim.worlds import circle, world_dict, write_worlds  # noqa: E402
from neurofuzzy.train import main as train_main  # noqa: E402
from neurofuzzy.world.drives import label_drive, read_drive  # noqa: E402
from neurofuzzy.world.navigation import DEFAULT_CONFIG, perceive_scene  # noqa: E402
from neurofuzzy.world.scenarios import VALIDATION_PATH, load_scenarios, save_scenarios  # noqa: E402

#: Three short disc worlds (about 300 steps each), the obstacle a little off the line on alternate sides.
WORLDS = [((0.0, 0.0, 0.0), (30.0, 0.0), [circle(15.0, 1.0, 4.0)]),
          ((0.0, 0.0, 0.2), (28.0, 3.0), [circle(14.0, 0.5, 5.0), circle(24.0, 9.0, 2.0)]),
          ((0.0, 0.0, -0.2), (30.0, -2.0), [circle(16.0, -2.5, 3.5)])]  # fmt: skip


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """The expert's IR-SIM runs (the car's body, LiDAR sensing, IR-SIM's lag), written as drive files."""
    root = tmp_path_factory.mktemp("irsim-drives")
    worlds = [world_dict(*w, Car(), name=f"w{i}") for i, w in enumerate(WORLDS)]
    paths = write_worlds(worlds, root / "worlds")
    runs = drive_many(paths, load_policy("expert"), record=True)
    assert [r.outcome for r in runs] == ["goal"] * 3
    files = [write_run_drive(r, root / "demos" / f"{r.world}.csv") for r in runs]
    return root, runs, files


def test_a_recorded_drive_loads_with_the_applied_steering_and_the_scan_view(recorded):
    _, runs, files = recorded
    run, path = runs[0], files[0]
    drive = read_drive(path)
    assert len(drive) == run.steps
    frame = pd.read_csv(path)
    # IR-SIM turns with the previous command: phi[t] = phi_command[t-1], and phi[0] is the start's 0
    assert frame["phi"][0] == 0.0
    np.testing.assert_allclose(frame["phi"][1:], frame["phi_command"][:-1], atol=1e-15)
    assert 0 < lag_share(run) < 1
    # the scan's view against the loader's exact geometry of the same discs, from the same poses. IR-SIM's
    # circles are 64-gons: the nearest point of a flat side lies up to half a side off the line to the centre,
    # an angle atan(R sin(pi/64) / d) seen from the robot; the nearest beam adds half a beam spacing (0.5 deg)
    assert drive.view == "columns" and drive.phi_max == pytest.approx(DEFAULT_CONFIG.phi_max)
    geometry = perceive_scene(drive.scene_at(), DEFAULT_CONFIG)  # the loader's exact view of the same discs
    both = geometry.seen.numpy() & frame["theta_obs"].notna().to_numpy()
    assert both.mean() > 0.5
    d = geometry.d_obs.numpy()[both]
    tol = 0.5 + np.degrees(np.arctan(5.0 * np.sin(np.pi / 64) / d)) + 1e-6  # R <= 5 in these worlds
    assert (np.abs(frame["theta_obs"][both] - geometry.theta_obs.numpy()[both]) <= tol).all()
    # the distance: the 64-gon's shortfall (R (1 - cos(pi/64)) < 0.006) plus the beam's miss
    np.testing.assert_allclose(frame["d_obs"][both], d, atol=0.02)
    # and the loader's inputs are the logged view itself
    lab = label_drive(drive)
    logged = frame["theta_obs"].notna().to_numpy()
    np.testing.assert_array_equal(lab.theta_obs.numpy()[logged], frame["theta_obs"][logged])


def test_a_world_with_a_polygon_gives_a_sensor_drive_that_loads(tmp_path):
    world = world_dict((0.0, 0.0, 0.0), (15.0, 0.0), [polygon([(7, 3), (9, 3), (9, 6)])], Car(), name="poly")
    path = write_worlds([world], tmp_path)[0]
    run = drive_many([path], load_policy("paper"), record=True)[0]
    frame = pd.read_csv(write_run_drive(run, tmp_path / "poly.csv"))
    assert "obstacle_x" not in frame and {"theta_obs", "d_obs", "phi_command"} <= set(frame)
    assert frame["theta_obs"].notna().any() and (frame["theta_obs"].dropna() < 0).all()  # the box is on the left
    lab = label_drive(read_drive(tmp_path / "poly.csv"))
    assert int(lab.seen.sum()) == int(frame["theta_obs"].notna().sum())


@pytest.mark.slow
def test_recorded_irsim_drives_train_by_imitation(recorded):
    root, _, _ = recorded
    save_scenarios(load_scenarios(VALIDATION_PATH).select(range(6)), root / "val.csv")
    out = root / "run"
    args = ["--data", str(root / "demos"), "--out", str(out), "--epochs", "3", "--aggregate", "0",
            "--validation-scenarios", str(root / "val.csv"), "--no-tensorboard", "--threads", "1"]  # fmt: skip
    code = train_main(args)
    assert code == 0
    trained = load_controller(out / "controller.json")
    paper = load_controller(Path(__file__).resolve().parents[1] / "data" / "paper_controller.json")
    assert not torch.equal(trained.singletons, paper.singletons)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["data"]["drives"] == 3
    assert metrics["after"]["imitation_rmse_deg"] < metrics["before"]["imitation_rmse_deg"]
