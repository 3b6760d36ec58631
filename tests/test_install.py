"""A regular (non-editable) install of one built wheel into fresh environments: the core alone, then each extra.

Each environment sees exactly the distributions that the wheel's declared requirements (core, or core + one extra)
resolve to, linked from this interpreter's installation as an offline ``pip install`` would lay them out, and
nothing else: no pip, no test tools, no other extra. So an import of an undeclared library fails here as it would
after ``pip install neurofuzzy`` on a new machine (``cmaes`` was once imported by ``import neurofuzzy`` without
being a core dependency, and the old install test, which saw every package of this interpreter, never noticed).
"""

from __future__ import annotations

import importlib.metadata as metadata
import json
import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from packaging.requirements import Requirement

from neurofuzzy.extras import EXTRAS

ROOT = Path(__file__).resolve().parents[1]
SKIP = shutil.ignore_patterns(".git", ".venv", "runs", "build", "dist", "*.egg-info", "__pycache__", ".*_cache")
_ENVS: dict[str, tuple[Path, dict]] = {}


def _key(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """One wheel built from a copy of the source tree as a clone has it (symbolic links kept)."""
    root = tmp_path_factory.mktemp("wheel")
    src = root / "src"
    shutil.copytree(ROOT, src, symlinks=True, ignore=SKIP)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation", "-w",
                    str(root / "dist"), str(src)], env=env, check=True, capture_output=True)  # fmt: skip
    (built,) = (root / "dist").glob("neurofuzzy-*.whl")
    return built


def _requirements(wheel: Path, extra: str | None) -> list[Requirement]:
    """The wheel's own Requires-Dist that apply to the core (``extra`` None) or to the core and ``extra``."""
    with zipfile.ZipFile(wheel) as z:
        text = z.read(next(n for n in z.namelist() if n.endswith(".dist-info/METADATA"))).decode()
    lines = [line for line in text.splitlines() if line.startswith("Requires-Dist:")]
    reqs = [Requirement(line.split(":", 1)[1].strip()) for line in lines]
    return [r for r in reqs if r.marker is None or r.marker.evaluate({"extra": extra or ""})]


def _closure(requirements: list[Requirement]) -> dict[str, metadata.Distribution]:
    """Every installed distribution the requirements need, transitively (markers evaluated for this machine)."""
    found: dict[str, metadata.Distribution] = {}
    todo = [(r, r.extras) for r in requirements]
    while todo:
        req, extras = todo.pop()
        try:
            dist = metadata.distribution(req.name)
        except metadata.PackageNotFoundError:
            pytest.fail(f"{req} is required but not installed in the test interpreter (pip install -e '.[test]')")
        if _key(req.name) in found and not extras:
            continue
        found[_key(req.name)] = dist
        for line in dist.requires or []:
            sub = Requirement(line)
            if sub.marker is None or any(sub.marker.evaluate({"extra": e}) for e in (*extras, "")):
                todo.append((sub, sub.extras))
    return found


def fresh_env(wheel: Path, root: Path, extra: str | None) -> tuple[Path, dict]:
    """A new virtual environment holding the wheel and exactly its resolved requirements; (env dir, environ)."""
    if extra in _ENVS:
        return _ENVS[extra]
    env_dir, deps = root / "venv", root / "deps"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(env_dir)], check=True)
    deps.mkdir()
    for dist in _closure(_requirements(wheel, extra)).values():
        for file in dist.files or []:
            top = file.parts[0]
            if top in ("..", "__pycache__") or top.endswith(".pth") or (deps / top).exists():
                continue
            (deps / top).symlink_to(Path(dist.locate_file(top)))
    python = env_dir / "bin" / "python"
    site = subprocess.run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True).stdout.strip()  # fmt: skip
    Path(site, "resolved-requirements.pth").write_text(f"{deps}\n")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "-q", "--no-deps", "--no-index",
                    str(wheel)], cwd=root, env=env, check=True, capture_output=True)  # fmt: skip
    _ENVS[extra] = env_dir, env
    return env_dir, env


@pytest.fixture(scope="module")
def core(wheel, tmp_path_factory):
    return fresh_env(wheel, tmp_path_factory.mktemp("core"), None)


def _run(env_dir: Path, env: dict, args: list[str], cwd: Path, timeout: int = 300) -> subprocess.CompletedProcess:
    exe = args[0] if os.sep in args[0] else str(env_dir / "bin" / args[0])
    return subprocess.run([exe, *args[1:]], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


def _python(env_dir: Path, env: dict, code: str, cwd: Path) -> subprocess.CompletedProcess:
    return _run(env_dir, env, ["python", "-c", code], cwd)


@pytest.mark.slow
def test_the_core_environment_holds_the_declared_requirements_and_nothing_optional(core, tmp_path):
    env_dir, env = core
    check = subprocess.run([sys.executable, "-m", "pip", "--python", str(env_dir / "bin" / "python"), "check"],
                           env=env, capture_output=True, text=True)  # fmt: skip
    assert check.returncode == 0, check.stdout + check.stderr
    optional = sorted({m for modules in EXTRAS.values() for m in modules})
    proc = _python(env_dir, env, f"import importlib.util as u; print([m for m in {optional} if u.find_spec(m)])",
                   tmp_path)  # fmt: skip
    assert proc.returncode == 0 and proc.stdout.strip() == "[]", proc.stdout + proc.stderr


IMPORT_EVERY_MODULE = """
import importlib, json, pkgutil, sys
import neurofuzzy
from neurofuzzy.extras import MissingExtraError
needs = {}
for info in pkgutil.walk_packages(neurofuzzy.__path__, "neurofuzzy."):
    try:
        importlib.import_module(info.name)
    except MissingExtraError as exc:
        needs[info.name] = exc.extra
        assert "pip install 'neurofuzzy[" in str(exc) and "\\n" not in str(exc), str(exc)
import neurofuzzy.export
try:
    neurofuzzy.export.to_onnx
except Exception as exc:
    raise SystemExit(f"neurofuzzy.export.to_onnx: {exc!r}")
print(json.dumps({"needs": needs, "loaded": sorted(m for m in sys.modules if m.split('.')[0] in OPTIONAL)}))
"""


@pytest.mark.slow
def test_every_module_imports_with_the_core_alone_or_names_its_extra(core, tmp_path):
    env_dir, env = core
    optional = sorted({m.split(".")[0] for modules in EXTRAS.values() for m in modules})
    proc = _python(env_dir, env, f"OPTIONAL = {optional}\n" + IMPORT_EVERY_MODULE, tmp_path)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    assert report["loaded"] == []
    assert report["needs"].get("neurofuzzy.envs") == "envs"  # the environment is optional, and says so
    assert set(report["needs"].values()) <= set(EXTRAS)
    for core_module in ("neurofuzzy.train", "neurofuzzy.evaluate", "neurofuzzy.estimator", "neurofuzzy.learn.tuning"):
        assert core_module not in report["needs"]


@pytest.mark.slow
def test_installed_evaluate_runs_the_shipped_test_suite_from_another_directory(core, tmp_path):
    env_dir, env = core
    where = _python(env_dir, env, "import neurofuzzy; print(neurofuzzy.__file__)", tmp_path).stdout
    assert str(env_dir) in where and str(ROOT) not in where
    proc = _run(env_dir, env, ["neurofuzzy-evaluate", "--json", "m.json"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    row = json.loads((tmp_path / "m.json").read_text())
    assert row["n"] == 300 and row["success_rate"] == 1.0  # the untrained table on the shipped test suite
    assert "test.csv (300)" in proc.stdout


@pytest.mark.slow
def test_installed_train_help_export_and_a_tuned_run_with_the_core_alone(core, tmp_path):
    env_dir, env = core
    for command in (["neurofuzzy-train", "--help"], ["python", "-m", "neurofuzzy.train", "--help"]):
        proc = _run(env_dir, env, command, tmp_path, timeout=120)
        assert proc.returncode == 0, proc.stderr
        text = " ".join(proc.stdout.split())
        assert "--epochs N epochs per fit" in text and "(default: 15)" in text and "(default: shipped:demos)" in text
    proc = _run(env_dir, env, ["neurofuzzy-export", "shipped:paper_controller.json", "--to", "x"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "x" / "controller.fis").is_file()
    # An optional part used without its extra: one line naming the extra, exit 2, nothing written.
    proc = _run(env_dir, env, ["neurofuzzy-export", "shipped:paper_controller.json", "--onnx", "c.onnx"], tmp_path)
    assert proc.returncode == 2 and not (tmp_path / "c.onnx").exists()
    assert len(proc.stderr.strip().splitlines()) == 1 and "pip install 'neurofuzzy[onnx]'" in proc.stderr
    # CMA-ES tuning is part of the core pipeline (cmaes is a core dependency): one generation of two candidates,
    # validated (and safety-tuned if need be) on four shipped scenarios instead of the 900 of the default suites.
    for name in ("validation", "train"):
        lines = (ROOT / "data" / "scenarios" / f"{name}.csv").read_text().splitlines()[:5]
        (tmp_path / f"{name}-4.csv").write_text("\n".join(lines) + "\n")
    proc = _run(env_dir, env, ["neurofuzzy-train", "--out", "run", "--epochs", "1", "--aggregate", "0",
                               "--tune", "cmaes", "--tune-generations", "1", "--tune-population", "2",
                               "--tune-subset", "4", "--validation-scenarios", "validation-4.csv",
                               "--tune-scenarios", "train-4.csv", "--safety-scenarios", "train-4.csv",
                               "--no-tensorboard", "--threads", "1"],
                tmp_path, timeout=600)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    tuning = json.loads((tmp_path / "run" / "metrics.json").read_text())["tuning"]
    assert tuning["generations"] == 1 and tuning["parameters"] == 41


EXTRA_SMOKE = {
    "envs": "import gymnasium as gym, neurofuzzy.envs as e; print(gym.make(e.ENV_ID).reset(seed=0)[0].shape)",
    "onnx": "import onnxruntime as ort, neurofuzzy.export as x; from neurofuzzy import paper_controller; "
    "p = x.to_onnx(paper_controller(), 'c.onnx'); print(ort.InferenceSession(str(p)).get_outputs()[0].name)",
    "sklearn": "from sklearn.base import is_regressor as r; import neurofuzzy as nf; print(r(nf.ANFISRegressor()))",
    "irsim": "import irsim; print(irsim.__name__)",
    "ros": "import mcap_ros2.writer, mcap.reader; print('mcap')",
}


@pytest.mark.slow
@pytest.mark.parametrize("extra", sorted(EXTRAS))
def test_each_extra_installs_what_its_part_needs(wheel, tmp_path_factory, tmp_path, extra):
    env_dir, env = fresh_env(wheel, tmp_path_factory.mktemp(f"extra-{extra}"), extra)
    proc = _python(env_dir, env, EXTRA_SMOKE[extra], tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    others = sorted({m for e, modules in EXTRAS.items() if e != extra for m in modules} - set(EXTRAS[extra]))
    proc = _python(env_dir, env, f"import importlib.util as u; print([m for m in {others} if u.find_spec(m)])",
                   tmp_path)  # fmt: skip
    assert proc.stdout.strip() == "[]", proc.stdout  # one extra brings nothing of the others


@pytest.mark.slow
def test_a_wheel_builds_with_the_shipped_data(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    shipped = {p.relative_to(ROOT).as_posix() for p in (ROOT / "neurofuzzy" / "data").rglob("*") if p.is_file()}
    assert len(shipped) >= 45 and shipped <= names
    entry_points = zipfile.ZipFile(wheel).read(next(n for n in names if n.endswith("entry_points.txt"))).decode()
    for script in ("neurofuzzy-train", "neurofuzzy-evaluate", "neurofuzzy-export"):
        assert script in entry_points
