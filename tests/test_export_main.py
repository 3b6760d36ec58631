"""``python -m neurofuzzy.export``: outputs that are FIFOs, folders, links or the input itself, and a full disk.

Each case asserts the one line on stderr, the exit code and what is on disk afterwards."""

import errno
import os
import shutil
import stat

import pytest

from neurofuzzy.export.__main__ import main
from neurofuzzy.fuzzy.controller_file import PAPER_CONTROLLER_PATH
from tests.support import assert_one_line, run_cli, tree

PROG = "python -m neurofuzzy.export: error: "


@pytest.fixture
def controller(tmp_path):
    shutil.copy(PAPER_CONTROLLER_PATH, tmp_path / "pc.json")
    return tmp_path / "pc.json"


def test_an_onnx_fifo_is_refused_before_anything_is_read(tmp_path, capsys, controller):
    os.mkfifo(tmp_path / "c.onnx")
    before = tree(tmp_path)
    code, out, err = run_cli(main, [controller, "--to", tmp_path / "x", "--onnx", tmp_path / "c.onnx"], capsys)
    assert code == 2 and out == ""
    assert_one_line(err, f"{PROG}--onnx: {tmp_path / 'c.onnx'} is a FIFO (named pipe), not a regular file")
    assert stat.S_ISFIFO(os.stat(tmp_path / "c.onnx").st_mode) and tree(tmp_path) == before
    assert not (tmp_path / "x").exists()  # --to wrote nothing either


def test_an_onnx_folder_is_refused_naming_it_not_a_temporary(tmp_path, capsys, controller):
    (tmp_path / "adir").mkdir()
    code, out, err = run_cli(main, [controller, "--onnx", tmp_path / "adir"], capsys)
    assert code == 2 and out == ""
    assert_one_line(err, f"{PROG}--onnx: {tmp_path / 'adir'} is a folder, not a file")
    assert ".tmp" not in err and list((tmp_path / "adir").iterdir()) == []


def test_an_onnx_symlink_is_followed_and_kept(tmp_path, capsys, controller):
    (tmp_path / "real.onnx").write_text("old")
    os.symlink("real.onnx", tmp_path / "c.onnx")
    code, out, err = run_cli(main, [controller, "--onnx", tmp_path / "c.onnx"], capsys)
    assert code == 0 and err == ""
    assert (tmp_path / "c.onnx").is_symlink() and (tmp_path / "real.onnx").read_bytes()[:2] != b"ol"


@pytest.mark.parametrize("output", ["pc.json", "link.onnx"])
def test_the_input_controller_is_never_an_output(tmp_path, capsys, controller, output):
    os.symlink("pc.json", tmp_path / "link.onnx")
    before = tree(tmp_path)
    code, out, err = run_cli(main, [controller, "--onnx", tmp_path / output], capsys)
    assert code == 2 and out == ""
    assert_one_line(err, f"{PROG}--onnx: {tmp_path / output} is the input controller {controller}; it would be "
                    "overwritten")  # fmt: skip
    assert tree(tmp_path) == before and (tmp_path / "link.onnx").is_symlink()


def test_a_fis_exported_into_its_own_folder_is_refused(tmp_path, capsys, controller):
    assert run_cli(main, [controller, "--to", tmp_path / "x"], capsys)[0] == 0
    before = tree(tmp_path)
    code, out, err = run_cli(main, [tmp_path / "x" / "controller.fis", "--to", tmp_path / "x"], capsys)
    assert code == 2 and out == ""
    assert_one_line(err, f"{PROG}--to: {tmp_path / 'x' / 'controller.fis'} is the input controller")
    assert tree(tmp_path) == before


def test_a_full_disk_is_one_line_and_every_file_is_whole_or_absent(tmp_path, capsys, controller, monkeypatch):
    real_fsync, calls = os.fsync, []

    def fill_up(fd):  # the third file finds the disk full
        calls.append(fd)
        if len(calls) >= 5:  # each file: its data, then its folder
            raise OSError(errno.ENOSPC, "No space left on device")
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", fill_up)
    code, out, err = run_cli(main, [controller, "--to", tmp_path / "x"], capsys)
    assert code == 2 and out == ""
    assert_one_line(err, f"{PROG}{tmp_path / 'x' / 'controller.fis'}: No space left on device; nothing was written")
    assert sorted(p.name for p in (tmp_path / "x").iterdir()) == ["rules.csv", "rules.md"]  # no temporary left
    monkeypatch.undo()
    assert run_cli(main, [controller, "--to", tmp_path / "y"], capsys)[0] == 0
    for name in ("rules.csv", "rules.md"):
        assert (tmp_path / "x" / name).read_bytes() == (tmp_path / "y" / name).read_bytes()
