"""``proleg view --web``: MuJoCo Studio's web viewer, loopback by default, seen in Chromium.

Each test starts ``proleg view open-loop --web`` in a subprocess on a free port and ends it
(Ctrl-C, then a kill if it lingers): no server outlives its test.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mujoco.studio", reason="MuJoCo Studio (mujoco >= 4.2) is not installed")

from browser import Browser, chromium_path  # noqa: E402  (after the skip)

START_S = 90  # the server's start: imports, the model, Studio's first frame


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _start(port: int, *extra: str) -> tuple[subprocess.Popen, str]:
    """``proleg view open-loop --web --port PORT`` and the line that names its URL."""
    process = subprocess.Popen(
        [sys.executable, "-m", "proleg", "view", "open-loop", "--web", "--port", str(port), *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    assert process.stdout is not None
    deadline = time.monotonic() + START_S
    while time.monotonic() < deadline:
        line = process.stdout.readline()
        if not line:
            break
        if "http://" in line:
            return process, line.strip()
    _stop(process)
    raise AssertionError(
        f"no URL from proleg view: {process.stderr.read() if process.stderr else ''}"
    )


def _stop(process: subprocess.Popen) -> int:
    """Ctrl-C, then a kill after 20 s; the exit status."""
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
        try:
            process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
    return process.returncode


@pytest.fixture(scope="module")
def server() -> Iterator[tuple[subprocess.Popen, int, str]]:
    """One web viewer for the module: the process, its port and its URL line."""
    port = _free_port()
    process, line = _start(port)
    try:
        yield process, port, line
    finally:
        _stop(process)


def _listeners(port: int) -> set[str]:
    """The local addresses (hex, as /proc/net/tcp{,6} write them) listening on ``port``."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for row in Path(table).read_text().splitlines()[1:]:
            fields = row.split()
            address, hex_port = fields[1].split(":")
            if int(hex_port, 16) == port and fields[3] == "0A":  # 0A: LISTEN
                found.add(address)
    return found


@pytest.mark.skipif(not Path("/proc/net/tcp").is_file(), reason="no /proc/net/tcp (not Linux)")
def test_serves_loopback_only_by_default(server: tuple[subprocess.Popen, int, str]) -> None:
    _, port, line = server
    assert (
        line == f"proleg view open-loop: open http://localhost:{port}/ (this machine only; "
        "Ctrl-C to quit)"
    )
    assert _listeners(port) == {"0100007F"}  # 127.0.0.1, and no other interface


def test_port_in_use_is_one_line_and_status_2() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        done = subprocess.run(
            [sys.executable, "-m", "proleg", "view", "open-loop", "--web", "--port", str(port)],
            capture_output=True,
            text=True,
            timeout=120,
        )
    assert done.returncode == 2
    assert done.stderr == (
        f"proleg view: error: port {port} is in use on 127.0.0.1; choose another with --port\n"
    )


def test_ctrl_c_ends_it_with_one_line_and_130() -> None:
    process, _ = _start(_free_port(), "--steps", "20")
    status = _stop(process)
    assert process.stderr is not None
    errors = [line for line in process.stderr.read().splitlines() if line.startswith("proleg")]
    assert status == 130
    assert errors == ["proleg view: interrupted"]


def _robot(image: np.ndarray) -> np.ndarray:
    """Where the robot's orange segments are (Studio's own interface has no orange)."""
    r, g, b = (image[..., i].astype(int) for i in range(3))
    return (r > 150) & (r - b > 90) & (g > 60) & (g < r - 30)


@pytest.mark.skipif(chromium_path() is None, reason="chromium is not installed")
def test_chromium_draws_the_robot_and_a_step_moves_it(
    server: tuple[subprocess.Popen, int, str], tmp_path: Path
) -> None:
    from PIL import Image

    _, port, _ = server
    with Browser(chromium_path()) as browser:
        browser.open(f"http://localhost:{port}/")
        deadline = time.monotonic() + 60
        first = browser.screenshot()
        while _robot(first).mean() < 0.005 and time.monotonic() < deadline:
            time.sleep(1)
            first = browser.screenshot()
        Image.fromarray(first).save(tmp_path / "first.png")
        assert first.std() > 20, f"a uniform page (see {tmp_path / 'first.png'})"
        assert _robot(first).mean() >= 0.005, f"no robot drawn (see {tmp_path / 'first.png'})"
        # the robot moves within a few seconds; on a loaded 2-core machine (software WebGL
        # beside the rest of the suite) a frame can take longer, so look again until 30 s
        deadline = time.monotonic() + 30
        while True:
            time.sleep(2)
            later = browser.screenshot()
            moved = (_robot(first) ^ _robot(later)).sum()
            if moved > 200 or time.monotonic() > deadline:
                break
        Image.fromarray(later).save(tmp_path / "later.png")
    assert moved > 200, f"the robot did not move in 30 s ({moved} pixels changed)"


@pytest.mark.skipif(not Path("/proc/net/tcp").is_file(), reason="no /proc/net/tcp (not Linux)")
def test_host_serves_every_interface_and_says_so_in_one_line() -> None:
    port = _free_port()
    process, line = _start(port, "--host", "viewer.example", "--steps", "5")
    try:
        listening = _listeners(port)
    finally:
        _stop(process)
    assert line == (
        "proleg view open-loop: serving every interface (::), no authentication: "
        f"open http://viewer.example:{port}/ (Ctrl-C to quit)"
    )
    assert listening & {"00000000", "00000000000000000000000000000000"}  # 0.0.0.0 or ::


def test_the_web_viewer_steps_the_same_physics_as_the_runner(monkeypatch) -> None:
    """Studio's step events step proleg's kernel: the state the browser gets is the runner's."""
    import mujoco

    from proleg.config import load_config
    from proleg.shell import web_view
    from proleg.shell.cli import main
    from proleg.world.episode import EpisodeRunner, make_feedback

    fast = ["episode.steps=60", "reward.flat_steps=40"]
    shown = {}

    def serve(**kw: object) -> int:  # Studio's loop, without a server: eight step events
        stepper = web_view._kernel_plugin(
            kw["kernel"], kw["model"], kw["source"], kw["period_s"], kw["total"]
        )
        data = mujoco.MjData(kw["model"])
        for _ in range(8):
            stepper.single = True
            stepper._on_step(type("StepEvent", (), {"data": data})())
        shown["data"], shown["steps"] = data, stepper.steps
        return 0

    monkeypatch.setattr(web_view, "check_port", lambda host, port: None)
    monkeypatch.setattr(web_view, "serve", serve)
    overrides = [arg for override in fast for arg in ("--set", override)]
    assert main(["view", "reflex", "--web", "--steps", "5", *overrides]) == 0
    assert shown["steps"] == 5  # the episode's end holds until a reset
    config = load_config(overrides=fast)
    runner = EpisodeRunner(config, 1)
    feedback, _ = make_feedback("reflex", config.robot.n_joints, 1)
    runner.run(runner.controller(feedback), steps=5)
    np.testing.assert_array_equal(shown["data"].qpos, runner.simulation.get_data(0).qpos)
    np.testing.assert_array_equal(shown["data"].qvel, runner.simulation.get_data(0).qvel)
