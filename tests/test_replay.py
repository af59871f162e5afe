"""Replays: ``proleg run --record FILE``, ``proleg view FILE.npz`` and ``view RUN --episode N``.

The recording is the runner's own episode frame by frame; episode N of a run is run again
from its seed, configuration and checkpoints and equals its row of metrics.csv bit for bit;
the Studio plugin that plays a recording shows its frames in order, and a scrub, a single
step and a reset land on the frames they name.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from helpers import refused
from proleg.formats.episode_recording import RecordingError, load_recording
from proleg.shell.cli import main

FAST = ["--set", "episode.steps=60", "--set", "reward.flat_steps=40"]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> tuple[Path, dict]:
    """``proleg run --controller reflex --steps 50 --record`` and its ``--json`` line."""
    folder = tmp_path_factory.mktemp("recording")
    path = folder / "reflex.npz"
    done = subprocess.run(
        [sys.executable, "-m", "proleg", "run", "--controller", "reflex", "--steps", "50",
         "--record", str(path), "--json", *FAST],
        capture_output=True, text=True, timeout=120, check=True,
    )  # fmt: skip
    return path, json.loads(done.stdout)


def test_run_record_holds_the_runners_episode_frame_by_frame(recorded) -> None:
    import mujoco

    from proleg.config import load_config
    from proleg.world.episode import EpisodeRunner, make_feedback

    path, printed = recorded
    recording = load_recording(path)
    assert recording.steps == 50
    assert recording.qpos.shape[0] == 51 and recording.time_s[0] == 0.0
    assert recording.result["reward"] == printed["reward"]  # the episode --json printed
    terms = recording.speed_term.sum() + recording.touch_term.sum()
    assert terms == pytest.approx(printed["reward"], rel=1e-12)
    assert recording.versions["mujoco"] == mujoco.__version__
    assert recording.module_state.shape == (50, 7) and recording.sensory_input.shape == (50, 6)
    config = load_config(overrides=["episode.steps=60", "reward.flat_steps=40"])
    runner = EpisodeRunner(config, 1)
    feedback, _ = make_feedback("reflex", config.robot.n_joints, 1)
    _, log = runner.run(runner.controller(feedback), steps=50, record=True)
    np.testing.assert_array_equal(recording.qpos[-1], runner.simulation.get_data(0).qpos)
    np.testing.assert_array_equal(recording.module_state, log.module_state[0])
    assert not np.array_equal(recording.qpos[0], recording.qpos[-1])  # the robot moved


def test_bad_recordings_are_one_line_and_status_2(capsys, tmp_path, recorded) -> None:
    junk = tmp_path / "junk.npz"
    junk.write_text("not a zip")
    refused(capsys, ["view", str(junk)], "not a .npz file")
    refused(capsys, ["view", str(tmp_path / "missing.npz")], "no such file")
    other = tmp_path / "other.npz"
    np.savez(other, a=np.zeros(3))
    refused(capsys, ["view", str(other)], "not a proleg episode recording")
    refused(capsys, ["view", str(recorded[0]), "--episode", "2"], "--episode N is for a run")
    refused(capsys, ["view", str(recorded[0]), "--steps", "5"], "--steps is for a live")
    refused(capsys, ["run", "--steps", "5", "--record", str(tmp_path / "x.txt")], ".npz")
    assert not (tmp_path / "x.txt").exists()
    with pytest.raises(RecordingError, match="newer"):
        bumped = tmp_path / "newer.npz"
        with np.load(recorded[0]) as npz:
            arrays = {k: npz[k] for k in npz.files}
        meta = json.loads(str(arrays.pop("meta")))
        meta["format_version"] = 99
        np.savez(bumped, meta=np.array(json.dumps(meta)), **arrays)
        load_recording(bumped)


@pytest.mark.parametrize("learner", ["ars", "reinforce"])
def test_an_episode_run_again_equals_its_metrics_row(tmp_path, learner) -> None:
    """From the newest checkpoint before it, the updates in between run again in memory."""
    from proleg.learning.episode_replay import ReplayError, resimulate_episode
    from proleg.learning.run_folder import read_metrics

    run = tmp_path / "run"
    episodes = "24" if learner == "ars" else "6"
    every = "8" if learner == "ars" else "2"
    argv = ["train", "--learner", learner, "--episodes", episodes, "--out", str(run), "--quiet",
            "--set", f"training.checkpoint_every={every}", *FAST]  # fmt: skip
    assert main(argv) == 0
    if learner == "ars":
        (run / "checkpoints" / "episode_000016.npz").unlink()  # episode 20: rerun 9-16 first
        picks = [3, 20]
    else:
        (run / "checkpoints" / "episode_000004.npz").unlink()
        picks = [1, 6]
    rows = {int(r["episode"]): r for r in read_metrics(run / "metrics.csv")}
    notes = []
    for episode in picks:
        result, recording = resimulate_episode(run, episode, note=notes.append)
        assert result.reward == float(rows[episode]["reward"])  # bit for bit
        assert result.distance_m == float(rows[episode]["distance_m"])
        assert recording.steps == 60
    assert any("again first" in note for note in notes)
    with pytest.raises(ReplayError, match="holds episodes 1-"):
        resimulate_episode(run, 999)


def test_view_episode_beyond_the_run_is_one_line(capsys, tmp_path) -> None:
    run = tmp_path / "run"
    argv = ["train", "--learner", "adaptive", "--episodes", "2", "--out", str(run), "--quiet"]
    assert main([*argv, *FAST]) == 0
    refused(capsys, ["view", str(run), "--episode", "3"], "holds episodes 1-2")
    refused(capsys, ["view", str(run), "--episode", "0"], "--episode must be >= 1")


class _Handle:
    """Studio's handle, as far as the replay plugin uses it."""

    def __init__(self, model) -> None:
        import mujoco

        self.data = mujoco.MjData(model)
        self.sent: list = []

    def send_to_viewer(self, message) -> None:
        self.sent.append(message)


def test_the_replay_plugin_plays_scrubs_steps_and_resets(recorded) -> None:
    import tomllib

    from mujoco.studio import messages, sim, sim_history

    from proleg.config import from_dict
    from proleg.shell import web_view

    recording = load_recording(recorded[0])
    config = from_dict(tomllib.loads(recording.config_toml))
    frames = web_view.replay_frames(recording)
    model = web_view.display_model(config, frames.shape[1])
    layout = web_view.userdata_layout(7, 6)
    stepper = web_view._replay_plugin(model, recording.qpos, recording.time_s, frames, 1e-6)
    handle = _Handle(model)
    stepper.handle = handle
    step = type("StepEvent", (), {"data": handle.data})()

    stepper._on_step(step)  # the first sync shows frame 0 and tells the timeline its size
    np.testing.assert_array_equal(handle.data.qpos, recording.qpos[0])
    history = handle.sent[-1]
    assert (history.size, history.index) == (51, -50)
    for _ in range(5):
        time.sleep(2e-6)
        stepper._on_step(step)
    assert stepper.frame == 5
    np.testing.assert_array_equal(handle.data.qpos, recording.qpos[5])
    np.testing.assert_array_equal(handle.data.userdata[layout["module_state"]],
                                  recording.module_state[4])  # fmt: skip
    np.testing.assert_array_equal(handle.data.userdata[layout["sensory_input"]],
                                  recording.sensory_input[4])  # fmt: skip

    stepper._on_scrub(sim_history.SimHistorySnapshot(index=-10))  # 10 frames before the end
    assert stepper.frame == 40 and stepper.paused
    np.testing.assert_array_equal(handle.data.qpos, recording.qpos[40])
    assert handle.data.time == recording.time_s[40]
    assert any(isinstance(m, messages.RequestPauseEvent) for m in handle.sent)
    stepper._on_step(step)
    assert stepper.frame == 40  # paused: it stays
    stepper._on_single_step(messages.SingleStepEvent())
    stepper._on_step(step)
    assert stepper.frame == 41
    np.testing.assert_array_equal(handle.data.qpos, recording.qpos[41])
    touch = handle.data.userdata[layout["touch_term"]][0]
    assert touch == pytest.approx(recording.touch_term[:41].sum(), rel=1e-12)
    stepper._on_pause(messages.RequestPauseEvent(pause_state=sim.PauseState.UNPAUSED))
    for _ in range(30):  # plays on to the last frame and holds there
        time.sleep(2e-6)
        stepper._on_step(step)
    assert stepper.frame == 50
    stepper._on_reset(messages.ResetEvent())
    assert stepper.frame == 0
    np.testing.assert_array_equal(handle.data.qpos, recording.qpos[0])


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_view_recording_serves_loopback_and_chromium_draws_the_robot(recorded, tmp_path) -> None:
    pytest.importorskip("mujoco.studio", reason="MuJoCo Studio (mujoco >= 4.2) is not installed")
    from browser import Browser, chromium_path
    from test_web_view import _listeners, _robot

    port = _free_port()
    process = subprocess.Popen(
        [sys.executable, "-m", "proleg", "view", str(recorded[0]), "--port", str(port)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )  # fmt: skip
    try:
        assert process.stdout is not None
        line = process.stdout.readline().strip()
        assert line == (
            f"proleg view reflex.npz: open http://localhost:{port}/ (this machine only; "
            "Ctrl-C to quit)"
        )
        if Path("/proc/net/tcp").is_file():
            assert _listeners(port) == {"0100007F"}
        if chromium_path() is None:
            pytest.skip("chromium is not installed")
        from PIL import Image

        with Browser(chromium_path()) as browser:
            browser.open(f"http://localhost:{port}/")
            deadline = time.monotonic() + 90
            shot = browser.screenshot()
            while _robot(shot).mean() < 0.005 and time.monotonic() < deadline:
                time.sleep(1)
                shot = browser.screenshot()
            Image.fromarray(shot).save(tmp_path / "replay.png")
        assert _robot(shot).mean() >= 0.005, f"no robot drawn (see {tmp_path / 'replay.png'})"
    finally:
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
    assert process.returncode == 130
