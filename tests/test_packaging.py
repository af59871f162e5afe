"""The packaging: an SPDX license, and a lock that pins everything the ranges name."""

import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def _name(requirement: str) -> str:
    return re.split(r"[<>=!~\[ ;]", requirement, maxsplit=1)[0].lower().replace("_", "-")


def _pins(path: Path) -> dict[str, str]:
    pins = {}
    for line in path.read_text().splitlines():
        if "==" in line and not line.lstrip().startswith("#"):
            name, version = line.split("==")
            pins[name.strip().lower()] = version.strip()
    return pins


def test_the_license_is_an_spdx_string():
    """A TOML table is deprecated by setuptools (unsupported from 2027-02-18)."""
    assert PYPROJECT["project"]["license"] == "MIT"
    build = PYPROJECT["build-system"]["requires"]
    assert "setuptools>=77" in build  # the first setuptools that reads an SPDX string


def test_the_locks_pin_every_dependency_and_extra():
    project = PYPROJECT["project"]
    wanted = {_name(r) for r in project["dependencies"]}
    for extra, requirements in project["optional-dependencies"].items():
        if extra != "sb3":  # pulls torch: not locked (scripts/train_ppo.py only)
            wanted |= {_name(r) for r in requirements}
    for lock, mujoco in (("lock.txt", "4.2.0"), ("lock-mujoco-4.0.1.txt", "4.0.1")):
        pins = _pins(ROOT / "requirements" / lock)
        assert wanted <= set(pins), (lock, wanted - set(pins))
        assert pins["mujoco"] == mujoco
        # the same numpy and the rest alike: only MuJoCo's own packages differ
        assert pins["numpy"] == "2.4.6"
    new, old = (
        _pins(ROOT / "requirements/lock.txt"),
        _pins(ROOT / "requirements/lock-mujoco-4.0.1.txt"),
    )
    assert {k for k in new if new[k] != old.get(k)} == {
        "mujoco",
        "mujoco-core",
        "mujoco-studio",
        "mujoco-studio-wasm",
    }


def test_the_locks_say_how_they_were_made_and_the_readme_installs_them():
    notes = (ROOT / "requirements/README.md").read_text()
    for lock in ("lock.txt", "lock-mujoco-4.0.1.txt"):
        header = (ROOT / "requirements" / lock).read_text().splitlines()[1]
        command = header.lstrip("# ").strip()
        assert command.startswith("uv pip compile pyproject.toml")
        # the documented command (wrapped over lines there) is the one in the header
        assert " ".join(notes.replace("\\\n", " ").split()).count(command) == 1, lock
    readme = (ROOT / "README.md").read_text()
    assert "    pip install -c requirements/lock.txt . && proleg train\n" in readme
    assert '    pip install -c requirements/lock.txt ".[test]" && python -m pytest\n' in readme
    assert (
        'pip install -c requirements/lock.txt ".[test]" && python -m pytest'
        in (ROOT / ".ci/run").read_text()
    )
