"""The robot interface (issue 14, item 3): the PL1 wire protocol, ``proleg drive``, faults.

End to end, ``proleg drive`` runs in-process against the simulated robot (the MuJoCo world,
``RobotServer``) on the other side of a pseudo-terminal pair, in real time for a few dozen
control steps (0.05 s each); the loop itself also runs on a simulated clock. Faults are
injected by the server's ``reply_hook``: a malformed reply, a bad checksum, a robot that
stops answering, a port that vanishes, an E frame, Ctrl-C.
"""

from __future__ import annotations

import contextlib
import csv
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from proleg.config import load_config
from proleg.control import Controller, PolicyConfig
from proleg.control.controller import ControllerConfig
from proleg.formats.policy_file import PolicyFile, load_policy, save_policy
from proleg.robot import wire_protocol as wire
from proleg.robot.drive_loop import DriveLog, deterministic_controller, drive
from proleg.robot.interface import Robot, RobotFault, SimulatedClock
from proleg.robot.serial_robot import SerialRobot
from proleg.robot.wire_server import RobotServer, open_pseudo_terminal
from proleg.shell.cli import main
from proleg.world.episode import EpisodeRunner, make_feedback
from proleg.world.simulated_robot import SimulatedRobot

SETTINGS = {"deadline": None, "database": None, "derandomize": True, "max_examples": 200}
N_PADS, N_JOINTS = 7, 6


# -- frames: encoding and decoding --------------------------------------------------------------
def test_crc_is_ccitt_false_and_a_frame_reads_as_documented():
    assert wire.crc16(b"123456789") == 0x29B1
    line = wire.encode_frame(wire.Frame(7, "T", (1, -2, 0)))
    body = b"PL1,7,T,1,-2,0"
    assert line == b"$" + body + b"*" + f"{wire.crc16(body):04X}".encode() + b"\n"
    assert wire.decode_frame(line) == wire.Frame(7, "T", (1, -2, 0))
    assert wire.decode_frame(line[:-1] + b"\r\n") == wire.Frame(7, "T", (1, -2, 0))


frames = st.one_of(
    st.builds(wire.Frame, st.integers(0, 65535), st.just("H")),
    st.builds(wire.Frame, st.integers(0, 65535), st.just("Q")),
    st.builds(wire.Frame, st.integers(0, 65535), st.just("S")),
    st.builds(
        wire.Frame,
        st.integers(0, 65535),
        st.just("F"),
        st.tuples(st.integers(0, wire.MAX_TIME_MS), *[st.integers(0, wire.MAX_FORCE_MN)] * 7),
    ),
    st.builds(
        wire.Frame,
        st.integers(0, 65535),
        st.just("T"),
        st.tuples(*[st.integers(-wire.MAX_TARGET_URAD, wire.MAX_TARGET_URAD)] * 6),
    ),
    st.builds(
        wire.Frame, st.integers(0, 65535), st.just("A"), st.tuples(st.integers(0, 2**32 - 1))
    ),
    st.builds(wire.Frame, st.integers(0, 65535), st.just("E"), st.tuples(st.integers(1, 5))),
    st.builds(
        wire.Frame, st.integers(0, 65535), st.just("I"), st.tuples(*[st.integers(1, 16)] * 2)
    ),
)


@settings(**SETTINGS)
@given(frames)
def test_every_frame_round_trips_and_fits(frame):
    line = wire.encode_frame(frame)
    assert len(line) <= wire.MAX_FRAME_BYTES and line.isascii() and line.count(b"\n") == 1
    assert wire.decode_frame(line) == frame


@settings(**SETTINGS)
@given(frames, st.data())
def test_every_changed_byte_and_every_odd_number_of_flipped_bits_is_detected(frame, data):
    line = bytearray(wire.encode_frame(frame))
    changed = bytearray(line)
    where = data.draw(st.integers(0, len(line) - 1))
    changed[where] = data.draw(st.integers(0, 255).filter(lambda b: b != line[where]))
    with pytest.raises(wire.FrameError):
        wire.decode_frame(bytes(changed))
    flipped = bytearray(line)
    bits = data.draw(st.sets(st.integers(0, 8 * len(line) - 1), min_size=1, max_size=7))
    bits = sorted(bits)[: len(bits) - (len(bits) % 2 == 0)]  # an odd number of them
    for bit in bits:
        flipped[bit // 8] ^= 1 << (bit % 8)
    with pytest.raises(wire.FrameError):
        wire.decode_frame(bytes(flipped))


SAMPLES = [
    wire.forces(65535, 4_000_000_000, np.array([0.0, 0.499, 0.501, 3.25, 65.535, 12.0, 0.0])),
    wire.targets(12, np.radians([40.0, -40.0, 0.0, 1e-4, -90.0 + 1e-6, 90.0 - 1e-6])),
    wire.query(0),
]


@pytest.mark.parametrize("line", SAMPLES, ids=["F", "T", "Q"])
def test_every_single_corruption_of_a_frame_is_detected(line):
    """Exhaustively: each byte replaced by each other value, neighbours swapped, a byte
    deleted or inserted anywhere, the line cut anywhere."""
    corrupted = set()
    for i in range(len(line)):
        for value in range(256):
            if value != line[i]:
                corrupted.add(line[:i] + bytes([value]) + line[i + 1 :])
        corrupted.add(line[:i] + line[i + 1 :])
        corrupted.add(line[:i])
        for value in b"0123456789,-*$\n\rAFPLT":
            corrupted.add(line[:i] + bytes([value]) + line[i:])
        if i + 1 < len(line) and line[i] != line[i + 1]:
            corrupted.add(line[:i] + line[i + 1 : i + 2] + line[i : i + 1] + line[i + 2 :])
    corrupted -= {line, line[:-1] + b"\r\n"}  # the same frame (a "\r" before "\n" is allowed)
    undetected = []
    for bad in corrupted:
        try:
            wire.decode_frame(bad)
        except wire.FrameError:
            continue
        undetected.append(bad)
    assert not undetected, undetected[:5]


def _with_crc(body: bytes) -> bytes:
    return b"$" + body + b"*" + f"{wire.crc16(body):04X}".encode() + b"\n"


@pytest.mark.parametrize(
    ("line", "error", "says"),
    [
        (_with_crc(b"PL2,1,Q"), wire.MalformedFrame, "protocol 'PL2'"),
        (_with_crc(b"PL1,1,Z"), wire.MalformedFrame, "unknown frame kind"),
        (_with_crc(b"PL1,65536,Q"), wire.MalformedFrame, "no seq"),
        (_with_crc(b"PL1,01,Q"), wire.MalformedFrame, "no seq"),
        (_with_crc(b"PL1,1,T,-0"), wire.MalformedFrame, "not an integer"),
        (_with_crc(b"PL1,1,T,+5"), wire.MalformedFrame, "not an integer"),
        (_with_crc(b"PL1,1,T,05"), wire.MalformedFrame, "not an integer"),
        (_with_crc(b"PL1,1,T,1.5"), wire.MalformedFrame, "not an integer"),
        (_with_crc(b"PL1,1,T,"), wire.MalformedFrame, "not an integer"),
        (b"$PL1,1,Q*29b1\n", wire.MalformedFrame, "4 upper-case hex"),
        (b"$PL1,1,Q*0000\n", wire.ChecksumMismatch, "CRC 0000"),
        (b"$PL1,1,Q*0000", wire.MalformedFrame, "no line end"),
        (b"PL1,1,Q*0000\n", wire.MalformedFrame, "not a frame"),
        ("$PL1,1,Q,é*0000\n".encode(), wire.MalformedFrame, "not ASCII"),
        (b"$" + b"1" * 300 + b"\n", wire.MalformedFrame, "more than 256"),
    ],
)
def test_malformed_lines_are_refused_with_the_reason(line, error, says):
    with pytest.raises(error, match=None) as caught:
        wire.decode_frame(line)
    assert says in str(caught.value) and "\n" not in str(caught.value)


def test_each_kind_checks_its_field_count_and_ranges():
    frame = wire.decode_frame(_with_crc(b"PL1,3,F,10,1,2,3,4,5,6"))
    with pytest.raises(wire.MalformedFrame, match="7 fields, expected 8"):
        wire.parse_forces(frame, 7)
    assert wire.parse_forces(frame, 6)[0] == 10
    with pytest.raises(wire.MalformedFrame, match="force_mn 65536 outside 0..65535"):
        wire.parse_forces(wire.Frame(3, "F", (0, 65536)), 1)
    with pytest.raises(wire.MalformedFrame, match="force_mn -1"):
        wire.parse_forces(wire.Frame(3, "F", (0, -1)), 1)
    with pytest.raises(wire.MalformedFrame, match="target_urad 1570797"):
        wire.parse_targets(wire.Frame(3, "T", (0, 1_570_797)), 2)
    with pytest.raises(wire.MalformedFrame, match="a count 17"):
        wire.parse_identity(wire.Frame(3, "I", (17, 7)))
    with pytest.raises(wire.MalformedFrame, match="time_ms 4294967296"):
        wire.parse_done(wire.Frame(3, "A", (2**32,)))
    assert wire.parse_error(wire.Frame(3, "E", (1,))) == "checksum error"


def test_values_are_quantised_to_the_documented_units_and_limits():
    force = np.array([0.0004, 0.0006, 1.2345, 70.0, 0.5, 0.0, 2.0])
    _, decoded = wire.parse_forces(wire.decode_frame(wire.forces(0, 5, force)), 7)
    np.testing.assert_array_equal(decoded[0], [0.0, 0.001, 1.234, 65.535, 0.5, 0.0, 2.0])
    np.testing.assert_array_equal(decoded[0], wire.quantised_forces_n(force))
    target = np.array([0.1234564, -0.1234566, np.pi / 2 - 1e-7, 0, 1e-7, -1.5])
    decoded = wire.parse_targets(wire.decode_frame(wire.targets(0, target)), 6)
    np.testing.assert_array_equal(decoded[0], wire.quantised_targets_rad(target))
    assert np.abs(decoded[0] - target).max() <= 0.5e-6
    for bad in (np.array([np.pi / 2 + 1e-5]), np.array([np.nan]), np.zeros(17)):
        with pytest.raises(ValueError):
            wire.targets(0, bad)
    with pytest.raises(ValueError, match="NaN"):
        wire.forces(0, 0, np.array([np.nan]))


# -- the robot's side ---------------------------------------------------------------------------
class _ScriptedRobot:
    """A stand-in robot that records what it is told."""

    n_joints, n_pads = 2, 3

    def __init__(self):
        self.clock = SimulatedClock(1.5)
        self.targets = []

    def read_forces_n(self):
        return np.array([[0.25, 0.0, 1.0]])

    def write_targets_rad(self, target_rad):
        self.targets.append(np.asarray(target_rad).reshape(-1).tolist())

    def command_safe_posture(self):
        self.targets.append([0.0, 0.0])

    def close(self):
        pass


def test_the_server_answers_each_kind_and_refuses_what_it_cannot_use():
    robot = _ScriptedRobot()
    assert isinstance(robot, Robot)
    server = RobotServer(robot)
    assert wire.decode_frame(server.answer(wire.hello(0))) == wire.Frame(0, "I", (2, 3))
    assert wire.decode_frame(server.answer(wire.query(1))) == wire.Frame(
        1, "F", (1500, 250, 0, 1000)
    )
    assert wire.decode_frame(server.answer(wire.targets(2, np.array([0.5, -0.25])))) == wire.Frame(
        2, "A", (1500,)
    )
    assert wire.decode_frame(server.answer(wire.safe_posture(3))) == wire.Frame(3, "A", (1500,))
    assert robot.targets == [[0.5, -0.25], [0.0, 0.0]]
    refusals = {
        b"$PL1,4,Q*0000\n": 1,
        b"hello\n": 2,
        _with_crc(b"PL1,5,Z"): 3,
        wire.encode_frame(wire.Frame(6, "F", (1, 2, 3, 4))): 3,
        wire.targets(7, np.zeros(3)): 4,
        wire.encode_frame(wire.Frame(8, "Q", (1,))): 4,
    }
    for line, code in refusals.items():
        reply = wire.decode_frame(server.answer(line))
        assert reply.kind == "E" and reply.fields == (code,), line
    assert robot.targets == [[0.5, -0.25], [0.0, 0.0]]  # nothing moved
    assert server.frames == {"H": 1, "Q": 1, "T": 1, "S": 1, "E": 6}


# -- the simulated robot and the loop ------------------------------------------------------------
@pytest.fixture(scope="module")
def config():
    return load_config(None, None, ["reward.flat_steps=20"])


@pytest.fixture(scope="module")
def policy(tmp_path_factory):
    """A policy with weights large enough that λ moves the offsets."""
    rng = np.random.default_rng(14)
    path = tmp_path_factory.mktemp("policy") / "policy.json"
    save_policy(path, PolicyFile(rng.normal(0.0, 2.0, (N_PADS, N_JOINTS)), PolicyConfig()))
    return path


def test_the_simulated_robot_drives_bit_for_bit_as_an_episode(config, policy, tmp_path):
    """The loop on a simulated clock through the Robot protocol = EpisodeRunner's episode."""
    steps = 60
    robot = SimulatedRobot(config)
    log = DriveLog(tmp_path / "log.csv", N_PADS, N_JOINTS)
    outcome = drive(robot, deterministic_controller(load_policy(policy)), 0.05, steps, log)
    log.close()
    assert outcome.steps == steps and outcome.safe_posture == "acknowledged"
    assert outcome.timing.late_s == [0.0] * steps and outcome.timing.missed == 0
    runner = EpisodeRunner(config)
    feedback, trained_with = make_feedback(str(policy), N_JOINTS, 1)
    _, recording = runner.run(runner.controller(feedback, trained_with), steps=steps, record=True)
    np.testing.assert_array_equal(robot.targets_rad[:steps], recording.target_rad[0])
    np.testing.assert_array_equal(robot.forces_n, recording.force_n[0])
    np.testing.assert_array_equal(robot.targets_rad[steps], np.zeros(N_JOINTS))
    assert np.ptp(recording.offset_rad) > 0.01  # the policy's λ did something


def test_any_other_failure_still_straightens_the_robot_before_it_is_raised(tmp_path):
    class FullDisk(DriveLog):
        def step(self, *args):
            raise OSError(28, "No space left on device")

    robot = _ScriptedRobot()
    log = FullDisk(tmp_path / "log.csv", 3, 2)
    with pytest.raises(OSError, match="No space"):
        drive(robot, deterministic_controller(PolicyFile(np.ones((3, 2)))), 0.05, 5, log)
    assert robot.targets[-1] == [0.0, 0.0] and len(robot.targets) == 2


def test_the_loop_paces_at_the_period_and_counts_missed_deadlines(tmp_path):
    class SlowRobot(_ScriptedRobot):
        def write_targets_rad(self, target_rad):
            super().write_targets_rad(target_rad)
            self.clock.time_s += 0.07 if len(self.targets) == 3 else 0.01

    robot = SlowRobot()
    log = DriveLog(tmp_path / "log.csv", 3, 2)
    policy_file = PolicyFile(np.ones((3, 2)), PolicyConfig())
    outcome = drive(robot, deterministic_controller(policy_file), 0.05, 6, log)
    log.close()
    assert outcome.timing.exchange_s == pytest.approx([0.01, 0.01, 0.07, 0.01, 0.01, 0.01])
    assert outcome.timing.missed == 1  # step 2 ran 20 ms into step 3's period
    assert outcome.timing.late_s == pytest.approx([0, 0, 0, 0.02, 0, 0])
    rows = list(csv.DictReader(open(tmp_path / "log.csv")))
    assert [r["missed"] for r in rows[:6]] == ["0", "0", "1", "0", "0", "0"]
    assert [r["time_s"] for r in rows[:4]] == ["0.000000", "0.050000", "0.100000", "0.170000"]


# -- proleg drive against the simulated robot on a pseudo-terminal -------------------------------
class _HangUp(Exception):
    """Raised by a reply hook: the server closes its end, as a pulled USB cable."""


@contextlib.contextmanager
def simulated_robot_on_a_pty(config, reply_hook=None):
    """(port, robot, server): the MuJoCo robot served on a pseudo-terminal in a thread."""
    robot = SimulatedRobot(config)
    server = RobotServer(robot, on_hello=robot.reset, clock=robot.world_clock)
    master, slave, name = open_pseudo_terminal()
    stop = threading.Event()

    def serve():
        try:
            server.serve(master, stop, reply_hook)
        except _HangUp:
            pass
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


def _log(path):
    with open(path) as file:
        return list(csv.DictReader(file))


def _one_line(capsys):
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_drive_end_to_end_sends_what_the_controller_computes_on_the_received_forces(
    config, policy, tmp_path, capsys
):
    steps = 30
    log = tmp_path / "drive.csv"
    with simulated_robot_on_a_pty(config) as (port, robot, server):
        started = time.monotonic()
        status = main(
            [
                "drive",
                str(policy),
                "--port",
                port,
                *PATIENT,
                "--steps",
                str(steps),
                "--log",
                str(log),
            ]
        )
        wall_s = time.monotonic() - started
    captured = capsys.readouterr()
    assert captured.err.count("\n") == 1 and "Traceback" not in captured.err, captured.err
    line = captured.err.strip()
    assert status == 0, line
    assert "missed deadlines: " in captured.out and "late start" in captured.out
    assert (
        line
        == f"proleg drive: {steps} steps done; safe posture acknowledged; faults: none; log {log}"
    )
    assert server.frames == {"H": 1, "Q": steps, "T": steps, "S": 1}
    # what proleg.control computes on the forces the drive received (whole mN) ...
    received = wire.quantised_forces_n(robot.forces_n)
    feedback, trained_with = make_feedback(str(policy), N_JOINTS, 1)  # as proleg run does
    controller = Controller(trained_with, N_JOINTS, N_PADS, feedback)
    computed = np.concatenate([controller.step(f[None]) for f in received])
    # ... is what the robot received, to the µrad of the line, then the safe posture
    np.testing.assert_array_equal(robot.targets_rad[:steps], wire.quantised_targets_rad(computed))
    np.testing.assert_array_equal(robot.targets_rad[steps:], np.zeros((1, N_JOINTS)))
    rows = _log(log)
    assert len(rows) == steps + 1 and rows[-1]["event"] == "safe posture: acknowledged"
    logged_force = np.array(
        [[float(r[f"force_n_{i + 1}"]) for i in range(N_PADS)] for r in rows[:-1]]
    )
    logged_target = np.array(
        [[float(r[f"target_rad_{j + 1}"]) for j in range(N_JOINTS)] for r in rows[:-1]]
    )
    np.testing.assert_array_equal(logged_force, received)
    np.testing.assert_array_equal(logged_target, computed)
    # paced in real time: step t started its lateness after t periods of the grid, never early
    late_s = np.array([float(r["late_ms"]) / 1000 for r in rows[:-1]])
    start_s = np.array([float(r["time_s"]) for r in rows[:-1]])
    assert (late_s >= 0).all()
    np.testing.assert_allclose(start_s - late_s, np.arange(steps) * 0.05, atol=2e-6)
    assert wall_s >= (steps - 1) * 0.05


def _corrupt_crc(reply):
    return reply[:-3] + (b"0" if reply[-3:-2] != b"0" else b"1") + reply[-2:]


def _garbage(reply):
    return b"$PL1,garbage\n"


FAULTS = {
    # name: (hook on the replies from FAULT_AT on, expected kind, safe posture, exit status)
    "malformed": (lambda reply: _garbage(reply), "malformed 1", "acknowledged", 1),
    "checksum": (lambda reply: _corrupt_crc(reply), "checksum 1", "acknowledged", 1),
    "robot_error": (lambda reply: wire.error(0, 5), "robot_error 1", "acknowledged", 1),
}
#: A timeout long enough that no reply is late on a loaded machine (faults are injected).
PATIENT = ["--timeout-s", "2"]
FAULT_AT = 11  # the reply to step 5's Q (H is line 0, step t's Q and T are 1 + 2t, 2 + 2t)


@pytest.mark.parametrize("fault", FAULTS)
def test_a_bad_reply_stops_the_drive_in_the_safe_posture_with_one_line(
    fault, config, policy, tmp_path, capsys
):
    corrupt, counted, safe, expected_status = FAULTS[fault]

    def hook(count, reply):
        return corrupt(reply) if count == FAULT_AT else reply

    log = tmp_path / "drive.csv"
    with simulated_robot_on_a_pty(config, hook) as (port, robot, _):
        status = main(
            ["drive", str(policy), "--port", port, *PATIENT, "--steps", "40", "--log", str(log)]
        )
    line = _one_line(capsys)
    assert status == expected_status, line
    assert line.startswith(f"proleg drive: stopped after 5 steps by a {fault} fault (")
    assert " Q frame 11" in line
    assert line.endswith(f"; safe posture {safe}; faults: {counted}; log {log}")
    np.testing.assert_array_equal(robot.targets_rad[-1], np.zeros(N_JOINTS))
    assert len(robot.targets_rad) == 5 + 1  # five steps, then the safe posture
    rows = _log(log)
    assert [r["step"] for r in rows] == ["0", "1", "2", "3", "4", "5", "5"]
    assert rows[-2]["event"].startswith(f"fault: {fault}: ") and "Q frame 11" in rows[-2]["event"]
    assert rows[-1]["event"] == "safe posture: acknowledged"


def test_a_robot_that_stops_answering_is_a_timeout_and_gets_the_safe_posture(
    config, policy, tmp_path, capsys
):
    def hook(count, reply):
        return None if count >= FAULT_AT else reply

    log = tmp_path / "drive.csv"
    with simulated_robot_on_a_pty(config, hook) as (port, robot, _):
        status = main(
            ["drive", str(policy), "--port", port, "--timeout-s", "0.3", "--log", str(log)]
        )
    line = _one_line(capsys)
    assert status == 1
    assert line.startswith(
        "proleg drive: stopped after 5 steps by a timeout fault "
        "(no reply to Q frame 11 within 0.3 s)"
    )
    assert (
        "; safe posture not acknowledged (timeout: no reply to S frame 14 within 0.3 s); " in line
    )
    assert line.endswith(f"faults: timeout 4; log {log}")  # the stop, then 3 unanswered S
    # the robot heard the safe posture (its replies were lost): it stands straight
    np.testing.assert_array_equal(robot.targets_rad[-1], np.zeros(N_JOINTS))
    assert _log(log)[-1]["event"].startswith("safe posture: not acknowledged (timeout")


def test_a_port_that_vanishes_is_reported_in_one_line_and_the_log_is_kept(
    config, policy, tmp_path, capsys
):
    def hook(count, reply):
        if count == FAULT_AT:
            raise _HangUp
        return reply

    log = tmp_path / "drive.csv"
    with simulated_robot_on_a_pty(config, hook) as (port, robot, _):
        status = main(["drive", str(policy), "--port", port, *PATIENT, "--log", str(log)])
    line = _one_line(capsys)
    assert status == 1
    assert line.startswith("proleg drive: stopped after 5 steps by a port_lost fault")
    assert line.endswith(
        f"; safe posture not sent (the port is gone); faults: port_lost 1; log {log}"
    )
    rows = _log(log)
    assert len(rows) == 5 + 2 and rows[-2]["event"].startswith("fault: port_lost")
    # nothing was sent: the safe posture's row claims no targets (issue 28, item 6)
    assert rows[-1]["event"] == "safe posture: not sent (the port is gone)"
    assert [rows[-1][f"target_rad_{j + 1}"] for j in range(N_JOINTS)] == [""] * N_JOINTS


def test_a_step_whose_t_frame_failed_keeps_its_row(config, policy, tmp_path, capsys):
    """The T frame went out (the robot moved): its targets are in the log (issue 28, item 6)."""

    def hook(count, reply):
        return _corrupt_crc(reply) if count == FAULT_AT + 1 else reply  # step 5's A

    log = tmp_path / "drive.csv"
    with simulated_robot_on_a_pty(config, hook) as (port, robot, _):
        status = main(
            ["drive", str(policy), "--port", port, *PATIENT, "--steps", "40", "--log", str(log)]
        )
    line = _one_line(capsys)
    assert status == 1 and "by a checksum fault (reply to T frame 12:" in line, line
    rows = _log(log)
    assert [r["step"] for r in rows] == ["0", "1", "2", "3", "4", "5", "5", "5"]
    assert rows[5]["event"] == "targets sent, not acknowledged" and rows[5]["robot_time_ms"] == ""
    logged = np.array([float(rows[5][f"target_rad_{j + 1}"]) for j in range(N_JOINTS)])
    np.testing.assert_array_equal(wire.quantised_targets_rad(logged), robot.targets_rad[5])
    assert rows[6]["event"].startswith("fault: checksum: ")
    assert rows[7]["event"] == "safe posture: acknowledged"
    assert [rows[7][f"target_rad_{j + 1}"] for j in range(N_JOINTS)] == ["0.0"] * N_JOINTS


def test_ctrl_c_commands_the_safe_posture_and_exits_130(config, policy, tmp_path, capsys):
    def hook(count, reply):
        if count == FAULT_AT:
            signal.raise_signal(signal.SIGINT)  # (delivered to the main thread: the drive)
        return reply

    log = tmp_path / "drive.csv"
    with simulated_robot_on_a_pty(config, hook) as (port, robot, _):
        status = main(["drive", str(policy), "--port", port, *PATIENT, "--log", str(log)])
    line = _one_line(capsys)
    assert status == 130
    assert line.startswith("proleg drive: interrupted after ")
    assert line.endswith(f" steps; safe posture acknowledged; faults: none; log {log}")
    np.testing.assert_array_equal(robot.targets_rad[-1], np.zeros(N_JOINTS))
    assert _log(log)[-1]["event"] == "safe posture: acknowledged"


def test_the_loop_runs_on_a_fast_clock_over_the_line(config, policy, tmp_path):
    """A few dozen steps over the pseudo-terminal without waiting for real time."""
    with simulated_robot_on_a_pty(config) as (port, robot, _):
        serial_robot = SerialRobot(port, clock=SimulatedClock())
        try:
            assert serial_robot.hello() == (N_JOINTS, N_PADS)
            log = DriveLog(tmp_path / "log.csv", N_PADS, N_JOINTS)
            outcome = drive(
                serial_robot, deterministic_controller(load_policy(policy)), 0.05, 48, log
            )
            log.close()
        finally:
            serial_robot.close()
    assert outcome.steps == 48 and outcome.fault is None and outcome.faults == {}
    assert serial_robot.robot_time_ms == 49 * 50  # the simulated robot's clock: 49 steps
    assert len(robot.targets_rad) == 49


def test_a_target_beyond_90_degrees_is_a_fault_and_is_not_sent(config):
    with simulated_robot_on_a_pty(config) as (port, robot, server):
        serial_robot = SerialRobot(port)
        try:
            serial_robot.hello()
            serial_robot.write_targets_rad(np.full(N_JOINTS, np.pi / 2))
            with pytest.raises(RobotFault, match="not sent: joint targets must be") as caught:
                serial_robot.write_targets_rad(np.full(N_JOINTS, np.pi / 2 + 1e-5))
            assert caught.value.kind == "out_of_range"
        finally:
            serial_robot.close()
    assert server.frames == {"H": 1, "T": 1}


def test_robot_sim_serves_drives_on_its_link_and_ends_on_sigterm(policy, tmp_path, capsys):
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
        for steps in (4, 6):  # two drives, each a new episode
            log = tmp_path / f"drive{steps}.csv"
            argv = ["drive", str(policy), "--port", str(link), *PATIENT, "--steps", str(steps)]
            assert main([*argv, "--log", str(log)]) == 0
            assert _log(log)[0]["robot_time_ms"] == "50"  # (the A of step 0: a fresh world)
    finally:
        sim.send_signal(signal.SIGTERM)
        _, err = sim.communicate(timeout=30)
    assert sim.returncode == 143, err
    lines = err.strip().splitlines()
    assert lines[0].startswith("proleg robot-sim: scenario climb, 6 joints, 7 pads, on ")
    assert (
        lines[1] == "proleg robot-sim: terminated (SIGTERM); frames answered: H 2, Q 10, S 2, T 10"
    )
    assert not link.exists() and not link.is_symlink()


# -- refusals ------------------------------------------------------------------------------------
def test_a_robot_of_another_shape_is_refused_before_anything_moves(
    config, policy, tmp_path, capsys
):
    def hook(count, reply):
        return wire.identity(0, 5, 6) if count == 0 else reply

    with simulated_robot_on_a_pty(config, hook) as (port, robot, _):
        status = main(
            ["drive", str(policy), "--port", port, *PATIENT, "--log", str(tmp_path / "d.csv")]
        )
    assert status == 2
    assert _one_line(capsys).endswith("has 5 joints and 6 pads, the policy 6 joints and 7 pads")
    assert len(robot.targets_rad) == 0


def test_drive_without_pyserial_says_how_to_install_it(policy, tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "serial", None)
    status = main(
        ["drive", str(policy), "--port", "/dev/ttyUSB0", "--log", str(tmp_path / "d.csv")]
    )
    assert status == 2
    assert _one_line(capsys) == (
        'proleg drive: error: pyserial is not installed: pip install "proleg[robot]"'
    )


@pytest.mark.parametrize(
    ("options", "says"),
    [
        (["--steps", "0"], "--steps must be >= 1, got 0"),
        (["--baud", "10"], "--baud must be >= 1200, got 10"),
        (["--timeout-s", "0"], "--timeout-s must be in (0, 10] s, got 0.0"),
        (["--timeout-s", "nan"], "--timeout-s must be in (0, 10] s, got nan"),
        (["--port", "/nonexistent/tty"], "--port cannot open /nonexistent/tty"),
    ],
)
def test_bad_options_are_one_line_and_exit_2(options, says, policy, tmp_path, capsys):
    argv = ["drive", str(policy), "--port", "/dev/null-robot", "--log", str(tmp_path / "d.csv")]
    status = main(argv + options)
    assert status == 2
    line = _one_line(capsys)
    assert says in line, line
    assert not (tmp_path / "d.csv").exists()


def test_a_policy_that_would_command_beyond_90_degrees_is_refused(tmp_path, capsys):
    path = tmp_path / "wide.json"
    save_policy(
        path, PolicyFile(np.zeros((7, 6)), PolicyConfig(), ControllerConfig(amplitude_deg=50))
    )
    status = main(["drive", str(path), "--port", "/dev/ttyUSB0", "--log", str(tmp_path / "d.csv")])
    assert status == 2
    assert "amplitude 50° commands up to 100°" in _one_line(capsys)


def test_a_robot_fault_names_its_kind():
    with pytest.raises(ValueError, match="unknown fault kind"):
        RobotFault("gremlins", "no")
    assert RobotFault("timeout", "late").kind == "timeout"
