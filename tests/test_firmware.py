"""The firmware (``firmware/``, issue 28): built for an ATmega328P and run in simavr.

Without a board: ``avr-gcc`` builds the firmware (0 warnings at ``-Wall -Wextra``), the
protocol core is also built for this machine and answers every line as ``RobotServer``
does, and ``firmware/sim/proleg_simavr.c`` runs the ATmega328P image in simavr with its UART
on a pseudo-terminal, its pads' ADC pins fed and its servo pins' pulses logged:

- ``proleg drive`` drives it over the pty; the forces it reports are the calibration of the
  voltages fed, the targets the drive logs are ``proleg.control``'s on them, and every
  servo pulse is 1500 µs + sign · k · φ of the step's targets, to the half microsecond;
- the host goes silent: 0.5 s later the pulses are the safe posture's (every centre);
- standalone mode: the exported controller on the board over an episode of forces fed to
  the ADC; its targets equal the same C export's on this machine (float; AVR's double is
  32-bit too) within ``STANDALONE_TOLERANCE_RAD``.

Where a package is missing every test here skips with one line naming it.
"""

from __future__ import annotations

import csv
import math
import re
import shutil
import struct
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from proleg.control import Controller, PolicyConfig
from proleg.export.model import synthetic_pad_forces
from proleg.export.targets import export_files, write_files
from proleg.formats.policy_file import PolicyFile, save_policy
from proleg.robot import wire_protocol as wire
from proleg.robot.serial_robot import SerialRobot
from proleg.robot.wire_server import RobotServer
from proleg.shell.cli import main
from proleg.world.episode import make_feedback

FIRMWARE = Path(__file__).parents[1] / "firmware"
N_PADS, N_JOINTS = 7, 6
#: simavr's ATmega328P at 16 MHz: cycles per millisecond; Timer1's tick is 8 cycles (0.5 µs).
CYCLES_PER_MS = 16000
CYCLES_PER_HALF_US = 8
#: A pulse's edges are written by the servo interrupt; an edge is late by as long as the
#: interrupt or critical section under way when it is due (up to 58 cycles seen: the UART's
#: interrupt and the byte that arrives with it). The next edge makes up for it: one pulse is
#: off by at most this, 6 µs (a sign or centre error is hundreds of µs).
PULSE_JITTER_CYCLES = 96
#: The AVR's float (its double too) against gcc's float on this machine: the same
#: arithmetic, but avr-libc's sinf and tanhf are not glibc's (measured: a few 1e-8 rad).
STANDALONE_TOLERANCE_RAD = 1e-6
#: The board's float against proleg.control's double (the C float export's, 1e-5 rad).
FLOAT_TOLERANCE_RAD = 1e-5
#: (what to look for, the Debian package that has it).
NEEDED = (
    ("make", "make"),
    ("gcc", "gcc"),
    ("avr-gcc", "gcc-avr"),
    ("/usr/lib/avr/include/avr/io.h", "avr-libc"),
    ("/usr/include/simavr/sim_avr.h", "libsimavr-dev"),
)


def _missing() -> str | None:
    for thing, package in NEEDED:
        if not (Path(thing).exists() if thing.startswith("/") else shutil.which(thing)):
            return package
    return None


# -- the calibration, read from firmware/src/calibration.c -----------------------------------
def _calibration() -> tuple[list[tuple[int, int]], list[tuple[int, ...]]]:
    """(the pads' curve: (adc_counts, force_mn) points; each servo's (centre_us, sign,
    gain_us_per_rad, min_us, max_us)) as calibration.c defines them."""
    text = (FIRMWARE / "src" / "calibration.c").read_text()
    curve_text = re.search(r"#define CAL_FSR402(.*?)\n\n", text, re.S).group(1)
    points = [(int(a), int(f)) for a, f in re.findall(r"\{(\d+), (\d+)\}", curve_text)]
    pads = re.search(r"cal_pads\[CAL_N_PADS\]\[CAL_PAD_POINTS\] CAL_ROM = \{(.*?)\};", text, re.S)
    assert pads.group(1).split() == ["CAL_FSR402,"] * N_PADS  # every pad on the one curve
    servos_text = re.search(r"cal_servos\[CAL_N_JOINTS\] CAL_ROM = \{(.*?)\};", text, re.S)
    servos = [
        tuple(int(v) for v in row)
        for row in re.findall(r"\{(\d+), (-?1), (\d+), (\d+), (\d+)\}", servos_text.group(1))
    ]
    assert len(servos) == N_JOINTS
    return points, servos


POINTS, SERVOS = _calibration()


def pad_force_mn(counts: int) -> int:
    """``cal_pad_force_mn``: linear between the curve's points, rounded down."""
    if counts <= POINTS[0][0]:
        return 0
    for (a0, f0), (a1, f1) in zip(POINTS, POINTS[1:], strict=False):
        if counts <= a1:
            return f0 + (counts - a0) * (f1 - f0) // (a1 - a0)
    return POINTS[-1][1]


def servo_half_us(joint: int, target_urad: int) -> int:
    """``cal_servo_pulse_half_us``: 2 centre + sign round(2 k φ), clamped."""
    centre, sign, gain, low, high = SERVOS[joint]
    scaled = target_urad * gain * 2
    offset = (abs(scaled) + 500_000) // 1_000_000 * (1 if scaled >= 0 else -1)
    return min(max(2 * centre + sign * offset, 2 * low), 2 * high)


def counts_to_mv(counts: np.ndarray) -> np.ndarray:
    """Millivolts on a pin that simavr's ADC (AVcc 5 V: floor(mV · 1023 / 5000)) reads as
    ``counts``."""
    return np.ceil(np.asarray(counts) * 5000 / 1023).astype(int)


def mv_to_counts(mv: np.ndarray) -> np.ndarray:
    return np.minimum(np.asarray(mv) * 1023 // 5000, 1023)


# -- building ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def policy(tmp_path_factory) -> Path:
    """A policy with weights large enough that λ moves the offsets."""
    rng = np.random.default_rng(28)
    path = tmp_path_factory.mktemp("policy") / "policy.json"
    save_policy(path, PolicyFile(rng.normal(0.0, 2.0, (N_PADS, N_JOINTS)), PolicyConfig()))
    return path


@pytest.fixture(scope="module")
def build(tmp_path_factory, policy) -> dict:
    """Every image and program of firmware/Makefile, built into a temporary folder."""
    missing = _missing()
    if missing:
        pytest.skip(f"{missing} is not installed (apt-get install gcc-avr avr-libc libsimavr-dev)")
    folder = tmp_path_factory.mktemp("firmware")
    controller = folder / "controller"
    write_files(controller, export_files(policy, "c", "float", 0.05))
    make = ["make", "-s", "-C", str(FIRMWARE), f"BUILD={folder}", f"CONTROLLER={controller}"]
    started = time.monotonic()
    done = subprocess.run(
        [*make, "all", "standalone", "sim", f"{folder}/test_pl1", f"{folder}/pl1-answer"],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    sizes = subprocess.run(
        ["avr-size", str(folder / "proleg-pl1.elf"), str(folder / "proleg-standalone.elf")],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    return {
        "folder": folder,
        "controller": controller,
        "make_output": done.stdout + done.stderr,
        "sizes": sizes,
        "build_s": time.monotonic() - started,
    }


def test_the_firmware_builds_for_the_atmega328p_without_a_warning(build):
    assert "warning" not in build["make_output"].lower(), build["make_output"]
    for line in build["sizes"].splitlines()[1:]:
        text, data, bss = (int(v) for v in line.split()[:3])
        assert text + data <= 32 * 1024 - 512  # flash, less the Arduino bootloader
        assert data + bss <= 1024  # of the 2 KiB of SRAM: the rest is the stack's
        assert data <= 64  # the weights and the calibration tables stay in flash (PROGMEM)


def test_the_core_unit_tests_pass_on_the_host(build):
    done = subprocess.run([str(build["folder"] / "test_pl1")], capture_output=True, text=True)
    assert done.returncode == 0 and "every check passed" in done.stdout, done.stdout


# -- the core against RobotServer -----------------------------------------------------------
class _FixedRobot:
    """pl1_answer.c's board: fixed forces, a clock at 1.234 s, the targets it gets."""

    n_joints, n_pads = N_JOINTS, N_PADS

    def __init__(self):
        self.clock = self
        self.applied: list[list[int]] = []

    def now_s(self):
        return 1.234

    def read_forces_n(self):
        return np.array([[1501, 1632, 1560, 1583, 1560, 1632, 1501]]) / 1000

    def write_targets_rad(self, target_rad):
        self.applied.append([round(v * 1e6) for v in np.reshape(target_rad, -1)])

    def command_safe_posture(self):
        self.applied.append([0] * N_JOINTS)


def _lines() -> list[bytes]:
    """Frames of every kind, good and bad: each refusal of decode_frame and RobotServer."""
    frames = [
        wire.hello(0),
        wire.query(65535),
        wire.safe_posture(17),
        wire.targets(3, np.array([0.1, -0.2, 1.570796, -1.570796, 0.0, 1e-6])),
        wire.identity(4, 6, 7),
        wire.forces(5, 9, np.ones(7)),
        wire.done(6, 12),
        wire.error(7, 2),
    ]
    good_bodies = [b"PL1,9,T,1,2,3,4,5,6", b"PL1,9,T,0,0,0,0,0,-1570796"]
    bad_bodies = [
        b"PL1,9,T,1,2,3,4,5",
        b"PL1,9,T,1,2,3,4,5,6,7",
        b"PL1,9,T,1570797,0,0,0,0,0",
        b"PL1,9,T,99999999999999999999,0,0,0,0,0",
        b"PL1,9,T,-0,0,0,0,0,0",
        b"PL1,9,T,01,0,0,0,0,0",
        b"PL1,9,T,+1,0,0,0,0,0",
        b"PL1,9,T,1,,0,0,0,0",
        b"PL1,9,T,1,0,0,0,0,0,",
        b"PL1,9,H,1",
        b"PL1,9,Q,",
        b"PL1,9,X",
        b"PL1,9,TT,1",
        b"PL1,9,",
        b"PL1,9",
        b"PL1",
        b"PL2,9,H",
        b"PL1,65536,H",
        b"PL1,00,H",
        b"PL1,-1,H",
        b"PL1,123456,H",
        b"pl1,9,H",
        b"PL1,9,h",
        b"PL1,9,S,0",
        b"PL1,9,T," + b",".join([b"1"] * 40),
    ]
    bodies = good_bodies + bad_bodies
    frames += [b"$%s*%04X\n" % (body, wire.crc16(body)) for body in bodies]
    frames += [frame[:-1] + b"\r\n" for frame in frames[:4]]
    odd = [
        b"\n",
        b"\r\n",
        b"$PL1,1,Q*5FA3",  # no line end: cut at the next line
        b"$PL1,1,Q*5fa3\n",
        b"$PL1,1,Q*5FA\n",
        b"$PL1,1,Q*5FA30\n",
        b"$PL1,1,Q**5FA3\n",
        b"PL1,1,Q*5FA3\n",
        b"$PL1,1,Q\n",
        b"$PL1,1,\tQ*5FA3\n",
        b"$PL1,1,Q*5FA3\r\r\n",
        b"$PL1,1,\xe9*5FA3\n",
        b"\x00\xff garbage\n",
        b"$" + b"x" * 300 + b"\n",  # longer than a frame
        b"$" + b"1" * 255 + b"\n",  # 257 bytes
        b"$" + b"1" * 254 + b"\n",  # 256 bytes: a frame's length, but no frame
    ]
    rng = np.random.default_rng(2806)
    corrupted = []
    for frame in frames[:8]:  # every position of each good frame, one byte changed
        for k in range(len(frame) - 1):
            line = bytearray(frame)
            line[k] = int(rng.integers(32, 127))
            corrupted.append(bytes(line))
    return frames + odd + corrupted


def test_the_core_answers_every_line_as_the_robot_server(build):
    lines = _lines()
    text = b"".join(lines)
    done = subprocess.run(
        [str(build["folder"] / "pl1-answer")], input=text, capture_output=True, check=True
    )
    robot = _FixedRobot()
    server = RobotServer(robot)
    expected = [server.answer(line + b"\n") for line in text.split(b"\n")[:-1]]
    got = done.stdout.splitlines(keepends=True)
    assert len(got) == len(expected)
    for line, reply, want in zip(text.split(b"\n"), got, expected, strict=False):
        assert reply == want, line
    applied = [[int(v) for v in row.split()[1:]] for row in done.stderr.decode().splitlines()]
    assert applied == robot.applied
    assert {wire.decode_frame(r).kind for r in expected} == {"I", "F", "A", "E"}
    replies = [wire.decode_frame(r) for r in expected]
    codes = {frame.fields[0] for frame in replies if frame.kind == "E"}
    assert codes == {1, 2, 3, 4}  # code 5 (the robot failed) is test_pl1.c's


# -- the ATmega328P in simavr ------------------------------------------------------------------
class Simulated:
    """The harness running an image; its pty, its pulses' log and its UART's log."""

    def __init__(self, build: dict, image: str, folder: Path, *options: str) -> None:
        self.pulses_path = folder / "pulses.txt"
        self.uart_path = folder / "uart.txt"
        command = [str(build["folder"] / "proleg-simavr"), str(build["folder"] / image)]
        command += ["--pulses", str(self.pulses_path), "--uart-log", str(self.uart_path)]
        self.process = subprocess.Popen(
            [*command, *options], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        self.port = ""
        for line in self.process.stdout:  # simavr's "Loaded ..." lines, then the pty's name
            if line.startswith("/dev/"):
                self.port = line.strip()
                break
        if not self.port:
            self.process.kill()
            raise AssertionError(self.process.communicate()[1])

    def finish(self, stop: bool = False) -> None:
        """Wait for ``--run-ms`` (or stop it: SIGTERM) and check it did not crash."""
        if stop:
            self.process.terminate()
        stderr = self.process.communicate(timeout=120)[1]
        assert self.process.returncode == 0, stderr

    def frames(self) -> list[tuple[float, list[int]]]:
        """Each 20 ms servo frame: (its start in simulated ms, pulse widths in cycles, J)."""
        rows = [
            tuple(map(int, line.split()))
            for line in self.pulses_path.read_text().split("\n")
            if line
        ]
        frames = []
        for k in range(len(rows) - N_JOINTS + 1):
            pins = [row[0] for row in rows[k : k + N_JOINTS]]
            if pins == list(range(2, 2 + N_JOINTS)):
                frames.append(
                    (rows[k][1] / CYCLES_PER_MS, [row[2] for row in rows[k : k + N_JOINTS]])
                )
        return frames


def _schedule(path: Path, counts: np.ndarray, period_ms: float, offset_ms: float) -> None:
    """The harness's ADC schedule: row k of ``counts`` from offset + k · period on."""
    mv = counts_to_mv(counts)
    assert (mv_to_counts(mv) == counts).all()
    path.write_text(
        "".join(
            f"{offset_ms + k * period_ms:g} {' '.join(map(str, row))}\n" for k, row in enumerate(mv)
        )
    )


def _episode_counts(steps: int, rng: np.random.Generator) -> np.ndarray:
    """ADC counts whose calibrated forces touch and leave Θ = 0.5 N (synthetic_pad_forces)."""
    force_mn = 1000 * synthetic_pad_forces(steps, N_PADS, 0.5, 4, rng)
    table = np.array([pad_force_mn(c) for c in range(1024)])
    # the smallest count reading at least that force (0 N: no touch at all)
    return np.searchsorted(table, np.minimum(force_mn, table[-1])).astype(int)


def test_proleg_drive_over_the_pty_drives_the_servos_with_what_control_computes(
    build, policy, tmp_path, capsys
):
    steps = 20
    counts = _episode_counts(80, np.random.default_rng(281))
    _schedule(tmp_path / "adc.txt", counts, 50.0, 0.0)
    sim = Simulated(build, "proleg-pl1.elf", tmp_path, "--adc-schedule", str(tmp_path / "adc.txt"))
    log = tmp_path / "drive.csv"
    try:
        status = main(
            ["drive", str(policy), "--port", sim.port, "--timeout-s", "3", "--steps", str(steps)]
            + ["--log", str(log)]
        )
        time.sleep(0.2)  # a few servo frames of the safe posture
    finally:
        sim.finish(stop=True)
    err = capsys.readouterr().err
    assert status == 0, err
    assert f"proleg drive: {steps} steps done; safe posture acknowledged; faults: none" in err
    rows = list(csv.DictReader(open(log)))
    assert len(rows) == steps + 1 and rows[-1]["event"] == "safe posture: acknowledged"
    force_n = np.array([[float(r[f"force_n_{i + 1}"]) for i in range(N_PADS)] for r in rows[:-1]])
    target_rad = np.array(
        [[float(r[f"target_rad_{j + 1}"]) for j in range(N_JOINTS)] for r in rows[:-1]]
    )
    robot_ms = [int(r["robot_time_ms"]) for r in rows[:-1]]
    # the forces the firmware reported are the calibration of the counts fed to its ADC
    # (a Q frame during a change of the schedule reads the first pads before the change, the
    # others after it: the ADC converts one pad after the other)
    calibrated = np.vectorize(pad_force_mn)(counts)
    reported = np.rint(force_n * 1000).astype(int)
    for row in reported:
        assert any(
            (row == np.concatenate([calibrated[k, :m], calibrated[k + 1, m:]])).all()
            for k in range(len(calibrated) - 1)
            for m in range(N_PADS + 1)
        ), row
    reported = {tuple(row) for row in reported}
    assert len(set(reported)) > 3 and (force_n > 0.5).any() and (force_n <= 0.5).any()
    # the targets the drive logged are proleg.control's on those forces
    feedback, trained_with = make_feedback(str(policy), N_JOINTS, 1)
    controller = Controller(trained_with, N_JOINTS, N_PADS, feedback)
    computed = np.concatenate([controller.step(f[None]) for f in force_n])
    np.testing.assert_array_equal(target_rad, computed)
    # and every servo frame between two T frames is 1500 µs + sign k φ of the first one
    frames = sim.frames()
    urad = np.rint(computed * 1e6).astype(int)
    checked = 0
    for t in range(steps - 1):
        inside = [w for start, w in frames if robot_ms[t] + 1 <= start < robot_ms[t + 1] - 1]
        expected = [CYCLES_PER_HALF_US * servo_half_us(j, urad[t, j]) for j in range(N_JOINTS)]
        for widths in inside:
            assert np.abs(np.array(widths) - expected).max() <= PULSE_JITTER_CYCLES, (t, widths)
        checked += len(inside)
    assert checked >= steps - 1  # a 20 ms frame fits in most 50 ms steps
    # the safe posture at the end: every servo at its centre
    centre = [CYCLES_PER_HALF_US * servo_half_us(j, 0) for j in range(N_JOINTS)]
    assert np.abs(np.array(frames[-1][1]) - centre).max() <= PULSE_JITTER_CYCLES


def test_the_watchdog_straightens_the_robot_half_a_second_after_the_host_goes_silent(
    build, tmp_path
):
    pytest.importorskip("serial", reason="pyserial is not installed: pip install 'proleg[robot]'")
    import serial

    sim = Simulated(build, "proleg-pl1.elf", tmp_path, "--run-ms", "1500")
    target_rad = np.array([0.5, -0.4, 0.3, -0.2, 0.1, 1.2])
    robot = SerialRobot(sim.port, timeout_s=5.0)
    try:
        assert robot.hello() == (N_JOINTS, N_PADS)
        robot.write_targets_rad(target_rad)
        applied_ms = robot.robot_time_ms
        # a frame the firmware cannot check is refused with an E frame, and nothing moves
        line = serial.serial_for_url(sim.port, timeout=5.0)
        line.write(b"$PL1,7,T,1,2,3,4,5,6*0000\n")
        assert line.read_until(b"\n") == wire.error(0, 1)
        line.close()
        sim.finish()  # the host says nothing more: the board runs on to 1.5 s
    finally:
        robot.close()
    frames = sim.frames()
    urad = np.rint(target_rad * 1e6).astype(int)
    held = [CYCLES_PER_HALF_US * servo_half_us(j, urad[j]) for j in range(N_JOINTS)]
    centre = [CYCLES_PER_HALF_US * servo_half_us(j, 0) for j in range(N_JOINTS)]
    holding = [w for start, w in frames if applied_ms + 1 <= start < applied_ms + 499]
    after = [w for start, w in frames if start >= applied_ms + 501]
    assert len(holding) >= 20 and len(after) >= 10
    assert all(np.abs(np.array(w) - held).max() <= PULSE_JITTER_CYCLES for w in holding)
    assert all(np.abs(np.array(w) - centre).max() <= PULSE_JITTER_CYCLES for w in after)
    before = [w for start, w in frames if start < applied_ms - 1]
    assert before and all(np.abs(np.array(w) - centre).max() <= PULSE_JITTER_CYCLES for w in before)


HOST_DRIVER = r"""
/* The float export on this machine: each line of pad forces in mN in, the targets' float
 * bits out, as the board's standalone mode computes them ((float)mN / 1000). */
#include <stdio.h>
#include <string.h>

#include "proleg_controller.h"

int main(void)
{
    proleg_state state;
    proleg_init(&state);
    unsigned force_mn[PROLEG_N_PADS];
    for (;;) {
        for (int i = 0; i < PROLEG_N_PADS; ++i) {
            if (scanf("%u", &force_mn[i]) != 1) {
                return 0;
            }
        }
        proleg_real force_n[PROLEG_N_PADS], target_rad[PROLEG_N_JOINTS];
        for (int i = 0; i < PROLEG_N_PADS; ++i) {
            force_n[i] = (proleg_real)force_mn[i] / (proleg_real)1000;
        }
        proleg_step(&state, force_n, target_rad);
        for (int j = 0; j < PROLEG_N_JOINTS; ++j) {
            unsigned bits;
            memcpy(&bits, &target_rad[j], sizeof bits);
            printf("%08x%c", bits, j + 1 < PROLEG_N_JOINTS ? ' ' : '\n');
        }
    }
}
"""


def _floats(hex_words: list[str]) -> list[float]:
    return [struct.unpack("<f", bytes.fromhex(w)[::-1])[0] for w in hex_words]


def test_standalone_mode_runs_the_exported_controller_as_the_host_does(build, policy, tmp_path):
    steps = 40
    counts = _episode_counts(steps + 4, np.random.default_rng(282))
    _schedule(tmp_path / "adc.txt", counts, 50.0, 25.0)  # mid-way between two 50 ms steps
    sim = Simulated(
        build,
        "proleg-standalone.elf",
        tmp_path,
        "--fast",
        "--run-ms",
        str(50 * steps + 60),
        "--adc-schedule",
        str(tmp_path / "adc.txt"),
    )
    sim.finish()
    text = sim.uart_path.read_text().splitlines()
    assert text[0].startswith("# proleg standalone: L,step,time_ms,step_us,overruns,")
    log = [line.split(",") for line in text[1:]]
    assert [int(row[1]) for row in log] == list(range(len(log))) and len(log) >= steps
    time_ms = np.array([int(row[2]) for row in log])
    assert (np.diff(time_ms) == 50).all()  # the 50 ms timer loop, no overrun
    step_us = np.array([int(row[3]) for row in log])
    assert step_us.max() < 50_000 and all(row[4] == "0" for row in log)
    force_mn = np.array([[int(v) for v in row[5 : 5 + N_PADS]] for row in log])
    board_rad = np.array([_floats(row[5 + N_PADS :]) for row in log])
    # the forces are the calibration of the counts fed, one schedule row per step
    calibrated = np.vectorize(pad_force_mn)(counts)
    k0 = int(np.argmax((calibrated == force_mn[0]).all(axis=1)))
    np.testing.assert_array_equal(force_mn, calibrated[k0 : k0 + len(log)])
    assert (force_mn > 500).any() and (force_mn <= 500).any()
    # the same export compiled here, on the same forces
    (tmp_path / "driver.c").write_text(HOST_DRIVER)
    binary = tmp_path / "driver"
    controller = build["controller"]
    subprocess.run(
        ["gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", f"-I{controller}"]
        + [str(controller / "proleg_controller.c"), str(tmp_path / "driver.c")]
        + ["-o", str(binary), "-lm"],
        check=True,
    )
    done = subprocess.run(
        [str(binary)],
        input="".join(" ".join(map(str, row)) + "\n" for row in force_mn),
        capture_output=True,
        text=True,
        check=True,
    )
    host_rad = np.array([_floats(line.split()) for line in done.stdout.splitlines()])
    worst = float(np.abs(board_rad - host_rad).max())
    assert worst <= STANDALONE_TOLERANCE_RAD, worst
    feedback, trained_with = make_feedback(str(policy), N_JOINTS, 1)
    controller_ = Controller(trained_with, N_JOINTS, N_PADS, feedback)
    control_rad = np.concatenate([controller_.step(f[None] / 1000) for f in force_mn])
    assert float(np.abs(board_rad - control_rad).max()) <= FLOAT_TOLERANCE_RAD
    assert np.ptp(board_rad) > 0.1 and math.isfinite(worst)


def test_proleg_jog_and_pads_against_the_firmware(build, tmp_path, capsys):
    sim = Simulated(build, "proleg-pl1.elf", tmp_path, "--adc", "2444,0,600")
    line = ["--timeout-s", "3"]
    try:
        assert main(["jog", sim.port, "3", "30", "--hold-s", "0.3", *line]) == 0
        assert main(["pads", sim.port, "--readings", "2", "--period-s", "0.05", *line]) == 0
        time.sleep(0.2)  # a few servo frames of the safe posture
    finally:
        sim.finish(stop=True)
    captured = capsys.readouterr()
    assert captured.err.splitlines() == [
        "proleg jog: joint 3 held at 30° (3 T frames, one every 0.1 s); safe posture acknowledged",
        "proleg pads: 2 readings; safe posture acknowledged",
    ]
    expected_n = [pad_force_mn(c) / 1000 for c in mv_to_counts([2444, 0, 600, 0, 0, 0, 0])]
    readings = [row.split()[1:] for row in captured.out.splitlines()[-2:]]
    for cells in readings:
        assert [float(c.rstrip("*")) for c in cells] == expected_n  # 4.684, 0, 0.512, 0 ...
        assert [c.endswith("*") for c in cells] == [f > 0.5 for f in expected_n]
    centre = np.array([CYCLES_PER_HALF_US * servo_half_us(j, 0) for j in range(N_JOINTS)])
    jogged = centre.copy()
    jogged[2] = CYCLES_PER_HALF_US * servo_half_us(2, round(math.radians(30) * 1e6))
    widths = np.array([w for _, w in sim.frames()])
    near = [
        np.abs(widths - target).max(axis=1) <= PULSE_JITTER_CYCLES for target in (centre, jogged)
    ]
    assert (near[0] | near[1]).all()  # every frame: straight, or joint 3 at 30°
    # held (simavr runs slower than real time here: 0.3 s of the host's, a few frames), then
    # straight again
    assert near[1].any() and near[0][-3:].all()
