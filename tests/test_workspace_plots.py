"""Workspace figures and teleop draw every obstacle (neurofuzzy.views.workspace_plots, neurofuzzy.views.teleop)."""

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from neurofuzzy.views.teleop import TeleopSession
from neurofuzzy.views.workspace_plots import plot_workspace
from neurofuzzy.world.drives import read_drive
from neurofuzzy.world.expert import ScriptedExpert
from neurofuzzy.world.scenarios import CLUTTERED_TEST_PATH, TEST_PATH, load_scenarios
from neurofuzzy.world.simulator import simulate


def _discs(fig):
    return sorted((c.center, c.radius) for c in fig.axes[0].patches if isinstance(c, Circle))


def test_every_obstacle_is_drawn_to_scale():
    s = load_scenarios(CLUTTERED_TEST_PATH).select([0, 1, 2])
    res = simulate(s, steering=ScriptedExpert().steering, record=True)
    for i in range(3):
        fig = plot_workspace(s, {"expert": res.trajectory}, index=i)
        obs, mask = s.select(i).obstacles()[:2]
        want = sorted(((float(x), float(y)), float(r)) for (x, y, r), m in zip(obs[0], mask[0], strict=True) if m)
        assert _discs(fig) == want and len(want) >= 2
    assert len(_discs(plot_workspace(load_scenarios(TEST_PATH), index=0))) == 1


def test_teleop_draws_and_records_every_obstacle(tmp_path):
    s = load_scenarios(CLUTTERED_TEST_PATH).select(0)
    fig = Figure()
    FigureCanvasAgg(fig)
    session = TeleopSession(s, tmp_path / "drive.csv", figure=fig)
    n = int(s.n_obstacles[0])
    assert len(_discs(fig)) == n
    session.on_key(" ")
    for _ in range(3):
        session.tick()
    drive = read_drive(session.save())
    assert len(drive.extra_obstacles) == n - 1
