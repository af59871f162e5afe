"""The layers of Fig. 1 only point down: each subpackage imports only those below it.

    control < learners, formats < export, robot < world < config < learning, envs < shell

in the one order ``ORDER`` that the README's Layout and ``proleg/__init__``'s docstring
list too (a test compares the three); ``ALLOWED`` says which layers each may import, all
of them before it in ``ORDER``. ``control``, ``learners``, ``formats``, ``export`` and
``robot`` are numpy only (they could drive a real robot: no simulator); the package root
holds only the version and imports nothing. Every import statement counts, those inside
functions too, and ``from proleg import X`` and ``import proleg; proleg.X`` count as
importing ``proleg.X``.
"""

import ast
from pathlib import Path

import pytest

import proleg

ROOT = Path(proleg.__file__).parent
README = Path(__file__).parents[1] / "README.md"  # the repository's, also when installed
#: The layers, lowest first: each imports only layers before it.
ORDER = [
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
]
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
    "shell": set(ORDER),
}
SIMULATORS = {"mujoco", "gymnasium", "ray", "matplotlib"}
#: The layers that could run on a real robot: numpy only, no simulator.
NUMPY_ONLY = {"control", "learners", "formats", "export", "robot"}


def _layer(path: Path) -> str:
    relative = path.relative_to(ROOT)
    return relative.parts[0] if len(relative.parts) > 1 else relative.stem


def _imports(source: str, name: str = "<module>") -> list[tuple[int, str]]:
    """Every module an import statement names, with its line.

    ``from proleg import a, b`` names ``proleg.a`` and ``proleg.b``; after ``import proleg``
    every attribute ``proleg.x`` read names ``proleg.x``; the root's own dunders
    (``proleg.__version__``, ``proleg.__file__``) name the root.
    """
    tree = ast.parse(source, name)
    found = []
    bare = False
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
            bare |= any(alias.name == "proleg" and alias.asname is None for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module == "proleg":
            found += [(node.lineno, f"proleg.{alias.name}") for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.append((node.lineno, node.module))
        elif isinstance(node, ast.ImportFrom) and node.level > 0:
            found.append((node.lineno, "<relative>"))
    if bare:
        found += [
            (node.lineno, f"proleg.{node.attr}")
            for node in ast.walk(tree)
            if isinstance(node, ast.Attribute)
            and isinstance(node.value, ast.Name)
            and node.value.id == "proleg"
        ]
    return [(line, _without_root_dunder(module)) for line, module in found]


def _without_root_dunder(module: str) -> str:
    parts = module.split(".")
    return "proleg" if parts[0] == "proleg" and parts[1:2] and parts[1].startswith("__") else module


def import_problems(source: str, layer: str, name: str = "<module>") -> list[str]:
    """The imports of a module of ``layer`` that point up or sideways, one line each."""
    wrong = []
    for line, module in _imports(source, name):
        parts = module.split(".")
        if module == "<relative>":
            wrong.append(f"line {line}: a relative import")
        elif parts[0] == "proleg" and len(parts) > 1 and parts[1] not in ALLOWED[layer]:
            wrong.append(f"line {line}: {module}")
        elif layer in NUMPY_ONLY and parts[0] in SIMULATORS:
            wrong.append(f"line {line}: {module} ({layer} imports no simulator)")
    return wrong


MODULES = sorted(p for p in ROOT.rglob("*.py") if _layer(p) in ALLOWED)


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_point_down(path):
    layer = _layer(path)
    wrong = import_problems(path.read_text(), layer, str(path))
    assert not wrong, f"{path.relative_to(ROOT)} ({layer}) imports above its layer: {wrong}"


@pytest.mark.parametrize(
    ("source", "layer"),
    [
        ("from proleg import shell\n", "world"),
        ("from proleg import config, world\n", "world"),
        ("from proleg import DEFAULT_EPISODE_STEPS\n", "world"),  # a constant of no layer
        ("def f():\n    from proleg import learning\n", "control"),
        ("import proleg\nproleg.shell.cli.main()\n", "envs"),
        ("import proleg.world\n", "robot"),
        ("from proleg.learners import EpisodicReinforce\n", "control"),
        ("import gymnasium\n", "learners"),
        ("from . import feedback\n", "control"),
    ],
)
def test_the_checker_refuses_an_import_up_in_every_spelling(source, layer):
    assert import_problems(source, layer), source


def test_the_checker_lets_the_version_and_imports_down_through():
    source = (
        "import proleg\nimport proleg.control\nfrom proleg import __version__, control\n"
        "from proleg.formats import policy_file\nhome = proleg.__file__\n"
    )
    assert import_problems(source, "export") == []


def test_every_layer_imports_only_layers_before_it():
    for index, layer in enumerate(ORDER):
        assert ALLOWED[layer] - {"scenarios"} <= set(ORDER[: index + 1]), layer
    assert set(ALLOWED) == set(ORDER)


def test_the_readme_and_the_package_docstring_give_the_same_order():
    readme = README.read_text()
    layout = readme[readme.index("## Layout") :].split("\n## ")[0]
    listed = [
        line.split()[0].removeprefix("src/proleg/").rstrip("/").removesuffix(".py")
        for line in layout.splitlines()
        if line.strip().startswith("src/proleg/")
    ]
    assert [name for name in listed if name != "scenarios"] == ORDER
    docstring = [
        line.split("``")[1].removeprefix("proleg.")
        for line in proleg.__doc__.splitlines()
        if line.startswith("- ``proleg.")
    ]
    assert docstring == ORDER


def test_the_package_root_holds_only_the_version():
    assert _imports((ROOT / "__init__.py").read_text()) == []
    assert {m for _, m in _imports((ROOT / "__main__.py").read_text())} == {"proleg.shell.cli"}
    names = {n for n in vars(proleg) if not n.startswith("__")} - {
        p.stem for p in ROOT.iterdir() if p.is_dir() or p.suffix == ".py"
    }
    assert names == set(), names


def test_every_module_is_in_a_layer():
    others = [p for p in ROOT.rglob("*.py") if _layer(p) not in ALLOWED]
    assert sorted(p.name for p in others) == ["__init__.py", "__main__.py"]


def test_shell_modules_form_no_circle_and_only_cli_lists_the_commands():
    shell = {p.stem: p for p in (ROOT / "shell").glob("*.py") if p.stem != "__init__"}
    graph = {
        name: {
            module.split(".")[2]
            for _, module in _imports(path.read_text())
            if module.startswith("proleg.shell.") and module.split(".")[2] in shell
        }
        | {
            alias
            for _, module in _imports(path.read_text())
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
