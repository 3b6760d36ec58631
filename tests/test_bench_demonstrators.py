"""bench/bench_demonstrators.py's table: one cell per header column, the kept controller's validation collisions."""

from tests.support import bench_script


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def _record(validation_range, validation) -> dict:
    suite = {"success_rate": 0.99, "collision_rate": 0.01, "timeout_rate": 0.0, "spl": 0.95, "min_clearance": -0.1}
    test = {"one": suite, "cluttered": suite, "stress": suite, "coverage": {"theta_obs": 0.3, "d_obs": 0.5}}
    return {"who": "human", "seed": 2, "mode": "none", "wall_s": 61.4, "test": test,
            "validation_range": validation_range, "validation": validation}  # fmt: skip


def test_a_row_names_the_validation_collisions_in_its_own_column():
    bench = bench_script("bench_demonstrators")
    header = _cells(bench.HEADER.splitlines()[0])
    cells = _cells(bench.row(_record(None, {"collisions": 3, "scenarios": 900})))
    assert len(cells) == len(header)
    by_name = dict(zip(header, cells, strict=True))
    assert by_name["kept: validation collisions"] == "3 of 900"
    assert by_name["validation over rounds %"] == "–"  # no rounds without the expert
    assert by_name["stress"] == "99.0 / 1.0 / 0.0 / 0.950 / -0.10"
    assert by_name["s"] == "61"


def test_rounds_and_missing_validation_and_failed_runs_keep_the_columns():
    bench = bench_script("bench_demonstrators")
    n = len(_cells(bench.HEADER.splitlines()[0]))
    with_rounds = _cells(bench.row(_record([0.789, 0.997], None)))
    assert with_rounds[-3:] == ["78.9–99.7", "–", "61"]
    failed = _cells(bench.row({"who": "human", "seed": 0, "mode": "expert", "error": "train.py exit 2"}))
    assert len(failed) == n and failed[3] == "failed: train.py exit 2"
