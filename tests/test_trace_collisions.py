"""bench/trace_collisions.py names each collision and shows the steps before it."""

import torch

from neurofuzzy.fuzzy.controller_file import paper_controller
from neurofuzzy.fuzzy.controller_writer import save_controller
from neurofuzzy.world.evaluation import run_controller
from neurofuzzy.world.navigation import DEFAULT_CONFIG
from neurofuzzy.world.scenarios import SCENARIO_DIR, load_scenarios, save_scenarios
from neurofuzzy.world.simulator import Outcome
from tests.support import bench_script


def test_every_collision_is_named_with_the_steps_before_contact(tmp_path, capsys):
    trace = bench_script("trace_collisions")
    blind = paper_controller(dtype=torch.float64)
    with torch.no_grad():
        blind.singletons.zero_()  # no repulsion: the robot drives at the goal, through what is in the way
    save_controller(blind, tmp_path / "blind.json")
    suite = load_scenarios(SCENARIO_DIR / "stress-test.csv").to(dtype=torch.float64).select(list(range(12)))
    save_scenarios(suite, tmp_path / "few.csv")
    hit = run_controller(blind, suite, DEFAULT_CONFIG).outcome == Outcome.COLLISION  # computed independently
    ids = [suite.ids[i] for i in torch.nonzero(hit).flatten().tolist()]
    assert 0 < len(ids) < len(suite.ids), "the suite must hold some collisions and some not, or this shows nothing"
    assert trace.main([str(tmp_path / "blind.json"), "--suite", str(tmp_path / "few.csv"), "--seconds", "1"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"{len(ids)} collisions of 12")
    blocks = [block.splitlines() for block in out.split("\nstress-")[1:]]
    assert ["stress-" + block[0].split()[0] for block in blocks] == ids
    for block in blocks:  # 1 s before contact: steps -10, -5 and the contact itself, inside the surface
        assert len(block) == 4 and float(block[-1].split("d_obs=")[1].split()[0]) <= 0  # printed to 0.01
