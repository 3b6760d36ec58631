"""Scenario suites as IR-SIM world YAML and back; the generated benchmark worlds load in IR-SIM."""

import math

import pytest
import torch

pytest.importorskip("irsim")

from neurofuzzy.irsim import require_irsim  # noqa: E402
from neurofuzzy.irsim.conventions import Car  # noqa: E402
from neurofuzzy.irsim.generate import KINDS, make_worlds  # noqa: E402
from neurofuzzy.irsim.worlds import (  # noqa: E402
    WorldFileError,
    main,
    read_world,
    scenario_worlds,
    world_dict,
    world_paths,
    worlds_scenarios,
    write_worlds,
)
from neurofuzzy.world.scenarios import CLUTTERED_TEST_PATH, TEST_PATH, Scenarios, load_scenarios  # noqa: E402


def suite() -> Scenarios:
    """One-obstacle and cluttered scenarios together (the cluttered ones pad with NaN)."""
    return Scenarios.concat(
        [load_scenarios(TEST_PATH).select(range(6)), load_scenarios(CLUTTERED_TEST_PATH).select(range(6))]
    )


def assert_same_suite(a: Scenarios, b: Scenarios) -> None:
    assert a.ids == b.ids
    for name, t in a.tensors().items():
        torch.testing.assert_close(getattr(b, name), t, rtol=0, atol=1e-12, equal_nan=True, msg=name)
    oa, ma = a.obstacles()[:2]
    ob, mb = b.obstacles()[:2]
    assert torch.equal(ma, mb)
    torch.testing.assert_close(ob[mb], oa[ma], rtol=0, atol=1e-12)


@pytest.mark.parametrize("law_offset", [0.0, 2.0])
def test_a_suite_round_trips_through_world_files(tmp_path, law_offset):
    s = suite()
    paths = write_worlds(scenario_worlds(s, Car(law_offset=law_offset)), tmp_path)
    assert [p.stem for p in paths] == s.ids
    assert_same_suite(s, worlds_scenarios(paths))


def test_irsim_reads_a_converted_world_as_written(tmp_path):
    s = load_scenarios(CLUTTERED_TEST_PATH).select([0])
    path = write_worlds(scenario_worlds(s, Car()), tmp_path)[0]
    env = require_irsim().make(str(path), display=False, log_level="ERROR")
    try:
        robot = env.robot_list[0]
        assert robot.state[:3, 0].tolist() == pytest.approx([float(s.start_x[0]), float(s.start_y[0]),
                                                             float(s.start_theta[0])])  # fmt: skip
        assert robot.kf.wheelbase == 2.0 and robot.vel_max[1, 0] == pytest.approx(math.radians(30))
        obs, mask = s.obstacles()[:2]
        circles = sorted((o.geometry.centroid.x, o.geometry.centroid.y, o.radius) for o in env.obstacle_list)
        expect = sorted(tuple(r) for r in obs[0][mask[0]].tolist())
        assert len(circles) == len(expect)
        for got, want in zip(circles, expect, strict=True):
            assert got == pytest.approx(want, abs=1e-9)
    finally:
        env.end(0)


def test_the_command_line_converts_both_ways(tmp_path, capsys):
    s = load_scenarios(TEST_PATH).select(range(4))
    from neurofuzzy.world.scenarios import save_scenarios

    save_scenarios(s, tmp_path / "four.csv")
    assert main([str(tmp_path / "four.csv"), "--out", str(tmp_path / "worlds")]) == 0
    assert main([str(tmp_path / "worlds"), "--out", str(tmp_path / "back.csv")]) == 0
    assert_same_suite(s, load_scenarios(tmp_path / "back.csv"))


def test_polygons_rectangles_and_walls_become_the_wkt_column_placed_by_their_state(tmp_path):
    poly = {"shape": {"name": "polygon", "vertices": [[8, -2], [12, -2], [12, 2]]}}
    turned = {"shape": {"name": "polygon", "vertices": [[1, 0], [2, 0], [2, 1]]}, "state": [30, 5, math.pi / 2]}
    box = {"shape": {"name": "rectangle", "length": 4, "width": 2}, "state": [20, -6, 0]}
    wall = {"shape": {"name": "linestring", "vertices": [[-5, 10], [40, 10]]}, "state": [0, 0, 0]}
    disc = {"shape": {"name": "circle", "radius": 2, "center": [1, 0]}, "state": [15, 0, math.pi]}
    path = write_worlds([world_dict((0.0, 0.0, 0.0), (45.0, 0.0), [poly, turned, box, wall, disc], name="w")],
                        tmp_path)[0]  # fmt: skip
    s = worlds_scenarios([path])
    # the disc's centre (1, 0) turned by pi about the state (15, 0): x = 14
    assert [float(s.obstacle_x[0]), float(s.obstacle_y[0]), float(s.obstacle_r[0])] == pytest.approx([14, 0, 2])
    import shapely

    geoms = list(shapely.from_wkt(s.shapes[0]).geoms)
    assert [g.geom_type for g in geoms] == ["Polygon", "Polygon", "Polygon", "LineString"]
    # no state: IR-SIM's default [1, 1, 0] moves it by (1, 1)
    assert geoms[0].equals(shapely.Polygon([(9, -1), (13, -1), (13, 3)]))
    # (1, 0), (2, 0), (2, 1) turned by 90 degrees and moved to (30, 5): (30, 6), (30, 7), (29, 7)
    assert geoms[1].equals(shapely.Polygon([(30, 6), (30, 7), (29, 7)]))
    assert geoms[2].equals(shapely.box(18, -7, 22, -5))
    assert geoms[3].equals(shapely.LineString([(-5, 10), (40, 10)]))
    # and IR-SIM places them where we do
    env = require_irsim().make(str(path), display=False, log_level="ERROR")
    try:
        placed = [o.geometry for o in env.obstacle_list]
        for ours, theirs in zip([*geoms, shapely.Point(14, 0).buffer(2, 256)], placed, strict=True):
            assert ours.hausdorff_distance(theirs) < 1e-2
    finally:
        env.end(0)


def test_worlds_that_are_no_scenario_are_refused_by_name(tmp_path):
    walker = {"shape": {"name": "circle", "radius": 1}, "state": [5, 5, 0], "behavior": {"name": "dash"}}
    bowtie = {"shape": {"name": "polygon", "vertices": [[0, 0], [2, 2], [2, 0], [0, 2]]}, "state": [9, 0, 0]}
    cases = [("walker", walker, "obstacle 1 moves"), ("bowtie", bowtie, "obstacle 1 is not a valid polygon")]
    for name, obstacle, why in cases:
        path = write_worlds([world_dict((0.0, 0.0, 0.0), (20.0, 0.0), [obstacle], name=name)], tmp_path)[0]
        with pytest.raises(WorldFileError, match=rf"{name}\.yaml: {why}"):
            worlds_scenarios([path])
    (tmp_path / "bad.yaml").write_text("world: {width: 10}\n")
    with pytest.raises(WorldFileError, match="bad.yaml: expected an IR-SIM world with a 'robot' entry"):
        read_world(tmp_path / "bad.yaml")
    (tmp_path / "empty").mkdir()
    with pytest.raises(WorldFileError, match="no world files"):
        world_paths([tmp_path / "empty"])


@pytest.mark.parametrize("kind", ["open", "rooms", "corridors"])
def test_generated_shape_worlds_round_trip_and_load_as_a_suite(tmp_path, kind):
    worlds = make_worlds(kind, 4, seed=3)
    s = worlds_scenarios(write_worlds(worlds, tmp_path / "a"))
    again = worlds_scenarios(write_worlds(scenario_worlds(s, Car()), tmp_path / "b"))
    assert again.shapes == s.shapes
    assert_same_suite(s, again)
    from neurofuzzy.world.scenarios import save_scenarios

    save_scenarios(s, tmp_path / "suite.csv")
    loaded = load_scenarios(tmp_path / "suite.csv")
    assert loaded.shapes == s.shapes
    # every obstacle of the world is in the suite: circles as discs, the rest as WKT parts
    import shapely

    for i, w in enumerate(worlds):
        circles = sum(o["shape"]["name"] == "circle" for o in w["obstacle"])
        parts = len(shapely.from_wkt(s.shapes[i]).geoms) if s.shapes[i] else 0
        assert int(loaded.n_obstacles[i]) == circles and parts == len(w["obstacle"]) - circles


@pytest.mark.parametrize("kind", KINDS)
def test_generated_worlds_are_reproducible_and_load(tmp_path, kind):
    a, b = make_worlds(kind, 3, seed=5), make_worlds(kind, 3, seed=5)
    assert a == b and a != make_worlds(kind, 3, seed=6)
    path = write_worlds(a[:1], tmp_path)[0]
    env = require_irsim().make(str(path), display=False, log_level="ERROR")
    try:
        robot = env.robot_list[0]
        hit = [o.name for o in env.obstacle_list if robot.geometry.intersects(o.geometry)]
        assert not hit  # the car does not start inside anything
        moving = [o for o in env.obstacle_list if o.beh_config]
        assert bool(moving) == (kind == "moving")
    finally:
        env.end(0)
