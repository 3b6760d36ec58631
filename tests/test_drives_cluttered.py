"""Drive files with several obstacles (neurofuzzy.world.drives)."""

import pytest
import torch

from neurofuzzy.world.drives import (
    DRIVE_COLUMNS,
    DriveFileError,
    label_drive,
    load_demonstrations,
    read_drive,
    write_drive,
)
from neurofuzzy.world.navigation import RobotConfig, perceive_scene
from neurofuzzy.world.obstacles import Obstacles
from neurofuzzy.world.scene import Scene

CFG = RobotConfig()
F64 = torch.float64
SIX = [(30.0 + 10 * k, 12.0, 1.0 + k) for k in range(5)]  # obstacles 2..6


def _drive(path, extra=SIX):
    t = torch.arange(5, dtype=F64) * 0.1
    return write_drive(path, t=t, x=t * 10, y=torch.zeros_like(t), theta=torch.zeros_like(t), phi=torch.zeros_like(t),
                       v=1.0, goal_x=100.0, goal_y=0.0, obstacle_x=20.0, obstacle_y=-3.0, obstacle_r=2.0,
                       extra_obstacles=extra)  # fmt: skip


def test_one_and_six_obstacles_round_trip(tmp_path):
    d6 = read_drive(_drive(tmp_path / "six.csv"))
    assert d6.extra_obstacles == tuple(SIX)
    d1 = read_drive(_drive(tmp_path / "one.csv", extra=()))
    assert d1.extra_obstacles == () and list(d1.path.read_text().splitlines()[0].split(",")) == list(DRIVE_COLUMNS)


def test_labels_use_the_nearest_obstacle_in_view(tmp_path):
    d = read_drive(_drive(tmp_path / "six.csv"))
    lab = label_drive(d, CFG)
    obs = torch.tensor([[20.0, -3.0, 2.0], *SIX], dtype=F64).expand(len(d), -1, -1)
    want = perceive_scene(
        Scene(d.x, d.y, d.theta, d.scene("goal_x"), d.scene("goal_y"), Obstacles.from_discs(obs)), CFG
    )
    torch.testing.assert_close(lab.d_obs, want.d_obs, atol=1e-12, rtol=0)  # other tensor layouts: rounding only
    torch.testing.assert_close(lab.theta_obs, want.theta_obs, atol=1e-10, rtol=0)
    # at x = 0 the first obstacle's surface is 18.2 away, the second's (30, 12, r 1) 31.3: the first is chosen
    assert float(lab.d_obs[0]) == pytest.approx((20.0**2 + 3.0**2) ** 0.5 - 2.0)


def test_an_incomplete_obstacle_group_names_row_and_column(tmp_path):
    p = _drive(tmp_path / "bad.csv")
    lines = p.read_text().splitlines()
    cells = lines[3].split(",")
    cells[lines[0].split(",").index("obstacle3_y")] = ""
    lines[3] = ",".join(cells)
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(DriveFileError, match=r"bad.csv: row 3 \(line 4\), column 'obstacle3_y'"):
        read_drive(p)


def test_the_shipped_demos_hold_one_kind_each():
    one, cluttered = load_demonstrations("data/demos"), load_demonstrations("data/demos-cluttered")
    assert one.n_drives == 40 and one.extra_obstacles is None
    assert cluttered.n_drives == 40 and cluttered.extra_obstacles is not None
    assert int((one.scenarios().n_obstacles == 1).sum()) == 40
    assert int((cluttered.scenarios().n_obstacles > 1).sum()) == 40
    s = cluttered.scenarios()
    sub = cluttered.subset([0, 39])
    assert sub.scenarios().n_obstacles.tolist() == [int(s.n_obstacles[0]), int(s.n_obstacles[39])]
