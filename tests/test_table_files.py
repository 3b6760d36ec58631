"""Drive and scenario CSVs as spreadsheets on Windows save them (a UTF-8 byte-order mark, CRLF) read as without."""

from neurofuzzy.world.drives import read_drive
from neurofuzzy.world.scenarios import TEST_PATH, load_scenarios, save_scenarios
from tests.support import DEMO


def windows(data: bytes) -> bytes:
    return b"\xef\xbb\xbf" + data.replace(b"\n", b"\r\n")


def test_a_drive_file_with_a_bom_and_crlf_reads_as_without(tmp_path):
    (tmp_path / "d.csv").write_bytes(windows(DEMO.read_bytes()))
    plain, marked = read_drive(DEMO), read_drive(tmp_path / "d.csv")
    for column in ("t", "x", "y", "theta", "phi", "v"):
        assert (getattr(plain, column) == getattr(marked, column)).all(), column
    assert (plain.goal_x, plain.obstacle_r) == (marked.goal_x, marked.obstacle_r)


def test_a_scenario_file_with_a_bom_and_crlf_reads_as_without(tmp_path):
    save_scenarios(load_scenarios(TEST_PATH).select(range(3)), tmp_path / "s.csv")
    (tmp_path / "w.csv").write_bytes(windows((tmp_path / "s.csv").read_bytes()))
    plain, marked = load_scenarios(tmp_path / "s.csv"), load_scenarios(tmp_path / "w.csv")
    assert plain.ids == marked.ids and (plain.start_x == marked.start_x).all()
    assert (plain.obstacle_r == marked.obstacle_r).all()
