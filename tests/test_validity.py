"""Issue 15 (1) and (5): degenerate or non-finite controllers are refused in one line by the loader and by every
exporter (nothing written), and a file that is not a controller JSON (a checkpoint, binary, empty, not an object)
gives one line, also from ``python -m neurofuzzy.evaluate`` (exit 2)."""

import json
import re

import pytest
import torch

from neurofuzzy.evaluate import main as evaluate_main
from neurofuzzy.export import export_all
from neurofuzzy.export.__main__ import main as export_main
from neurofuzzy.export.fis import write_fis, write_layer_fis
from neurofuzzy.export.fll import write_fll, write_layer_fll
from neurofuzzy.export.onnx import to_onnx
from neurofuzzy.fuzzy.controller_file import ControllerFileError, build_controller, load_controller, save_controller
from neurofuzzy.fuzzy.validity import InvalidLayerError, check_layer
from tests.support import make_layer, run_cli


def shared_doc(tmp_path) -> dict:
    save_controller(build_controller(dtype=torch.float64), tmp_path / "good.json")
    return json.loads((tmp_path / "good.json").read_text())


def centre_far(d):
    d["inputs"][0]["tuned_terms"][2]["centre"] = 1e308


def width_tiny(d):
    d["width_floor"] = 1e-300
    d["inputs"][1]["tuned_terms"][1]["width"] = 1e-300


def singleton_huge(d):
    d["table"]["singletons"]["M"][3] = 1e300


DEGENERATE = [
    (centre_far, r"input 'theta_obs' term 'SL': centre 1e\+308: expected within 100 universe widths"),
    (width_tiny, r"input 'd_obs' term 'M': width 1e-300: expected at least 1e-06 of the universe's width"),
    (singleton_huge, r"r11: singleton 1e\+300: expected at most 1e\+06 in magnitude"),
]


@pytest.mark.parametrize(("edit", "match"), DEGENERATE, ids=["centre", "width", "singleton"])
def test_the_loader_refuses_degenerate_numbers_in_one_line(tmp_path, edit, match):
    doc = shared_doc(tmp_path)
    edit(doc)
    (tmp_path / "bad.json").write_text(json.dumps(doc))
    with pytest.raises(ControllerFileError, match=rf"bad\.json: \(numbers\): a degenerate controller: {match}") as e:
        load_controller(tmp_path / "bad.json")
    assert "\n" not in str(e.value)
    with pytest.raises(ControllerFileError, match=match):
        load_controller(tmp_path / "bad.json", dtype=torch.float32)


def test_an_absurd_gbell_slope_in_a_generic_file_is_refused(tmp_path):
    save_controller(make_layer("gbell", 1, "shared"), tmp_path / "g.json")
    doc = json.loads((tmp_path / "g.json").read_text())
    doc["inputs"][2]["terms"][1]["slope"] = 1e12
    (tmp_path / "g.json").write_text(json.dumps(doc))
    with pytest.raises(ControllerFileError, match=r"input 'x3' term 'mf2': slope 1e\+12: expected a gbell slope in "
                                                  r"\[0\.5, 1000\]"):  # fmt: skip
        load_controller(tmp_path / "g.json")


def test_check_layer_against_hand_made_cases():
    good = build_controller(dtype=torch.float64)
    assert check_layer(good) == [] and check_layer(make_layer("gbell", 1, "per-rule")) == []
    with torch.no_grad():
        good.term_widths[0] = 1e-4  # small but reachable: 5.6e-7 of the universe's width ... refused at 1e-6
    assert check_layer(good) and "input 'theta_obs' term 'LL': width 0.0001" in check_layer(good)[0]
    per_rule = make_layer("gaussian", 1, "per-rule", n_outputs=2)
    with torch.no_grad():
        per_rule.coefficients[4, 1, 1] = float("inf")
        per_rule.singletons[7, 0] = float("nan")
    problems = check_layer(per_rule)
    assert problems == ["rule 8 output 'y1': singleton nan: expected a finite number",
                        "rule 5 output 'y2': linear coefficients summing to inf: expected a finite number"]  # fmt: skip


def nan_layers():
    shared = build_controller(dtype=torch.float64)
    generic = make_layer("gbell", 1, "shared")
    with torch.no_grad():
        shared.singletons[3, 0] = float("nan")
        generic.term_centres[1] = 1e300
    return shared, generic


WRITERS = {
    "save_controller": lambda layer, d: save_controller(layer, d / "controller.json"),
    "write_fis": lambda layer, d: write_fis(layer, d / "c.fis"),
    "write_fll": lambda layer, d: write_fll(layer, d / "c.fll"),
    "write_layer_fis": lambda layer, d: write_layer_fis(layer, d / "c.fis"),
    "write_layer_fll": lambda layer, d: write_layer_fll(layer, d / "c.fll"),
    "to_onnx": lambda layer, d: to_onnx(layer, d / "c.onnx"),
    "export_all": lambda layer, d: export_all(layer, d / "out"),
}


@pytest.mark.parametrize("writer", list(WRITERS))
def test_every_exporter_refuses_a_degenerate_controller_and_writes_nothing(tmp_path, writer):
    shared, generic = nan_layers()
    for layer, what in ((shared, r"r04: singleton nan"), (generic, r"input 'x1' term 'mf2': centre 1e\+300")):
        if writer in ("write_fis", "write_fll") and layer is generic:
            continue  # the Table-1 writers refuse gbell / order 1 anyway
        with pytest.raises(ValueError, match=r"not (written|exported)|nothing written") as info:
            WRITERS[writer](layer, tmp_path)
        message = str(info.value)
        assert "\n" not in message and str(tmp_path) in message
        if writer != "to_onnx" or layer is generic:  # to_onnx names non-finite parameters by name first
            assert isinstance(info.value, InvalidLayerError)
            assert re.search(what, message), message
        assert list(tmp_path.iterdir()) == []  # no file, no temporary, no folder


def test_python_dash_m_export_of_a_degenerate_controller_exits_2_and_writes_nothing(tmp_path, capsys):
    doc = shared_doc(tmp_path)
    centre_far(doc)
    (tmp_path / "bad.json").write_text(json.dumps(doc))
    args = [tmp_path / "bad.json", "--to", tmp_path / "out", "--onnx", tmp_path / "c.onnx"]
    assert export_main([str(a) for a in args]) == 2
    err = capsys.readouterr().err.strip()
    expected = f"python -m neurofuzzy.export: error: {tmp_path / 'bad.json'}: (numbers): a degenerate controller"
    assert "\n" not in err and err.startswith(expected)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.json", "good.json"]


# --- files that are not controller JSON ------------------------------------------------------------------


def not_controllers(tmp_path):
    torch.save({"model": {"w": torch.zeros(3)}, "step": 1}, tmp_path / "checkpoint.pt")
    (tmp_path / "random.bin").write_bytes(bytes(range(256)) * 4)
    (tmp_path / "empty.json").write_text("")
    (tmp_path / "list.json").write_text("[1, 2, 3]\n")
    (tmp_path / "nul.json").write_bytes(b'{"a": 1}\x00\x00')
    return {
        "checkpoint.pt": r"is not a controller JSON file: byte \d+ is not UTF-8 text \(a zip archive: a torch "
                         r"checkpoint\? use the run folder's controller\.json",
        "random.bin": r"is not a controller JSON file: byte 128 is not UTF-8 text \(a binary file\?",
        "empty.json": r"is not a controller JSON file: the file is empty",
        "list.json": r"\(top level\): is not a controller JSON file: expected a JSON object \{\.\.\.\}, got list",
        "nul.json": r"is not a controller JSON file: it holds NUL bytes",
    }  # fmt: skip


def test_files_that_are_not_controller_json_give_one_line(tmp_path):
    for name, match in not_controllers(tmp_path).items():
        with pytest.raises(ControllerFileError, match=match) as info:
            load_controller(tmp_path / name)
        assert "\n" not in str(info.value) and str(info.value).startswith(str(tmp_path / name))


@pytest.mark.parametrize("name", ["checkpoint.pt", "random.bin", "empty.json", "list.json"])
def test_evaluate_with_a_checkpoint_or_binary_controller_exits_2_in_one_line(tmp_path, capsys, name):
    """In-process (``python -m neurofuzzy.evaluate`` as a child refusing a controller: test_evaluate_outputs)."""
    match = not_controllers(tmp_path)[name]
    code, out, err = run_cli(evaluate_main, ["--controller", tmp_path / name], capsys)
    err = err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert re.search(match, err) and str(tmp_path / name) in err
    assert out == ""
