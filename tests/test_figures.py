"""Plots, videos and the plot/render/view commands, on tiny episodes and run folders."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from proleg.config import load_config
from proleg.learning.run_folder import METRIC_FIELDS
from proleg.shell import figure_commands, plots, video
from proleg.shell.cli import main
from proleg.world.episode import EpisodeRunner, make_feedback
from proleg.world.rendering import RenderingUnavailable

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
FAST = ["episode.steps=60", "reward.flat_steps=40"]


def _is_png(path: Path) -> bool:
    return path.is_file() and path.stat().st_size > 1000 and path.read_bytes()[:8] == PNG_SIGNATURE


@pytest.fixture(scope="module")
def config():
    return load_config(overrides=FAST)


@pytest.fixture(scope="module")
def recordings(config):
    runner = EpisodeRunner(config, 1)
    out = {}
    for name in ("reflex", "open-loop"):
        feedback, trained_with = make_feedback(name, config.robot.n_joints, 1)
        out[name] = runner.run(runner.controller(feedback, trained_with), record=True)[1]
    return out


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory, config):
    from proleg.learning.trainer import Trainer

    path = tmp_path_factory.mktemp("runs") / "climb__0"
    tiny = load_config(overrides=[*FAST, "training.episodes=2"], learner="adaptive")
    Trainer.create(tiny, [0], [path]).train()
    return path


def _fake_run(
    folder: Path, seed: int, n: int, crossing_from: int | None, std_decay: float | None = None
) -> Path:
    folder.mkdir(parents=True)
    (folder / "run.json").write_text(f'{{"seed": {seed}}}')
    rng = np.random.default_rng(seed)
    with open(folder / "metrics.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, METRIC_FIELDS)
        writer.writeheader()
        for episode in range(1, n + 1):
            crossed = crossing_from is not None and episode >= crossing_from
            reward = 0.2 + 0.5 * crossed + 0.05 * rng.standard_normal()
            writer.writerow(
                {
                    "episode": episode,
                    "reward": reward,
                    "speed_ratio": reward,
                    "touch_ratio": 0.6,
                    "distance_m": 1.0,
                    "crossed": str(crossed),
                    "steps_to_cross": 3000 if crossed else "",
                    "wall_s": 1.0,
                    "exploration_std": "" if std_decay is None else 0.5 * std_decay**episode,
                }
            )
    return folder


def _gl_or_skip() -> None:
    model = EpisodeRunner(load_config(overrides=FAST), 1).simulation.model
    try:
        video.make_renderer(model, 32, 32).close()
    except RenderingUnavailable as error:
        pytest.skip(f"no offscreen OpenGL here (try MUJOCO_GL=egl): {error}")


# -- plot functions -----------------------------------------------------------------------------
def test_moving_average_and_t_quantile():
    np.testing.assert_allclose(plots.moving_average(np.arange(5.0), 2), [0, 0.5, 1.5, 2.5, 3.5])
    assert plots.t_quantile_975(1) == pytest.approx(12.706)
    assert plots.t_quantile_975(30) == pytest.approx(2.042)
    assert plots.t_quantile_975(60) == pytest.approx(2.0003, abs=1e-3)
    assert plots.t_quantile_975(10_000) == pytest.approx(1.960, abs=1e-3)


def test_signal_plots_write_pngs(tmp_path, recordings, config):
    recording = recordings["reflex"]
    assert recording.com_m.shape[1] == 60
    written = [
        plots.plot_module_signals(recording, tmp_path / "m.png", module=4),
        plots.plot_sensor_filter(recording, tmp_path / "s.png", module=4, threshold_n=0.5),
        plots.plot_path(recording, config.terrain, tmp_path / "p.png"),
        plots.plot_path(
            recording, config.terrain, tmp_path / "c.png", compare=recordings["open-loop"]
        ),
    ]
    assert all(_is_png(path) for path in written)


def test_signal_plots_refuse_a_missing_joint(tmp_path, recordings):
    with pytest.raises(ValueError, match="joint 7 does not exist"):
        plots.plot_module_signals(recordings["reflex"], tmp_path / "m.png", module=7)


def test_learning_curves_one_and_several_runs(tmp_path):
    one = _fake_run(tmp_path / "a", 0, 60, crossing_from=30)
    two = _fake_run(tmp_path / "b", 1, 50, crossing_from=None)
    three = _fake_run(tmp_path / "c", 2, 55, crossing_from=45)
    assert _is_png(plots.plot_learning_curves([one], tmp_path / "one.png"))
    assert _is_png(plots.plot_learning_curves([one, two, three], tmp_path / "all.png"))
    with pytest.raises(ValueError, match="no metrics.csv"):
        plots.plot_learning_curves([tmp_path], tmp_path / "x.png")


def test_exploration_plot_only_when_sigma_adapts(tmp_path):
    fixed = _fake_run(tmp_path / "fixed", 0, 40, crossing_from=None)
    adapted = _fake_run(tmp_path / "adapted", 1, 40, crossing_from=20, std_decay=0.98)
    assert plots.plot_exploration_std([fixed], tmp_path / "none.png") is None
    assert not (tmp_path / "none.png").exists()
    assert _is_png(plots.plot_exploration_std([fixed, adapted], tmp_path / "std.png"))


# -- commands -----------------------------------------------------------------------------------
def test_plot_command_writes_the_figures(tmp_path, run_dir, capsys):
    out = tmp_path / "figures"
    assert main(["plot", str(run_dir), "-o", str(out), "--steps", "40"]) == 0
    printed = capsys.readouterr().out.split()
    # σ adapts with the default learner: its curve comes second (test_exploration_plot_only_...)
    names = ["learning_curve.png", "exploration_std.png", "module4.png", "sensor_filter.png"]
    names.append("path.png")
    assert printed == [str(out / name) for name in names]
    assert all(_is_png(out / name) for name in names)


def test_plot_and_render_refuse_a_folder_that_is_no_run(tmp_path, capsys):
    assert main(["plot", str(tmp_path)]) == 2
    error = capsys.readouterr().err.strip()
    assert "not a proleg run folder" in error and "\n" not in error
    assert main(["render", str(tmp_path), "-o", str(tmp_path / "x.mp4")]) == 2
    assert "not a proleg run folder" in capsys.readouterr().err


def test_render_refuses_a_bad_source_and_a_bad_suffix(tmp_path, capsys):
    assert main(["render", "closed-loop"]) == 2
    assert "not a run folder, a policy file" in capsys.readouterr().err
    assert main(["render", "open-loop", "--frames", "3", "-o", str(tmp_path / "s.mp4")]) == 2
    assert ".png" in capsys.readouterr().err


def test_render_writes_a_video_and_a_strip(tmp_path, run_dir, capsys):
    import imageio.v2 as imageio

    _gl_or_skip()
    mp4 = tmp_path / "climb.mp4"
    size = ["--width", "160", "--height", "120", "--set", "reward.flat_steps=40"]
    assert main(["render", str(run_dir), "-o", str(mp4), "--steps", "6", *size]) == 0
    assert mp4.stat().st_size > 0
    reader = imageio.get_reader(mp4)
    frames = [frame for frame in reader]
    reader.close()
    assert len(frames) == 7  # the initial pose and one per control step
    assert frames[-1].shape == (120, 160, 3)
    assert frames[-1].std() > 5  # an image of something, not a blank frame
    strip = tmp_path / "strip.png"
    args = ["render", "open-loop", "--frames", "3", "--steps", "10", "-o", str(strip), *size]
    assert main(args) == 0
    assert _is_png(strip)
    assert str(strip) in capsys.readouterr().out


def test_view_without_a_desktop_serves_the_web_viewer_on_loopback(monkeypatch):
    from proleg.shell import web_view

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("sys.platform", "linux")
    served = {}
    monkeypatch.setattr(web_view, "check_port", lambda host, port: None)  # 8000 may be taken
    monkeypatch.setattr(web_view, "serve", lambda **kw: served.update(kw) or 0)
    assert main(["view", "open-loop", "--steps", "3"]) == 0
    assert served["host"] is None and served["port"] == web_view.DEFAULT_PORT == 8000
    assert served["total"] == 3


class _FakeViewer:
    """Stands in for ``mujoco.viewer.launch_passive``'s handle: runs until ``syncs`` syncs."""

    def __init__(self, syncs: int) -> None:
        self.syncs, self.done = syncs, 0
        self.cam = type("Camera", (), {})()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return None

    def is_running(self) -> bool:
        return self.done < self.syncs

    def lock(self):
        import contextlib

        return contextlib.nullcontext()

    def sync(self) -> None:
        self.done += 1


def test_view_steps_the_same_physics_as_the_runner(monkeypatch, config):
    import mujoco.viewer

    seen = {}

    def launch_passive(model, data):
        seen["data"], seen["viewer"] = data, _FakeViewer(syncs=5)
        return seen["viewer"]

    monkeypatch.setenv("DISPLAY", ":99")
    monkeypatch.setattr(mujoco.viewer, "launch_passive", launch_passive)
    # no X server on :99: skip the GLFW start that would refuse it (tests/test_misuse.py)
    monkeypatch.setattr(figure_commands, "_start_glfw", lambda source: None)
    overrides = [arg for override in FAST for arg in ("--set", override)]
    assert main(["view", "reflex", "--steps", "5", *overrides]) == 0
    assert seen["viewer"].done == 5
    runner = EpisodeRunner(config, 1)
    feedback, _ = make_feedback("reflex", config.robot.n_joints, 1)
    runner.run(runner.controller(feedback), steps=5)
    # the state itself, bit for bit (the viewer shows it with its derived quantities computed)
    np.testing.assert_array_equal(seen["data"].qpos, runner.simulation.get_data(0).qpos)
    np.testing.assert_array_equal(seen["data"].qvel, runner.simulation.get_data(0).qvel)
