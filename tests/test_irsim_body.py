"""IR-SIM with d_obs from the car's body (``--d-obs-from body``): the body read from IR-SIM, a head-on circle."""

from dataclasses import replace

import pytest
import torch

pytest.importorskip("irsim")

from neurofuzzy.irsim.__main__ import main  # noqa: E402
from neurofuzzy.irsim.bridge import LawPolicy, drive, open_worlds  # noqa: E402
from neurofuzzy.irsim.conventions import Car, body_box_of  # noqa: E402
from neurofuzzy.irsim.worlds import circle, dump_world, world_dict  # noqa: E402
from neurofuzzy.world.body import BodyBox  # noqa: E402
from neurofuzzy.world.navigation import DEFAULT_CONFIG  # noqa: E402

BODY = replace(DEFAULT_CONFIG, d_obs_from="body")


@pytest.fixture
def ahead(tmp_path):
    """The car at the origin heading +x, a circle of radius 2 centred 10 ahead."""
    path = tmp_path / "ahead.yaml"
    path.write_text(dump_world(world_dict((0.0, 0.0, 0.0), (40.0, 0.0), [circle(10.0, 0.0, 2.0)], Car())))
    return path


def zero(inputs):
    return torch.zeros((inputs.shape[0], 1), dtype=inputs.dtype)


def test_the_body_is_read_from_irsims_robot_in_the_laws_frame(ahead):
    env = open_worlds([ahead])[0]
    try:
        robot = env.robot_list[0]
        box = body_box_of(robot, 0.0)
        assert box == pytest.approx(BodyBox(1.0, 0.0, 1.3, 0.6, 0.0), abs=1e-9)  # 2.6 x 1.2, 0.3 behind
        assert body_box_of(robot, 2.0).cx == pytest.approx(-1.0, abs=1e-9)  # the law on the front axle
    finally:
        env.end(0)


def test_a_head_on_circle_is_its_distance_less_the_radius_and_the_nose(ahead):
    first = {k: v[0] for k, v in drive(ahead, LawPolicy(zero, BODY), config=BODY, record=True).record.items()}
    assert first["seen"] and first["theta_obs"] == pytest.approx(0.0, abs=1.0)
    assert first["d_obs"] == pytest.approx(10.0 - 2.0 - 2.3, abs=0.02)  # the 64-gon inside the circle
    exact = drive(ahead, LawPolicy(zero, BODY), config=BODY, record=True, sensing="exact").record
    assert exact["d_obs"][0] == pytest.approx(5.7, abs=1e-9)
    ref = drive(ahead, LawPolicy(zero), record=True).record
    assert ref["d_obs"][0] == pytest.approx(8.0, abs=0.02)


def test_the_command_line_takes_d_obs_from(ahead, capsys):
    assert main([str(ahead), "--controller", "paper", "--d-obs-from", "body"]) == 0
    assert "d_obs from body" in capsys.readouterr().out
