"""Fuzzing the command line's parsing and validation (issue 9), with Hypothesis.

Every command is called in-process with budgets too small to run long (a few control steps,
one episode). Whatever the arguments, ``proleg`` must exit 0 or 2 (1 only for the one-line
"simulation failed" of a world that diverged, which is not a misuse), never print a
traceback, and a refused command must leave the run folder it names exactly as it was.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import itertools
import math
import os
import typing
from pathlib import Path

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from helpers import ADAPTIVE, folder_digest
from proleg.config import Config
from proleg.shell.cli import main

SETTINGS = {
    "deadline": None,
    "database": None,
    "suppress_health_check": [HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
}
FAST = ["--set", "reward.flat_steps=20"]


def _config_keys() -> list[str]:
    """The real ``section.key`` names of the configuration."""
    hints = typing.get_type_hints(Config)
    return [
        f"{name}.{field.name}" for name, cls in hints.items() for field in dataclasses.fields(cls)
    ]


KEYS = _config_keys()


# -- what the fuzzer draws ----------------------------------------------------------------------
def _toml_float(value: float) -> str:
    if math.isnan(value):
        return "nan"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return repr(value)


values = st.one_of(
    st.integers(min_value=-(2**70), max_value=2**70).map(str),
    st.integers(min_value=-3, max_value=30).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(_toml_float),
    st.sampled_from(["true", "false", "nan", "-inf", "1e308", "-0.0", "0", "[]", "{}", '""']),
    st.text(alphabet="abcxyz_-. ", max_size=8).map(lambda s: f'"{s}"'),
    st.lists(st.integers(-5, 5), max_size=4).map(lambda v: "[" + ", ".join(map(str, v)) + "]"),
    st.lists(st.floats(allow_nan=True), max_size=3).map(
        lambda v: "[" + ", ".join(_toml_float(x) for x in v) + "]"
    ),
    st.sampled_from(["output", "parameter", "zero", "moving_average", "sine", "flat", "euler"]),
    st.text(max_size=12),  # garbage
)
junk_keys = st.one_of(
    st.text(alphabet="abcdefghijklmnopqrstuvwxyz_.", min_size=0, max_size=20),
    st.sampled_from(["episode", "episode.", ".steps", "episode.steps.x", "x.y", "robot.n_segment"]),
)
keys = st.one_of(st.sampled_from(KEYS), st.sampled_from(KEYS), junk_keys)
overrides = st.lists(
    st.one_of(
        st.tuples(keys, values).map(lambda kv: f"{kv[0]}={kv[1]}"),
        st.text(max_size=15),  # no "=" at all, or anything
    ),
    max_size=4,
)

#: Plausible values of the right kind for a real key (many are still out of range).
plausible = st.one_of(
    st.integers(1, 40).map(str),
    st.floats(0.001, 2.0).map(repr),
    st.sampled_from(["true", "false", "[]", "[0.1, 0.2]"]),
)
plausible_overrides = st.lists(
    st.tuples(st.sampled_from(KEYS), plausible).map("=".join), min_size=1, max_size=3
)
#: For the commands that run: as often no override (so that they do run) as some.
few_overrides = st.one_of(
    st.just([]),
    plausible_overrides,
    st.lists(st.tuples(keys, values).map("=".join), max_size=2),
)

#: ``--steps``: a few, or refused (< 1 or > 1 000 000); never a legal long episode.
few_steps = st.one_of(st.integers(1, 5), st.integers(max_value=0), st.integers(min_value=1_000_001))


def _set(texts: list[str]) -> list[str]:
    return [arg for text in texts for arg in ("--set", text)]


@dataclasses.dataclass
class World:
    """The files the fuzzer names: a finished run folder and a few traps."""

    root: Path
    run: Path
    counter: itertools.count = dataclasses.field(default_factory=itertools.count)

    def fresh(self) -> Path:
        return self.root / "out" / f"o{next(self.counter)}"


@pytest.fixture(scope="module")
def world(tmp_path_factory) -> World:
    root = tmp_path_factory.mktemp("fuzz")
    run = root / "run"
    argv = [
        "train",
        *ADAPTIVE,
        "--episodes",
        "2",
        "--set",
        "episode.steps=4",
        *FAST,
        "--out",
        str(run),
    ]
    assert main([*argv, "--quiet"]) == 0
    (root / "binary.toml").write_bytes(b"\x00\xff\xfe")
    (root / "folder.toml").mkdir()
    (root / "afile").write_text("x\n")
    (root / "partial.toml").write_text('[episode]\nsteps = 3\n[terrain]\nkind = "flat"\n')
    cwd = os.getcwd()
    os.chdir(root)  # a stray relative path lands here, never in the repository
    try:
        yield World(root, run)
    finally:
        os.chdir(cwd)


def _paths(world: World) -> st.SearchStrategy[str]:
    return st.sampled_from(
        [
            str(world.run),
            str(world.run / "config.toml"),
            str(world.run / "policy.json"),
            str(world.root / "binary.toml"),
            str(world.root / "folder.toml"),
            str(world.root / "folder.toml") + "/",
            str(world.root / "afile"),
            str(world.root / "afile" / "x.toml"),
            str(world.root / "partial.toml"),
            "/proc/x.toml",
            "",
            "climb",
            "flat",
            "paper",
            "moon",
        ]
    )


def _call(argv: list[str]) -> tuple[int, str]:
    """``main(argv)`` with its output captured (argparse's refusals return 2 too)."""
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        code = main(argv)
    return code, err.getvalue()


def _check(argv: list[str], world: World | None = None) -> int:
    """Run ``argv``; exit 0/2 (or a diverged world), no traceback, a refusal changes nothing."""
    before = folder_digest(world.run) if world is not None else None
    code, err = _call(argv)
    event(f"exit {code}")
    assert "Traceback" not in err, f"proleg {argv}:\n{err}"
    if code == 1:
        assert "simulation failed" in err and len(err.strip().splitlines()) == 1, (argv, err)
    else:
        assert code in (0, 2), (argv, code, err)
    if code == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1, (argv, err)
        assert lines[0].startswith(f"proleg {argv[0]}: error: "), (argv, err)
    if code != 0 and world is not None:
        assert folder_digest(world.run) == before, f"proleg {argv} changed {world.run}"
    return code


# -- the fuzz tests -----------------------------------------------------------------------------
@settings(max_examples=300, **SETTINGS)
@given(data=st.data(), sets=st.one_of(overrides, plausible_overrides))
def test_config_show_with_anything(world, data, sets):
    argv = ["config", "--show", *_set(sets)]
    if data.draw(st.booleans()):
        argv += ["--scenario", data.draw(st.one_of(_paths(world), st.text(max_size=10)))]
    if data.draw(st.booleans()):
        argv += ["--config", data.draw(st.one_of(_paths(world), st.text(max_size=10)))]
    _check(argv)


@settings(max_examples=50, **SETTINGS)
@given(data=st.data(), sets=few_overrides)
def test_run_a_few_steps(world, data, sets):
    controller = data.draw(
        st.sampled_from(["open-loop", "reflex", str(world.run), str(world.run / "policy.json")])
    )
    argv = ["run", "--controller", controller, f"--steps={data.draw(few_steps)}"]
    argv += [*_set(sets), *FAST]
    if data.draw(st.booleans()):
        argv += ["--scenario", data.draw(_paths(world))]
    if data.draw(st.booleans()):
        argv += [f"--seed={data.draw(st.integers(-5, 2**64))}", "--json"]
    _check(argv, world)


@settings(max_examples=50, **SETTINGS)
@given(data=st.data(), sets=few_overrides)
def test_train_one_tiny_episode(world, data, sets):
    steps = data.draw(st.integers(2, 5))
    argv = ["train", *ADAPTIVE, "--episodes", "1", "--quiet", *_set(sets)]
    argv += ["--set", f"episode.steps={steps}", *FAST]  # after the drawn ones: they win
    out = data.draw(
        st.sampled_from([str(world.fresh()), str(world.root / "afile"), "/proc/x", str(world.run)])
    )
    argv += ["--out", out]
    if data.draw(st.booleans()):
        argv += [f"--threads={data.draw(st.integers(-2, 100))}"]
    if data.draw(st.booleans()):
        argv += [f"--seed={data.draw(st.integers(-3, 2**64))}"]
    if data.draw(st.booleans()):
        argv += ["--seeds", data.draw(st.sampled_from(["0-1", "1,1", "5-2", "x", "0-99999", ""]))]
    _check(argv, world)


@settings(max_examples=60, **SETTINGS)
@given(data=st.data(), sets=overrides)
def test_refused_commands_leave_the_run_folder_alone(world, data, sets):
    run = str(world.run)
    argv = data.draw(
        st.sampled_from(
            [
                ["train", "--resume", run, "--set", "x=1"],
                ["train", "--resume", run, "--seed", "3"],
                ["train", "--resume", run, "--episodes", "0"],
                ["train", "--resume", run, "--episodes", "-1"],
                ["train", "--resume", run, "--threads", "0"],
                ["train", *ADAPTIVE, "--out", run, "--episodes", "1", "--quiet"],
                ["evaluate", run, "--episodes", "0"],
                ["evaluate", run, "--jitter", "nan"],
                ["evaluate", run, "--steps", "0"],
                ["plot", run, "--module", "0"],
                ["plot", run, "--module", "99"],
                ["plot", run, "--steps", "-1"],
                ["plot", run, "--scenario", "moon"],
                ["render", run, "--fps", "nan"],
                ["render", run, "--frames", "0"],
            ]
        )
    )
    code = _check([*argv, *_set(sets)], world)
    assert code == 2, argv


@settings(max_examples=40, **SETTINGS)
@given(data=st.data(), sets=few_overrides)
def test_evaluate_with_anything(world, data, sets):
    argv = [
        "evaluate",
        data.draw(st.sampled_from([str(world.run), str(world.run / "policy.json")])),
    ]
    episodes = st.one_of(st.integers(1, 2), st.integers(max_value=0), st.integers(min_value=1001))
    argv += [f"--episodes={data.draw(episodes)}", f"--steps={data.draw(few_steps)}"]
    jitter = data.draw(st.one_of(st.floats(0, 1), st.floats(allow_nan=True)))
    argv += [f"--jitter={_toml_float(jitter)}", *_set(sets), *FAST]
    _check(argv, world)


def _not_a(kind: type) -> st.SearchStrategy[str]:
    def refused(text: str) -> bool:
        try:
            kind(text)
        except ValueError:
            return True
        return False

    return st.text(max_size=8).filter(refused)


#: (command, its numeric options and their types); argparse refuses what is not a number.
NUMERIC = [
    ("run", {"--steps": int, "--seed": int}),
    ("train", {"--episodes": int, "--seed": int, "--threads": int}),
    ("evaluate", {"--episodes": int, "--steps": int, "--jitter": float, "--seed": int}),
    ("plot", {"--steps": int, "--module": int}),
    ("render", {"--frames": int, "--fps": float, "--speedup": float, "--width": int}),
    ("sweep", {"--threads": int}),
]


@settings(max_examples=40, **SETTINGS)
@given(data=st.data(), which=st.sampled_from(NUMERIC))
def test_options_that_are_no_numbers_are_one_line(world, data, which):
    command, options = which
    option = data.draw(st.sampled_from(sorted(options)))
    argv = [command, f"{option}={data.draw(_not_a(options[option]))}"]
    if command in ("evaluate", "plot", "render"):
        argv.insert(1, str(world.run))
    if command == "sweep":
        argv.insert(1, str(world.root / "partial.toml"))
    assert _check(argv, world) == 2


def test_a_refusal_after_a_rounded_budget_is_one_line():
    # found by test_config_show_with_anything (--hypothesis-seed=1): the rounding note of
    # learner.population=6 came before the refusal of scenario.name=1
    argv = ["config", "--show", "--set", "scenario.name=1", "--set", "learner.population=6"]
    code, err = _call(argv)
    assert code == 2
    assert err.strip().splitlines() == [
        "proleg config: error: --set scenario.name=1: scenario.name must be a string, got 1"
    ]
