"""The package's layering, read from the import statements of every module (ast, so nothing is imported):
the fuzzy core imports nothing of the robot's world, learning or views; the world draws nothing and trains
nothing; the package never imports the top-level scripts."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "neurofuzzy"
MODULES = sorted(PACKAGE.rglob("*.py"))


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path) -> set[str]:
    """Every module a file imports, absolute (relative imports resolved), including those inside functions."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            found.add(base)
            found.update(f"{base}.{alias.name}" for alias in node.names)
    return found


def offending(folder: str, forbidden: tuple[str, ...]) -> list[str]:
    bad = []
    for path in MODULES:
        if module_name(path).startswith(f"neurofuzzy.{folder}"):
            for mod in sorted(imports(path)):
                if any(mod == f or mod.startswith(f + ".") for f in forbidden):
                    bad.append(f"{path.relative_to(PACKAGE.parent)} imports {mod}")
    return bad


def test_the_walker_sees_imports():
    found = imports(PACKAGE / "learn" / "pipeline.py")
    assert "neurofuzzy.world.expert" in found and "neurofuzzy.export" in found  # the latter inside a method
    assert len(MODULES) > 30


def test_fuzzy_core_imports_nothing_of_world_learning_or_views():
    forbidden = ("neurofuzzy.world", "neurofuzzy.learn", "neurofuzzy.views", "neurofuzzy.export",
                 "neurofuzzy.train", "neurofuzzy.evaluate", "matplotlib")  # fmt: skip
    assert offending("fuzzy", forbidden) == []


def test_world_draws_nothing_and_trains_nothing():
    forbidden = ("matplotlib", "neurofuzzy.learn", "neurofuzzy.views", "neurofuzzy.train", "neurofuzzy.evaluate")
    assert offending("world", forbidden) == []


@pytest.mark.parametrize("script", ["train", "evaluate", "tests", "bench"])
def test_the_package_never_imports_the_scripts(script):
    bad = [f"{p.relative_to(PACKAGE.parent)}" for p in MODULES
           if any(m == script or m.startswith(script + ".") for m in imports(p))]  # fmt: skip
    assert bad == []


#: A package module longer than this holds more than one job (split it: a file format, a generator, a phase).
MAX_MODULE_LINES = 500


def test_no_package_module_is_longer_than_the_limit():
    lengths = {module_name(p): len(p.read_text(encoding="utf-8").splitlines()) for p in MODULES}
    long = {name: n for name, n in lengths.items() if n > MAX_MODULE_LINES}
    assert long == {}, f"modules over {MAX_MODULE_LINES} lines: {long}"
