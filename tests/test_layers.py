"""The layers of Fig. 1 only point down: each subpackage imports only those below it.

    control < world < config < learning, envs < shell
    control < export < shell

``control`` is numpy only (it could drive a real robot: no simulator); ``export`` writes
it as C, MicroPython and JSON from ``control`` alone; the package root
only holds the version and registers the Gymnasium id (with ``os`` and ``sys``, to end the
``proleg`` command in one line on a Ctrl-C meanwhile). Every import statement counts,
those inside functions too.
"""

import ast
from pathlib import Path

import pytest

import proleg

ROOT = Path(proleg.__file__).parent
ALLOWED = {
    "control": {"control"},
    "learners": {"control", "learners"},
    "formats": {"control", "formats"},
    "export": {"control", "formats", "export"},
    "robot": {"control", "formats", "robot"},
    "world": {"control", "formats", "robot", "world"},
    "config": {"control", "learners", "world", "config", "scenarios"},
    "learning": {"control", "learners", "formats", "world", "config", "learning"},
    "envs": {"control", "formats", "world", "config", "envs"},
    "shell": {
        "control",
        "learners",
        "formats",
        "export",
        "robot",
        "world",
        "config",
        "learning",
        "envs",
        "shell",
    },
}
SIMULATORS = {"mujoco", "gymnasium", "ray", "matplotlib"}
#: The layers that could run on a real robot: numpy only, no simulator.
NUMPY_ONLY = {"control", "learners", "formats", "export", "robot"}


def _layer(path: Path) -> str:
    relative = path.relative_to(ROOT)
    return relative.parts[0] if len(relative.parts) > 1 else relative.stem


def _imports(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(), str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.append((node.lineno, node.module))
        elif isinstance(node, ast.ImportFrom) and node.level > 0:
            found.append((node.lineno, "<relative>"))
    return found


MODULES = sorted(p for p in ROOT.rglob("*.py") if _layer(p) in ALLOWED)


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_point_down(path):
    layer = _layer(path)
    wrong = []
    for line, module in _imports(path):
        parts = module.split(".")
        if module == "<relative>":
            wrong.append(f"line {line}: a relative import")
        elif parts[0] == "proleg" and len(parts) > 1 and parts[1] not in ALLOWED[layer]:
            wrong.append(f"line {line}: {module}")
        elif layer in NUMPY_ONLY and parts[0] in SIMULATORS:
            wrong.append(f"line {line}: {module} ({layer} imports no simulator)")
    assert not wrong, f"{path.relative_to(ROOT)} ({layer}) imports above its layer: {wrong}"


def test_the_package_root_only_registers():
    for path in (ROOT / "__init__.py", ROOT / "__main__.py"):
        modules = {m for _, m in _imports(path)}
        assert modules <= {"gymnasium", "os", "sys", "proleg.shell.cli"}, (path.name, modules)


def test_every_module_is_in_a_layer():
    others = [p for p in ROOT.rglob("*.py") if _layer(p) not in ALLOWED]
    assert sorted(p.name for p in others) == ["__init__.py", "__main__.py"]


def test_shell_modules_form_no_circle_and_only_cli_lists_the_commands():
    shell = {p.stem: p for p in (ROOT / "shell").glob("*.py") if p.stem != "__init__"}
    graph = {
        name: {
            module.split(".")[2]
            for _, module in _imports(path)
            if module.startswith("proleg.shell.") and module.split(".")[2] in shell
        }
        | {
            alias
            for _, module in _imports(path)
            if module == "proleg.shell"
            for alias in _from_names(path)
            if alias in shell
        }
        for name, path in shell.items()
    }
    assert all("cli" not in deps for name, deps in graph.items() if name != "cli"), graph
    visiting, done = set(), set()

    def visit(name, trail):
        assert name not in visiting, f"import circle: {' -> '.join([*trail, name])}"
        if name in done:
            return
        visiting.add(name)
        for dep in graph[name]:
            visit(dep, [*trail, name])
        visiting.discard(name)
        done.add(name)

    for name in graph:
        visit(name, [])


def _from_names(path: Path) -> set[str]:
    """The names of ``from proleg.shell import a, b``."""
    tree = ast.parse(path.read_text(), str(path))
    return {
        alias.name
        for node in ast.walk(tree)
        if isinstance(node, ast.ImportFrom) and node.module == "proleg.shell"
        for alias in node.names
    }
