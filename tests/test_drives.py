"""Drive files and the demonstration loader (neurofuzzy.world.drives)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

from neurofuzzy.fuzzy.controller_file import paper_controller
from neurofuzzy.world.drives import (
    DRIVE_COLUMNS,
    DriveFileError,
    load_demonstrations,
    main,
    read_drive,
    split_by_drive,
    write_drive,
)
from neurofuzzy.world.navigation import RobotConfig
from neurofuzzy.world.scenarios import Scenarios
from neurofuzzy.world.simulator import Outcome, simulate

CONFIG = RobotConfig()
DT = torch.float64


def closed_loop_drives(controller, scenes):
    """Drive each scene with the simulator around ``controller`` (the navigation law); per drive the rows it
    took (pose before each step, phi) and what the law itself computed there (theta_rep, seen).

    Independent of the loader: theta_rep is the controller's own output, not an inversion of phi.
    """
    s = torch.tensor(scenes, dtype=DT)  # (R, 8): x, y, theta, goal_x, goal_y, obstacle_x, obstacle_y, obstacle_r
    suite = Scenarios(*(s[:, i].clone() for i in range(8)), ids=[f"d{i}" for i in range(len(scenes))])
    result = simulate(suite, controller, config=CONFIG, record=True)
    assert (result.outcome == Outcome.GOAL).all()
    tr = result.trajectory
    drives = []
    for r in range(len(scenes)):
        rows = tr.active[:, r]
        names = ("x", "y", "theta", "phi", "theta_rep", "seen")
        drives.append({k: getattr(tr, k)[rows, r] for k in names} | {"t": tr.t[rows]})
    return drives


SCENES = [
    # x, y, theta, goal_x, goal_y, obstacle_x, obstacle_y, obstacle_r
    (0.0, 0.0, 0.0, 60.0, 0.0, 30.0, 1.0, 5.0),
    (0.0, 0.0, 0.3, 50.0, 10.0, 25.0, 3.0, 4.0),
    (5.0, -5.0, 1.2, 45.0, 30.0, 25.0, 12.0, 6.0),
]


def write_rollout(folder: Path, drives, scenes=SCENES, **kwargs) -> list[Path]:
    paths = []
    for i, (d, sc) in enumerate(zip(drives, scenes, strict=True)):
        paths.append(
            write_drive(
                folder / f"drive_{i:02d}.csv",
                t=d["t"],
                x=d["x"],
                y=d["y"],
                theta=d["theta"],
                phi=d["phi"],
                v=CONFIG.speed,
                goal_x=sc[3],
                goal_y=sc[4],
                obstacle_x=sc[5],
                obstacle_y=sc[6],
                obstacle_r=sc[7],
                **kwargs,
            )
        )
    return paths


def test_loader_gives_back_the_controllers_theta_rep(tmp_path):
    controller = paper_controller(dtype=DT)
    drives = closed_loop_drives(controller, SCENES)
    write_rollout(tmp_path, drives)
    data = load_demonstrations(tmp_path, CONFIG)
    assert data.n_drives == len(SCENES)
    total_checked = 0
    for d, drive in enumerate(drives):
        unsaturated = drive["phi"].abs() < CONFIG.phi_max - 1e-6
        wanted = (drive["seen"] & unsaturated).nonzero().reshape(-1)
        got = data.drive_index == d
        assert data.row_index[got].tolist() == wanted.tolist()
        torch.testing.assert_close(data.targets[got, 0], drive["theta_rep"][wanted], atol=1e-6, rtol=0)
        total_checked += wanted.numel()
        # the drive is meaningful: the obstacle was seen, some steps saturated and some did not
        assert (drive["seen"] & ~unsaturated).any() and wanted.numel() > 20
    s = data.summary
    assert s.samples == total_checked == len(data)
    assert s.rows == sum(d["x"].numel() for d in drives)
    assert s.unseen == sum(int((~d["seen"]).sum()) for d in drives)
    assert s.saturated_dropped == s.saturated > 0 and s.saturated_labelled == 0
    assert s.seen + s.unseen == s.rows and s.samples == s.seen - s.saturated_dropped
    assert f"{s.unseen} unseen rows" in str(s)


def test_inputs_are_bearing_and_surface_distance(tmp_path):
    # Robot at the origin facing +x; obstacle centre at (10, 10) radius 2: 45 deg to the LEFT -> theta_obs = -45.
    path = write_drive(
        tmp_path / "one.csv",
        t=[0.0],
        x=[0.0],
        y=[0.0],
        theta=[0.0],
        phi=[0.1],
        v=1.0,
        goal_x=20.0,
        goal_y=0.0,
        obstacle_x=10.0,
        obstacle_y=10.0,
        obstacle_r=2.0,
    )
    data = load_demonstrations(path, CONFIG)
    torch.testing.assert_close(data.inputs[0], torch.tensor([-45.0, math.hypot(10, 10) - 2], dtype=DT))
    # phi = 0.1 rad with k_phi = 2 -> theta_or = 0.05 rad (left of the goal direction) -> theta_rep = -0.05 rad
    torch.testing.assert_close(data.targets[0, 0], torch.tensor(-math.degrees(0.05), dtype=DT))


def test_saturated_steps_take_the_experts_intent(tmp_path):
    # Robot faces +x, goal straight ahead; the expert wants heading 0.5 rad (left): phi saturates at +30 deg.
    common = dict(v=1.0, goal_x=10.0, goal_y=0.0, obstacle_x=5.0, obstacle_y=0.5, obstacle_r=1.0)
    path = write_drive(
        tmp_path / "a.csv",
        t=[0.0, 0.1],
        x=[0.0, 0.1],
        y=[0.0, 0.0],
        theta=[0.0, 0.0],
        phi=[CONFIG.phi_max, 0.2],
        theta_des=[0.5, 0.1],
        **common,
    )
    data = load_demonstrations(path, CONFIG)
    assert data.summary.saturated == 1 and data.summary.saturated_labelled == 1
    assert data.saturated.tolist() == [True, False]
    theta_att_1 = math.atan2(0.0, 10.0 - 0.1)
    expected = torch.tensor([-math.degrees(0.5), -math.degrees(0.1 - theta_att_1)], dtype=DT)
    torch.testing.assert_close(data.targets[:, 0], expected, atol=1e-9, rtol=0)
    dropped = load_demonstrations(path, CONFIG, saturated="drop")
    assert len(dropped) == 1 and dropped.summary.saturated_dropped == 1
    # an intent that does not reproduce phi is an error naming the row
    write_drive(
        tmp_path / "bad" / "b.csv",
        t=[0.0, 0.1],
        x=[0.0, 0.1],
        y=[0.0, 0.0],
        theta=[0.0, 0.0],
        phi=[CONFIG.phi_max, 0.2],
        theta_des=[0.5, -0.3],
        **common,
    )
    with pytest.raises(DriveFileError, match=r"b\.csv: row 2 \(line 3\), column 'theta_des'"):
        load_demonstrations(tmp_path / "bad", CONFIG)


def good_frame(n: int = 6) -> pd.DataFrame:
    t = np.arange(n) * 0.1
    return pd.DataFrame(
        {
            "t": t,
            "x": t,
            "y": 0.0 * t,
            "theta": 0.0 * t,
            "phi": 0.0 * t,
            "v": 1.0,
            "goal_x": 20.0,
            "goal_y": 0.0,
            "obstacle_x": 10.0,
            "obstacle_y": 1.0,
            "obstacle_r": 2.0,
            "note": "extra columns are ignored",
        }
    )


def _set(column, row, value):
    def edit(frame):
        frame = frame.astype({column: object})
        frame.loc[row, column] = value
        return frame

    return edit


BAD_CASES = {
    "missing column": (lambda f: f.drop(columns="phi"), r"missing column\(s\) 'phi'"),
    "not a number": (_set("y", 2, "abc"), r"row 3 \(line 4\), column 'y': .*'abc', which is not a number"),
    "empty cell": (_set("theta", 1, ""), r"row 2 \(line 3\), column 'theta': .*empty cell"),
    "nan": (_set("x", 4, "nan"), r"row 5 \(line 6\), column 'x': .*not finite"),
    "inf": (_set("v", 0, "inf"), r"row 1 \(line 2\), column 'v': .*not finite"),
    "time not increasing": (_set("t", 3, 0.2), r"row 4 \(line 5\), column 't': time must increase"),
    "goal changes": (_set("goal_y", 5, 1.0), r"row 6 \(line 7\), column 'goal_y': .*constant within a drive"),
    "obstacle changes": (_set("obstacle_x", 2, 11.0), r"row 3 \(line 4\), column 'obstacle_x': .*constant"),
    "radius not positive": (_set("obstacle_r", 0, 0.0), r"row 1 \(line 2\), column 'obstacle_r': .*positive"),
    "no rows": (lambda f: f.iloc[:0], r"no rows"),
}


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_bad_file_gives_its_error_and_nothing_is_written(tmp_path, case):
    edit, message = BAD_CASES[case]
    folder = tmp_path / "drives"
    folder.mkdir()
    good_frame().to_csv(folder / "a_good.csv", index=False)
    edit(good_frame()).to_csv(folder / "b_bad.csv", index=False)
    with pytest.raises(DriveFileError, match=r"b_bad\.csv.*" + message):
        load_demonstrations(folder, CONFIG)
    # converting the bad folder writes nothing, not even a temporary file
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exit_info:
        main([str(folder), "--samples", str(out / "samples.csv")])
    assert exit_info.value.code == 2
    assert not out.exists() or list(out.iterdir()) == []
    assert sorted(p.name for p in folder.iterdir()) == ["a_good.csv", "b_bad.csv"]


def test_empty_file_and_empty_folder(tmp_path):
    (tmp_path / "empty.csv").write_text("")
    with pytest.raises(DriveFileError, match=r"empty\.csv: the file is empty"):
        read_drive(tmp_path / "empty.csv")
    (tmp_path / "none").mkdir()
    with pytest.raises(DriveFileError, match="holds no drive files"):
        load_demonstrations(tmp_path / "none")


def test_writer_refuses_a_bad_drive_and_leaves_nothing(tmp_path):
    with pytest.raises(DriveFileError, match="time must increase"):
        write_drive(
            tmp_path / "d.csv",
            t=[0.0, 0.0],
            x=0.0,
            y=0.0,
            theta=0.0,
            phi=0.0,
            v=1.0,
            goal_x=1.0,
            goal_y=1.0,
            obstacle_x=5.0,
            obstacle_y=5.0,
            obstacle_r=1.0,
        )
    assert list(tmp_path.iterdir()) == []


def test_written_drive_reads_back_bit_for_bit(tmp_path):
    gen = torch.Generator().manual_seed(3)
    cols = {c: torch.randn(50, generator=gen, dtype=DT) for c in ("x", "y", "theta", "phi")}
    cols["phi"] = cols["phi"].clamp(-1.5, 1.5)  # a steering angle, within +-pi/2
    t = torch.cumsum(torch.rand(50, generator=gen, dtype=DT) + 0.01, 0)
    write_drive(
        tmp_path / "d.csv",
        t=t,
        v=1.5,
        goal_x=1 / 3,
        goal_y=2.0,
        obstacle_x=math.pi,
        obstacle_y=-1.0,
        obstacle_r=0.7,
        **cols,
    )
    drive = read_drive(tmp_path / "d.csv")
    assert list(pd.read_csv(tmp_path / "d.csv").columns) == list(DRIVE_COLUMNS)
    assert torch.equal(drive.t, t) and all(torch.equal(getattr(drive, c), v) for c, v in cols.items())
    assert drive.goal_x == 1 / 3 and drive.obstacle_x == math.pi


def test_split_never_shares_a_drive(tmp_path):
    scenes = [(0.0, 2.0 * i, 0.1 * i, 60.0, 2.0 * i, 30.0, 2.0 * i + 1, 5.0) for i in range(10)]
    drives = closed_loop_drives(paper_controller(dtype=DT), scenes)
    write_rollout(tmp_path, drives, scenes)
    data = load_demonstrations(tmp_path, CONFIG)
    splits = set()
    for seed in range(6):
        train, val = split_by_drive(data, validation_fraction=0.3, seed=seed)
        assert len(val.paths) == 3 and len(train.paths) == 7
        assert set(train.paths).isdisjoint(val.paths) and set(train.paths) | set(val.paths) == set(data.paths)
        assert len(train) + len(val) == len(data)
        # every sample is where its drive went, with the same values as in the full set
        for part in (train, val):
            for d, path in enumerate(part.paths):
                k = data.paths.index(path)
                assert torch.equal(part.inputs[part.drive_index == d], data.inputs[data.drive_index == k])
        splits.add(val.paths)
        again = split_by_drive(data, validation_fraction=0.3, seed=seed)
        assert again.validation.paths == val.paths
    assert len(splits) > 1  # the seed matters
    by_path = split_by_drive(tmp_path, validation_fraction=0.3, seed=0)
    assert by_path.validation.paths == split_by_drive(data, 0.3, seed=0).validation.paths
