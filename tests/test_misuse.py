"""Misuse of the command line (issue 9): each bad input is one line and exit status 2.

Every refusal is checked the same way: ``main`` returns 2, standard error holds exactly one
line, ``proleg <command>: error: ...``, naming the thing that is wrong; no traceback.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import ADAPTIVE, folder_digest
from helpers import refused as _refused
from proleg.config import load_config
from proleg.learning.sweep import SweepError, load_sweep
from proleg.shell.cli import main

TINY = ["--set", "episode.steps=3", "--set", "reward.flat_steps=20"]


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
    argv = [
        "train",
        *ADAPTIVE,
        "--scenario",
        "flat",
        "--episodes",
        "2",
        "--out",
        str(path),
        "--quiet",
    ]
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


def test_train_out_that_cannot_be_a_run_folder(tmp_path, capsys, a_file):
    tiny = ["--episodes", "1", *TINY, "--quiet"]
    _refused(
        capsys,
        ["train", *ADAPTIVE, "--out", str(a_file), *tiny],
        "cannot create run folder",
        str(a_file),
    )
    _refused(
        capsys,
        ["train", *ADAPTIVE, "--out", str(a_file), "--seeds", "0-1", *tiny],
        "cannot create run folder",
        str(a_file),
    )
    _refused(capsys, ["train", *ADAPTIVE, "--out", str(a_file / "sub"), *tiny], str(a_file / "sub"))
    _refused(
        capsys,
        ["train", *ADAPTIVE, "--out", "/proc/x", *tiny],
        "cannot create run folder",
        "/proc/x",
    )
    assert a_file.read_text() == "not a folder\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


def test_outputs_in_missing_or_impossible_folders(tmp_path, capsys, a_file, run_dir):
    missing = tmp_path / "missing" / "m.xml"
    _refused(capsys, ["export-xml", "-o", str(missing)], str(missing), "no folder")
    _refused(capsys, ["export-xml", "-o", str(a_file / "m.xml")], str(a_file / "m.xml"))
    _refused(capsys, ["export-xml", "-o", str(tmp_path)], str(tmp_path), "folder")
    assert not missing.parent.exists()

    before = folder_digest(run_dir)
    _refused(capsys, ["plot", str(run_dir), "-o", str(a_file / "figs")], str(a_file / "figs"))
    assert folder_digest(run_dir) == before

    small = ["--steps", "2", "--width", "32", "--height", "32"]
    for out in (a_file / "x.mp4", Path("/proc/x.mp4")):
        _refused(capsys, ["render", "open-loop", "-o", str(out), *small], str(out))
    strip = ["render", "open-loop", "--frames", "2", *small]
    _refused(capsys, [*strip, "-o", str(a_file / "s.png")], str(a_file / "s.png"))
    _refused(capsys, [*strip, "-o", "/proc/s.png"], "/proc/s.png")
    assert a_file.read_text() == "not a folder\n"


# -- B: run --controller RUN --------------------------------------------------------------------
def test_run_accepts_a_run_folder(tmp_path, capsys, run_dir):
    # the run's own configuration (flat, 5 steps) unless --scenario is given
    assert main(["run", "--controller", str(run_dir)]) == 0
    out = capsys.readouterr().out
    assert "flat" in out and "climb" not in out
    assert main(["run", "--controller", str(run_dir), "--scenario", "climb", "--steps", "3"]) == 0
    assert "climb" in capsys.readouterr().out
    unfinished = tmp_path / "unfinished"
    unfinished.mkdir()
    (unfinished / "config.toml").write_text((run_dir / "config.toml").read_text())
    _refused(capsys, ["run", "--controller", str(unfinished)], str(unfinished), "no policy.json")


# -- C: silent surprises ------------------------------------------------------------------------
@pytest.mark.parametrize(("name", "hint"), [("tegotea", " (did you mean 'tegotae'?)"), ("pid", "")])
def test_a_mistyped_controller_is_an_unknown_name_not_a_missing_file(tmp_path, capsys, name, hint):
    line = _refused(capsys, ["run", "--controller", name, *TINY])
    names = "'open-loop', 'reflex', 'tegotae', 'touch-amplitude'"
    expected = f"unknown controller '{name}'{hint}; one of {names}, or a policy file"
    assert line == f"proleg run: error: {expected}"
    missing = tmp_path / "policy.json"  # a path is still read as a file, and named
    _refused(capsys, ["run", "--controller", str(missing), *TINY], str(missing))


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


@pytest.mark.parametrize("threads", ["0", "-3", "10000"])
def test_threads_out_of_range(tmp_path, capsys, threads):
    out = tmp_path / "run"
    argv = [
        "train",
        *ADAPTIVE,
        "--threads",
        threads,
        "--episodes",
        "1",
        *TINY,
        "--out",
        str(out),
        "--quiet",
    ]
    _refused(capsys, argv, "--threads", threads, "1..")
    assert not out.exists()
    sweep = tmp_path / "s.toml"
    sweep.write_text(
        '[set]\n"training.episodes" = 1\n"learner.kind" = "reinforce"\n"episode.steps" = 3\n'
    )
    argv = ["sweep", str(sweep), "--threads", threads, "--out", str(tmp_path / "sw"), "--quiet"]
    _refused(capsys, argv, "--threads", "1..")
    assert not (tmp_path / "sw").exists()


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


def test_render_says_when_a_strip_has_fewer_frames_than_asked(tmp_path, capsys):
    _gl_or_skip()
    out = tmp_path / "strip.png"
    argv = ["render", "open-loop", "--frames", "30", "--steps", "4", "-o", str(out)]
    assert main([*argv, "--width", "32", "--height", "32"]) == 0
    err = capsys.readouterr().err
    assert "only 5 frames: the episode has 4 steps" in err
    assert "5 frames in" in err
    argv = ["render", "open-loop", "--frames", "1000", "--steps", "4", "-o", str(out)]
    _refused(capsys, [*argv, "--width", "32", "--height", "32"], "--frames", "1000")


# -- D: messages that name the wrong thing ------------------------------------------------------
def test_train_episodes_and_seed_are_named_as_given(capsys, run_dir, tmp_path):
    out = str(tmp_path / "run")
    line = _refused(
        capsys, ["train", *ADAPTIVE, "--episodes", "0", "--out", out], "--episodes", ">= 1"
    )
    assert "--set" not in line
    line = _refused(capsys, ["train", *ADAPTIVE, "--seed", "-1", "--out", out], "--seed", ">= 0")
    assert "--set" not in line
    # (the default learner, ARS, rounds --episodes 5 up to its whole updates of 8 instead of
    # refusing it: tests/test_update_rounding_and_progress.py)
    before = folder_digest(run_dir)
    line = _refused(capsys, ["train", "--resume", str(run_dir), "--episodes", "0"], "--episodes")
    assert "--set" not in line
    assert folder_digest(run_dir) == before
    assert not Path(out).exists()


@pytest.mark.parametrize("option", ["--fps", "--speedup"])
@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_render_refuses_non_finite_rates(capsys, option, value):
    _refused(capsys, ["render", "open-loop", f"{option}={value}"], option, "finite")


def test_plot_of_a_policy_file_says_what_it_is(capsys, run_dir):
    policy = run_dir / "policy.json"
    line = _refused(capsys, ["plot", str(policy)], str(policy), "policy file", "proleg render")
    assert "no such run folder" not in line


def test_view_on_a_dead_display_is_one_line(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("WAYLAND_DISPLAY", "MUJOCO_GL")}
    env["DISPLAY"] = ":99"
    done = subprocess.run(
        [sys.executable, "-m", "proleg", "view", "open-loop", "--steps", "1"],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=120,
    )
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2, done.stderr
    assert len(lines) == 1 and lines[0].startswith("proleg view: error: "), done.stderr
    assert ":99" in lines[0] and "proleg render" in lines[0]


# -- E: figures of tiny runs, the sweep summary -------------------------------------------------
def _figures(monkeypatch) -> list:
    """Make ``plots`` hand over each figure instead of writing it."""
    from proleg.shell import plots

    drawn = []

    def keep(figure, out_png):
        figure.canvas.draw()
        drawn.append(figure)
        return Path(out_png)

    monkeypatch.setattr(plots, "_save", keep)
    return drawn


def test_fig6_of_a_short_run_has_whole_episodes_and_the_real_window(monkeypatch, run_dir):
    from proleg.shell import plots

    drawn = _figures(monkeypatch)
    plots.plot_learning_curves([run_dir], "one.png")
    plots.plot_learning_curves([run_dir, run_dir], "two.png")
    for figure in drawn:
        (axes,) = figure.axes
        low, high = axes.get_xlim()
        ticks = [t for t in axes.get_xticks() if low <= t <= high]
        assert ticks and all(float(t).is_integer() for t in ticks), ticks
        texts = [t.get_text() for t in axes.get_legend().get_texts()] + [axes.get_title()]
        assert any("moving average (2 episodes)" in t for t in texts), texts
        assert not any("20 episodes" in t for t in texts), texts


def test_fig8_legend_leaves_the_curves_alone(monkeypatch):
    from proleg.shell import plots
    from proleg.world.episode import EpisodeRunner, make_feedback

    config = load_config(overrides=["episode.steps=60", "reward.flat_steps=20"])
    runner = EpisodeRunner(config, 1)
    feedback, trained_with = make_feedback("reflex", config.robot.n_segments - 1, 1)
    recording = runner.run(runner.controller(feedback, trained_with), record=True)[1]
    drawn = _figures(monkeypatch)
    plots.plot_module_signals(recording, "module4.png")
    (figure,) = drawn
    legends = [ax.get_legend() for ax in figure.axes if ax.get_legend()] + figure.legends
    assert legends
    renderer = figure.canvas.get_renderer()
    for legend in legends:
        box = legend.get_window_extent(renderer)
        for axes in figure.axes:
            assert not box.overlaps(axes.get_window_extent(renderer)), "legend over the curves"


def test_summary_csv_writes_string_grid_values_plainly(tmp_path):
    import csv

    from proleg.learning.sweep.summary import CellSummary, write_summary

    values = {"learner.baseline": "zero", "policy.noise_hold_steps": 20, "policy.antithetic": True}
    write_summary(tmp_path, [CellSummary("baseline=zero", values, [])])
    text = (tmp_path / "summary.csv").read_text()
    assert '"' not in text, text
    (row,) = csv.DictReader(text.splitlines())
    assert row["learner.baseline"] == "zero"
    assert row["policy.noise_hold_steps"] == "20" and row["policy.antithetic"] == "true"


# -- found by tests/test_fuzz_cli.py, and the other unbounded sizes of a world ------------------
@pytest.mark.parametrize(
    "override",
    [
        "physics.timestep_s=1e-300",  # 5e298 physics steps per control step
        "robot.n_segments=1000000",
        "terrain.periods=1000000000",
        "terrain.piece_length_m=1e-9",
        "terrain.run_out_m=1e12",
    ],
)
def test_worlds_that_would_never_be_built_or_stepped_are_refused(capsys, override):
    _refused(capsys, ["config", "--show", "--set", override], override.split("=")[0])


def test_a_refused_plot_writes_nothing_into_the_run(capsys, run_dir):
    before = folder_digest(run_dir)
    _refused(capsys, ["plot", str(run_dir), "--module", "99"], "--module")
    _refused(capsys, ["plot", str(run_dir), "--set", "terrain.height_m=-1"], "terrain.height_m")
    assert folder_digest(run_dir) == before and not (run_dir / "figures").exists()


def test_evaluate_refuses_a_jitter_that_is_no_shift(capsys, run_dir):
    for jitter in ("1e308", "nan", "-0.1", "inf"):
        _refused(capsys, ["evaluate", str(run_dir), f"--jitter={jitter}"], "--jitter")


def test_names_with_control_characters_stay_on_one_line(capsys, tmp_path):
    _refused(capsys, ["config", "--show", "--config", "a\rb\nc"], "a\\rb\\nc")
    _refused(capsys, ["export-xml", "-o", str(tmp_path / "x\ny" / "m.xml")], "x\\ny")
    line = _refused(capsys, ["config", "--show", "--config", "a\x00b"], "NUL")
    assert "\x00" not in line


def test_argparse_refusals_are_one_line_too(capsys):
    for argv, needle in (
        (["run", "--steps", "x"], "argument --steps: invalid int value: 'x'"),
        (["train", *ADAPTIVE, "--seed"], "argument --seed: expected one argument"),
        (["render"], "the following arguments are required"),
    ):
        assert main(argv) == 2  # argparse's SystemExit becomes the return value
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"proleg {argv[0]}: error: "), lines
        assert needle in lines[0] and f"proleg {argv[0]} -h" in lines[0]


def test_set_controller_with_a_policy_says_it_is_not_applied(tmp_path, capsys):
    run = tmp_path / "run"
    tiny = ["--set", "episode.steps=20", "--set", "reward.flat_steps=40"]
    assert main(["train", *ADAPTIVE, "--quiet", "--episodes", "1", "--out", str(run), *tiny]) == 0
    capsys.readouterr()
    assert main(["run", "--controller", str(run), "--steps", "5", *tiny]) == 0
    assert "note" not in capsys.readouterr().err  # nothing to say without controller.*
    changed = [*tiny, "--set", "controller.tau_steps=3"]
    for argv in (
        ["run", "--controller", str(run), "--steps", "5", *changed],
        ["evaluate", str(run), "--steps", "5", *changed],
    ):
        assert main(argv) == 0
        err = capsys.readouterr().err.strip().splitlines()
        whom = (
            "the policy, open-loop or reflex: evaluate runs all three with the controller "
            "settings the policy was trained with"
            if argv[0] == "evaluate"
            else "the policy: it runs with the controller settings it was trained with"
        )
        assert err == [
            f"proleg {argv[0]}: note: controller.tau_steps not applied to {whom} "
            "(in its policy file)"
        ]
    assert main(["run", "--controller", "reflex", "--steps", "5", *changed]) == 0
    assert "note" not in capsys.readouterr().err  # reflex does use them


def test_plot_warns_when_the_runs_are_not_one_experiment(tmp_path, capsys):
    tiny = ["--episodes", "2", "--set", "reward.flat_steps=40"]
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    assert (
        main(["train", *ADAPTIVE, "--quiet", "--out", str(a), *tiny, "--set", "episode.steps=30"])
        == 0
    )
    assert (
        main(["train", *ADAPTIVE, "--quiet", "--out", str(b), *tiny, "--set", "episode.steps=40"])
        == 0
    )
    assert (
        main(
            [
                "train",
                *ADAPTIVE,
                "--quiet",
                "--out",
                str(c),
                "--seed",
                "1",
                *tiny,
                "--set",
                "episode.steps=30",
            ]
        )
        == 0
    )
    capsys.readouterr()
    assert main(["plot", str(a), str(c), "-o", str(tmp_path / "ok"), "--steps", "5"]) == 0
    assert "warning" not in capsys.readouterr().err  # two seeds of one experiment
    assert main(["plot", str(a), str(b), str(a), "-o", str(tmp_path / "f"), "--steps", "5"]) == 0
    err = capsys.readouterr().err
    assert "a run folder is given twice" in err
    assert f"{b} differs from {a} in episode.steps 40 (not 30)" in err


def test_a_mujoco_gl_that_cannot_load_is_one_line():
    import os
    import subprocess
    import sys

    env = {**os.environ, "MUJOCO_GL": "bogus"}
    out = subprocess.run(
        [sys.executable, "-m", "proleg", "config", "--show"],
        capture_output=True,
        text=True,
        env=env,
    )
    assert out.returncode == 2 and out.stdout == ""
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        "proleg: error: cannot load MuJoCo with MUJOCO_GL=bogus"
    ), lines


def test_train_out_into_a_folder_of_other_files_or_a_run_is_refused(tmp_path, capsys):
    notes = tmp_path / "notes"
    notes.mkdir()
    (notes / "notes.txt").write_text("mine")
    tiny = ["--episodes", "1", "--set", "episode.steps=5", "--set", "reward.flat_steps=20"]
    assert main(["train", *ADAPTIVE, "--quiet", "--out", str(notes), *tiny]) == 2
    assert "a folder with other files in it (notes.txt)" in capsys.readouterr().err
    assert sorted(p.name for p in notes.iterdir()) == ["notes.txt"]
    run = tmp_path / "run"
    assert main(["train", *ADAPTIVE, "--quiet", "--out", str(run), *tiny]) == 0
    before = sorted(p.name for p in run.iterdir())
    assert main(["train", *ADAPTIVE, "--quiet", "--seeds", "0-1", "--out", str(run), *tiny]) == 2
    assert "a run folder; the run folders of --seeds go into a parent" in capsys.readouterr().err
    assert sorted(p.name for p in run.iterdir()) == before
    empty = tmp_path / "empty"
    empty.mkdir()
    assert (
        main(["train", *ADAPTIVE, "--quiet", "--out", str(empty), *tiny]) == 0
    )  # an empty folder is fine


def test_a_sweep_that_cannot_start_leaves_no_folder(tmp_path, capsys):
    import socket

    sweep = tmp_path / "sweep.toml"
    sweep.write_text(
        '[sweep]\nseeds = [0]\n[set]\n"training.episodes" = 1\n"learner.kind" = "reinforce"\n'
    )
    with socket.socket() as free:
        free.bind(("127.0.0.1", 0))
        port = free.getsockname()[1]
    out = tmp_path / "out"
    argv = ["sweep", str(sweep), "--backend", "ray", "--address", f"127.0.0.1:{port}"]
    assert main([*argv, "--out", str(out), "--quiet"]) == 2
    assert "cannot reach a Ray cluster" in capsys.readouterr().err
    assert not out.exists()


def test_a_gait_that_does_not_move_on_flat_ground_is_refused(capsys):
    # amplitude 0: v0 ~1e-15 m/s of numerical drift, which eq. 10 would divide by
    argv = ["run", "--steps", "5", "--set", "controller.amplitude_deg=0"]
    _refused(capsys, [*argv, "--set", "reward.flat_steps=20"], "does not move forward", "v0 =")


def test_a_policy_file_of_the_wrong_input_count_is_named(tmp_path, capsys):
    import numpy as np

    from proleg.control import PolicyConfig
    from proleg.formats.policy_file import PolicyFile, save_policy

    path = save_policy(tmp_path / "p.json", PolicyFile(np.zeros((14, 6)), PolicyConfig()))
    argv = ["run", "--controller", str(path), "--steps", "3", "--set", "reward.flat_steps=20"]
    _refused(capsys, argv, "p.json: the policy has 14 inputs, the robot 7 modules")
