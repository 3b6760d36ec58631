"""Names from files never choose where we write (hypothesis over arbitrary text), repeats never collide."""

from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from neurofuzzy.safe_paths import confined_path, safe_file_name, unique_file_names


@pytest.mark.parametrize(
    ("name", "expected"),
    [("../../x", "x"), ("/etc/passwd", "etc_passwd"), ("a/b c", "a_b_c"), ("..", "unnamed"), ("", "unnamed"),
     ("scenario-007", "scenario-007"), (".hidden", "hidden"), ("C:\\win\\x", "C_win_x"), (12, "12")],
)
def test_safe_file_name_by_hand(name, expected):
    assert safe_file_name(name) == expected


@given(st.text(max_size=300))
def test_any_name_stays_in_its_folder(tmp_path_factory, name):
    folder = tmp_path_factory.mktemp("out")
    path = confined_path(folder, name, ".csv")
    assert path.resolve().parent == Path(folder).resolve()
    assert not path.name.startswith(".")
    assert len(path.name) <= 104


def test_repeated_ids_get_distinct_names():
    names = unique_file_names(["a", "A", "a", "a-2", "../a"])
    assert len({n.lower() for n in names}) == 5
    assert names[0] == "a"


def test_output_checks_create_nothing_and_say_why(tmp_path):
    from neurofuzzy.safe_paths import output_file_problem, output_folder_problem

    (tmp_path / "file").write_text("x")
    (tmp_path / "dir").mkdir()
    before = sorted(p.name for p in tmp_path.rglob("*"))
    assert output_folder_problem(tmp_path / "new" / "deeper") is None
    assert output_folder_problem(tmp_path / "dir") is None
    assert output_folder_problem(tmp_path / "file") == f"{tmp_path / 'file'} is not a folder"
    assert "on the way to" in output_folder_problem(tmp_path / "file" / "sub")
    assert output_file_problem(tmp_path / "new" / "m.json") is None
    assert output_file_problem(tmp_path / "file") is None  # replaced atomically
    assert output_file_problem(tmp_path / "dir") == f"{tmp_path / 'dir'} is a folder, not a file"
    assert output_file_problem(f"{tmp_path}/new/") == f"{tmp_path}/new/ names a folder, not a file"
    assert output_file_problem(tmp_path / "file" / "m.json") == f"{tmp_path / 'file'} is not a folder"
    assert output_file_problem("m.json") is None  # the current folder
    assert sorted(p.name for p in tmp_path.rglob("*")) == before
