"""bench/bench_fresh_validation.py: fresh suites that are none of the shipped ones, and counts that add up."""

import json

import torch

from neurofuzzy.fuzzy.controller_file import PAPER_CONTROLLER_PATH, paper_controller
from neurofuzzy.world.navigation import DEFAULT_CONFIG
from neurofuzzy.world.scenarios import SCENARIO_DIR, load_scenarios
from tests.support import bench_script


def _starts(scenarios) -> set[tuple[float, ...]]:
    rows = zip(scenarios.start_x, scenarios.start_y, scenarios.goal_x, scenarios.goal_y, strict=True)
    return {tuple(round(float(v), 6) for v in row) for row in rows}


def test_the_fresh_suites_have_the_sizes_asked_and_share_no_scenario_with_the_shipped_ones():
    suites = bench_script("bench_fresh_validation").fresh_suites(40, 12, 12, seed=700001)
    assert {k: len(v) for k, v in suites.items()} == {"stress": 40, "cluttered": 12, "one": 12}
    for kind, shipped in (("stress", "stress"), ("one", "")):
        for part in ("train", "validation", "test"):
            name = f"{shipped}-{part}.csv" if shipped else f"{part}.csv"
            assert not _starts(suites[kind]) & _starts(load_scenarios(SCENARIO_DIR / name)), (kind, name)


def test_the_counts_add_up_and_land_in_the_json(tmp_path):
    bench = bench_script("bench_fresh_validation")
    suite = bench.fresh_suites(30, 6, 6, seed=11)["stress"]
    counts = bench.drive(paper_controller(dtype=torch.float64), suite, DEFAULT_CONFIG)
    assert counts["n"] == 30 and 0 <= counts["coll"] + counts["near"] + counts["to"] <= 30
    assert counts["coll"] > 0  # the untrained table collides in some stress draws (3 of these 30)
    shipped = str(PAPER_CONTROLLER_PATH)
    out = tmp_path / "fresh.json"
    argv = [shipped, "--stress", "30", "--cluttered", "6", "--one", "6", "--seed", "11", "--json", str(out)]
    assert bench.main(argv) == 0
    written = json.loads(out.read_text())[shipped]
    assert set(written) == {"stress", "cluttered", "one"}
    keys = ("n", "coll", "near", "to")
    assert {k: written["stress"][k] for k in keys} == {k: counts[k] for k in keys}
