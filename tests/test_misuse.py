"""Misuse of the command line (issue 9): each bad input is one line and exit status 2.

Every refusal is checked the same way: ``main`` returns 2, standard error holds exactly one
line, ``proleg <command>: error: ...``, naming the thing that is wrong; no traceback.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from proleg.config import load_config
from proleg.learning.sweep import SweepError, load_sweep
from proleg.shell.cli import main

TINY = ["--set", "episode.steps=3", "--set", "reward.flat_steps=20"]


def _refused(capsys, argv: list[str], *needles: str) -> str:
    """Run ``proleg argv``; check it is refused with one line containing ``needles``."""
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"proleg {argv[0]}: error: "), err
    for needle in needles:
        assert needle in lines[0], err
    return lines[0]


def _digest(folder: Path) -> str:
    """A hash of every file (names and contents) under ``folder``."""
    digest = hashlib.sha256()
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        digest.update(str(path.relative_to(folder)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def _gl_or_skip() -> None:
    import mujoco

    from proleg.world.rendering import RenderingUnavailable, make_renderer

    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
    try:
        make_renderer(model, 32, 32).close()
    except RenderingUnavailable as error:
        pytest.skip(f"no offscreen OpenGL here (try MUJOCO_GL=egl): {error}")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    """A finished 2-episode run folder on the flat scenario (5 steps an episode)."""
    path = tmp_path_factory.mktemp("runs") / "flat__0"
    argv = ["train", "--scenario", "flat", "--episodes", "2", "--out", str(path), "--quiet"]
    assert main([*argv, "--set", "episode.steps=5", "--set", "reward.flat_steps=20"]) == 0
    return path


@pytest.fixture()
def a_file(tmp_path) -> Path:
    path = tmp_path / "afile"
    path.write_text("not a folder\n")
    return path


# -- A: filesystem mistakes ---------------------------------------------------------------------
def test_config_or_scenario_that_is_a_folder(tmp_path, capsys):
    _refused(capsys, ["config", "--show", "--config", str(tmp_path)], str(tmp_path), "folder")
    folder = tmp_path / "hills.toml"
    folder.mkdir()
    _refused(capsys, ["config", "--show", "--scenario", f"{folder}/"], str(folder), "folder")
    _refused(capsys, ["run", "--scenario", str(tmp_path), "--steps", "1"], str(tmp_path))


def test_binary_or_unreadable_toml_names_the_file(tmp_path, capsys, monkeypatch):
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\x00\xff\xfe\x89PNG")
    _refused(capsys, ["config", "--show", "--config", str(binary)], str(binary), "UTF-8")
    _refused(capsys, ["config", "--show", "--scenario", str(binary)], str(binary), "UTF-8")

    secret = tmp_path / "secret.toml"
    secret.write_text("[episode]\nsteps = 10\n")

    def denied(self, *args, **kwargs):
        raise PermissionError(13, "Permission denied", str(self))

    monkeypatch.setattr(Path, "read_bytes", denied)
    monkeypatch.setattr(Path, "read_text", denied)
    _refused(capsys, ["config", "--show", "--config", str(secret)], str(secret), "ermission")


# -- C: silent surprises ------------------------------------------------------------------------
@pytest.mark.parametrize("text", ["", "# nothing\n", "[sweep]\n", '[sweep]\nname = "x"\n'])
def test_an_empty_sweep_file_is_refused(tmp_path, capsys, text):
    path = tmp_path / "empty.toml"
    path.write_text(text)
    with pytest.raises(SweepError, match="empty"):
        load_sweep(path)
    _refused(capsys, ["sweep", str(path), "--quiet"], str(path), "empty")


def test_a_sweep_of_seeds_alone_is_still_a_sweep(tmp_path):
    path = tmp_path / "seeds.toml"
    path.write_text('[sweep]\nseeds = "0-1"\n')
    assert [cell.name for cell in load_sweep(path).cells] == ["base"]


@pytest.mark.parametrize(
    "override",
    [
        "episode.steps=10000000000000",
        "training.episodes=10000000000",
        "reward.flat_steps=10000000000",
        "training.checkpoint_every=10000000000",
        "training.episodes_per_update=1000000",
        "training.seed=100000000000000000000",
    ],
)
def test_unbounded_integers_are_bounded(capsys, override):
    key = override.split("=")[0]
    _refused(capsys, ["config", "--show", "--set", override], key, "<=")


def test_the_largest_allowed_values_still_load():
    config = load_config(
        overrides=[
            "episode.steps=1000000",
            "training.episodes=100000",
            "reward.flat_steps=1000000",
            "training.checkpoint_every=100000",
        ]
    )
    assert config.episode.steps == 1_000_000 and config.training.episodes == 100_000
