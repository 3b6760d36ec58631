"""The output policy of neurofuzzy.atomic: what a write may replace, and what a failed one leaves.

Devices are stood in for by a FIFO in a temporary folder (the machine's /dev is never touched); a full disk is
simulated by making ``os.fsync`` (or the writer) raise ``OSError(ENOSPC)``.
"""

import errno
import os
import stat

import pytest

from neurofuzzy import atomic
from neurofuzzy.atomic import OutputError, atomic_path, write_text_atomic
from neurofuzzy.safe_paths import input_among, output_file_problem, replace_problem


def listing(folder):
    return sorted(p.name for p in folder.iterdir())


def enospc(*args, **kwargs):
    raise OSError(errno.ENOSPC, "No space left on device")


def test_a_fifo_target_is_refused_and_stays_a_fifo(tmp_path):
    fifo = tmp_path / "out.json"
    os.mkfifo(fifo)
    with pytest.raises(OutputError) as info:
        write_text_atomic(fifo, "{}")
    assert str(info.value) == f"{fifo}: is a FIFO (named pipe), not a regular file; nothing was written"
    assert stat.S_ISFIFO(os.stat(fifo).st_mode) and listing(tmp_path) == ["out.json"]


def test_a_folder_target_is_refused_naming_it_not_a_temporary(tmp_path):
    folder = tmp_path / "adir"
    folder.mkdir()
    with pytest.raises(OutputError) as info:
        write_text_atomic(folder, "x")
    assert str(info.value) == f"{folder}: is a folder, not a file; nothing was written"
    assert ".tmp" not in str(info.value) and folder.is_dir() and listing(tmp_path) == ["adir"]


def test_a_symlink_to_a_file_is_followed_the_link_kept(tmp_path):
    (tmp_path / "real.json").write_text("old")
    os.chmod(tmp_path / "real.json", 0o640)
    os.symlink("real.json", tmp_path / "link.json")
    write_text_atomic(tmp_path / "link.json", "new")
    assert (tmp_path / "link.json").is_symlink() and os.readlink(tmp_path / "link.json") == "real.json"
    assert (tmp_path / "real.json").read_text() == "new"
    assert stat.S_IMODE(os.stat(tmp_path / "real.json").st_mode) == 0o640  # the file it replaced kept its mode
    assert listing(tmp_path) == ["link.json", "real.json"]


def test_a_symlink_to_a_fifo_or_folder_is_refused_naming_the_link(tmp_path):
    os.mkfifo(tmp_path / "fifo")
    (tmp_path / "dir").mkdir()
    for target in ("fifo", "dir"):
        os.symlink(target, tmp_path / f"to-{target}")
        with pytest.raises(OutputError, match=rf"^{tmp_path}/to-{target}: is a .*\(the link .* points to .*{target}\)"):
            write_text_atomic(tmp_path / f"to-{target}", "x")
    assert stat.S_ISFIFO(os.stat(tmp_path / "fifo").st_mode) and listing(tmp_path / "dir") == []


def test_a_dangling_symlink_creates_the_file_it_names(tmp_path):
    os.symlink("made.txt", tmp_path / "link.txt")
    write_text_atomic(tmp_path / "link.txt", "x")
    assert (tmp_path / "made.txt").read_text() == "x" and (tmp_path / "link.txt").is_symlink()


def test_a_full_disk_at_fsync_is_one_line_and_leaves_the_old_file(tmp_path, monkeypatch):
    (tmp_path / "m.json").write_text("old")
    monkeypatch.setattr(os, "fsync", enospc)
    with pytest.raises(OutputError) as info:
        write_text_atomic(tmp_path / "m.json", "new")
    assert str(info.value) == f"{tmp_path / 'm.json'}: No space left on device; nothing was written"
    assert info.value.errno == errno.ENOSPC
    assert (tmp_path / "m.json").read_text() == "old" and listing(tmp_path) == ["m.json"]


def test_a_full_disk_while_writing_is_one_line_and_leaves_nothing(tmp_path):
    with pytest.raises(OutputError) as info, atomic_path(tmp_path / "new.csv") as tmp:
        tmp.write_text("half")
        enospc()
    assert str(info.value) == f"{tmp_path / 'new.csv'}: No space left on device; nothing was written"
    assert listing(tmp_path) == []


def test_a_temporary_that_cannot_be_made_names_the_users_path(tmp_path, monkeypatch):
    def refuse(**kw):
        raise FileNotFoundError(errno.ENOENT, "No such file or directory", f"{kw['dir']}/.c.onnx.abc.tmp.onnx")

    monkeypatch.setattr(atomic.tempfile, "mkstemp", refuse)
    with pytest.raises(OutputError) as info:
        write_text_atomic(tmp_path / "c.onnx", "x")
    assert str(info.value) == f"{tmp_path / 'c.onnx'}: cannot write into {tmp_path}: No such file or directory"
    assert "tmp" not in str(info.value).replace(str(tmp_path), "")


def test_the_data_is_synced_before_the_rename(tmp_path, monkeypatch):
    calls = []
    real_fsync, real_replace = os.fsync, os.replace
    monkeypatch.setattr(os, "fsync", lambda fd: (calls.append("fsync"), real_fsync(fd))[1])
    monkeypatch.setattr(os, "replace", lambda a, b: (calls.append("rename"), real_replace(a, b))[1])
    write_text_atomic(tmp_path / "x.txt", "hello")
    assert calls[:2] == ["fsync", "rename"]  # then the folder's entry is synced too
    assert (tmp_path / "x.txt").read_text() == "hello"


def test_the_pre_checks_follow_the_same_policy(tmp_path):
    os.mkfifo(tmp_path / "fifo")
    (tmp_path / "real").write_text("x")
    os.symlink("real", tmp_path / "link")
    assert output_file_problem(tmp_path / "fifo") == f"{tmp_path / 'fifo'} is a FIFO (named pipe), not a regular file"
    assert output_file_problem(tmp_path / "link") is None and replace_problem(tmp_path / "missing") is None
    assert input_among(tmp_path / "link", [tmp_path / "other", tmp_path / "real"]) == tmp_path / "real"
    assert input_among(tmp_path / "missing", [tmp_path / "real"]) is None


def test_the_scenario_generator_reports_a_fifo_out_in_one_line(tmp_path, capsys):
    from neurofuzzy.world.scenarios import main

    os.mkfifo(tmp_path / "s.csv")
    with pytest.raises(SystemExit) as info:
        main(["--out", str(tmp_path / "s.csv"), "--n", "2"])
    err = capsys.readouterr().err
    assert info.value.code == 2 and err.count("\n") == 1
    assert f"error: --out {tmp_path / 's.csv'}: is a FIFO (named pipe), not a regular file" in err
    assert stat.S_ISFIFO(os.stat(tmp_path / "s.csv").st_mode)
