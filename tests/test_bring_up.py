"""``proleg jog`` and ``proleg pads`` (issue 28, item 4) against the simulated robot.

The simulated robot is ``proleg robot-sim``'s: the MuJoCo world behind ``RobotServer`` on a
pseudo-terminal, in a thread here (and once as ``proleg robot-sim`` itself, in a
subprocess). Both commands end in the safe posture; bad input is one line and exit 2.
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from proleg.config import load_config
from proleg.robot import wire_protocol as wire
from proleg.robot.bring_up import JOG_RESEND_S, jog_targets_rad
from proleg.robot.wire_server import RobotServer, open_pseudo_terminal
from proleg.shell.cli import main
from proleg.world.simulated_robot import SimulatedRobot

pytest.importorskip("serial", reason="pyserial is not installed: pip install 'proleg[robot]'")

N_PADS, N_JOINTS = 7, 6
PATIENT = ["--timeout-s", "2"]


@pytest.fixture(scope="module")
def config():
    return load_config(None, None, ["reward.flat_steps=20"])


@contextlib.contextmanager
def robot_on_a_pty(config, reply_hook=None):
    """(port, robot, server): robot-sim's server on a pseudo-terminal, in a thread."""
    robot = SimulatedRobot(config)
    server = RobotServer(robot, on_hello=robot.reset, clock=robot.world_clock)
    master, slave, name = open_pseudo_terminal()
    stop = threading.Event()

    def serve():
        try:
            server.serve(master, stop, reply_hook)
        finally:
            os.close(master)
            os.close(slave)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        yield name, robot, server
    finally:
        stop.set()
        thread.join(5)


def _one_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_jog_holds_one_joint_then_straightens_the_robot(config, capsys):
    with robot_on_a_pty(config) as (port, robot, server):
        status = main(["jog", port, "2", "30", "--hold-s", "0.35", *PATIENT])
    captured = capsys.readouterr()
    line = _one_line(captured.err)
    assert status == 0, line
    assert line == (
        "proleg jog: joint 2 held at 30° (4 T frames, one every 0.1 s); safe posture acknowledged"
    )
    assert "A positive angle bends the body concave up" in captured.out
    held = wire.quantised_targets_rad(np.array([0, math.radians(30), 0, 0, 0, 0]))
    np.testing.assert_array_equal(robot.targets_rad, np.vstack([[held] * 4, np.zeros(N_JOINTS)]))
    assert server.frames == {"H": 1, "T": 4, "S": 1}


def test_jog_resends_inside_the_firmware_watchdog():
    assert JOG_RESEND_S < 0.5 / 2  # two chances per watchdog period
    np.testing.assert_array_equal(jog_targets_rad(3, 3, -0.5), [0, 0, -0.5])
    for joint, angle in ((0, 0.1), (4, 0.1), (1, math.nan), (1, 1.58)):
        with pytest.raises(ValueError):
            jog_targets_rad(3, joint, angle)


def test_pads_prints_the_forces_against_theta_then_straightens(config, capsys):
    with robot_on_a_pty(config) as (port, robot, server):
        status = main(["pads", port, "--readings", "3", "--period-s", "0.05", *PATIENT])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    assert _one_line(captured.err) == "proleg pads: 3 readings; safe posture acknowledged"
    out = captured.out.splitlines()
    assert out[0].endswith("* = touch (eq. 2: more than Θ = 0.5 N), pad 1 under the head")
    received = wire.quantised_forces_n(robot.forces_n)
    assert len(out) == 2 + 3 and len(received) == 3
    for line, force in zip(out[2:], received, strict=True):
        cells = line.split()[1:]
        assert [float(c.rstrip("*")) for c in cells] == pytest.approx(force, abs=5e-4)
        assert [c.endswith("*") for c in cells] == list(force > 0.5)
    assert (received > 0.5).any()  # at rest the pads touch: 1.56 N each
    assert server.frames == {"H": 1, "Q": 3, "S": 1}
    np.testing.assert_array_equal(robot.targets_rad, np.zeros((1, N_JOINTS)))


def test_a_robot_that_stops_answering_still_gets_the_safe_posture_asked(config, capsys):
    def hook(count, reply):
        return reply if count < 3 else None  # H, T, T answered; silence from then on

    with robot_on_a_pty(config, hook) as (port, robot, server):
        status = main(["jog", port, "1", "-20", "--hold-s", "1", "--timeout-s", "0.2"])
    line = _one_line(capsys.readouterr().err)
    assert status == 1
    assert line.startswith("proleg jog: stopped after joint 1 held at -20° (2 T frames")
    assert "by a timeout fault" in line and "safe posture not acknowledged (timeout" in line
    assert server.frames["S"] == 3  # asked three times


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["jog", "/dev/null-port", "0", "10"], "JOINT 0: joints are numbered from 1"),
        (["jog", "/dev/null-port", "1", "91"], "DEGREES 91: must be within ±90"),
        (["jog", "/dev/null-port", "1", "nan"], "DEGREES nan: must be within ±90"),
        (["jog", "/dev/null-port", "1", "10", "--hold-s", "0"], "--hold-s must be in (0, 600]"),
        (["jog", "/dev/null-port", "1", "x"], "argument DEGREES: invalid float value: 'x'"),
        (["pads", "/dev/null-port", "--readings", "0"], "--readings must be"),
        (["pads", "/dev/null-port", "--period-s", "0"], "--period-s must be in [0.02, 10] s"),
        (["pads", "/dev/null-port", "--threshold-n", "-1"], "--threshold-n must be a force"),
        (["pads", "/dev/null-port", "--timeout-s", "0"], "--timeout-s must be in (0, 10] s"),
        (["pads", "/dev/no-such-port"], "cannot open /dev/no-such-port"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv, says, capsys):
    assert main(argv) == 2
    line = _one_line(capsys.readouterr().err)
    assert says in line, line


def test_a_joint_the_robot_does_not_have_is_refused_and_nothing_moves(config, capsys):
    with robot_on_a_pty(config) as (port, robot, server):
        status = main(["jog", port, "7", "10", *PATIENT])
    assert status == 2
    assert _one_line(capsys.readouterr().err).endswith(f"has joints 1..{N_JOINTS}")
    np.testing.assert_array_equal(robot.targets_rad, np.zeros((1, N_JOINTS)))  # S only


def test_jog_and_pads_against_proleg_robot_sim(tmp_path, capsys):
    link = tmp_path / "robot"
    sim = subprocess.Popen(
        [sys.executable, "-m", "proleg", "robot-sim", "--link", str(link)],
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 60
        while not link.is_symlink() and time.monotonic() < deadline and sim.poll() is None:
            time.sleep(0.05)
        assert main(["jog", str(link), "6", "-45", "--hold-s", "0.15", *PATIENT]) == 0
        assert main(["pads", str(link), "--readings", "2", "--period-s", "0.05", *PATIENT]) == 0
    finally:
        sim.send_signal(signal.SIGTERM)
        _, err = sim.communicate(timeout=30)
    assert sim.returncode == 143, err
    assert err.strip().splitlines()[1] == (
        "proleg robot-sim: terminated (SIGTERM); frames answered: H 2, Q 2, S 2, T 2"
    )
    lines = capsys.readouterr().err.splitlines()
    assert lines == [
        "proleg jog: joint 6 held at -45° (2 T frames, one every 0.1 s); safe posture acknowledged",
        "proleg pads: 2 readings; safe posture acknowledged",
    ]
