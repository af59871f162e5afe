"""``proleg drive`` and ``proleg robot-sim``: the trained controller on a robot in real time.

``drive`` runs the deterministic controller of a policy on a robot at the other end of a
serial line (``proleg.robot.serial_robot``, protocol ``PL1``: docs/hardware.md), one
control step every 0.05 s (the run's ``physics.control_step_s``), in the real-time loop of
``proleg.robot.drive_loop``; this module checks the options and prints. The loop's timing
(how late each step started, the deadlines missed) shows live; every step goes to a CSV
log; the drive ends with the safe posture after its last step, at Ctrl-C or SIGTERM, and
at the first fault of the line: a reply that is late (``--timeout-s``), malformed or fails
its checksum, an E frame, a port that vanishes. Faults are counted and reported in one
line, the log kept.

``robot-sim`` is the robot for people without one: a scenario's MuJoCo world served on a
pseudo-terminal (``proleg.world.simulated_robot``), one control step of physics per T frame,
a new episode at each H frame (each drive).
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from proleg.shell import arguments
from proleg.shell.arguments import EXIT_FAILURE, UsageError

if TYPE_CHECKING:
    from proleg.formats.policy_file import PolicyFile
    from proleg.robot.drive_loop import Timing
    from proleg.robot.interface import RobotFault
    from proleg.robot.serial_robot import SerialRobot

#: The most seconds ``--timeout-s`` accepts.
MAX_TIMEOUT_S = 10.0
#: ``--baud`` range (bits per second).
BAUD_RANGE = (1200, 4_000_000)
#: Seconds between two plain status lines off a terminal.
PLAIN_STATUS_S = 10.0


# -- the display ---------------------------------------------------------------------------------
class DriveDisplay:
    """A live status line (rich) on a terminal; a plain line every 10 s elsewhere."""

    def __init__(self, steps: int | None) -> None:
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

        self._console = Console(stderr=True)
        self._plain = not self._console.is_terminal
        self._last_line = time.monotonic()
        columns = [TextColumn("step"), MofNCompleteColumn() if steps else TextColumn("")]
        if steps:
            columns.append(BarColumn())
        columns.append(TextColumn("{task.fields[status]}"))
        self._progress = Progress(
            *columns, console=self._console, disable=self._plain, refresh_per_second=2
        )
        self._task = self._progress.add_task("drive", total=steps, status="starting")

    def __enter__(self) -> DriveDisplay:
        self._progress.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._progress.stop()

    def update(self, timing: Timing) -> None:
        """Show the steps done and their timing."""
        status = timing.status()
        self._progress.update(self._task, completed=timing.steps, status=status)
        now = time.monotonic()
        if self._plain and now - self._last_line >= PLAIN_STATUS_S:
            self._last_line = now
            print(f"step {timing.steps}  {status}", file=sys.stderr, flush=True)


def print_timing(timing: Timing) -> None:
    """The timing of the drive as a table (standard output)."""
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"proleg drive: {timing.steps} control steps of {timing.period_s:g} s")
    for column in ("", "mean ms", "max ms", "std ms"):
        table.add_column(column, justify="left" if not column else "right")
    for name, values in (("late start", timing.late_s), ("step (exchange)", timing.exchange_s)):
        if values:
            table.add_row(
                name,
                f"{1000 * statistics.fmean(values):.3f}",
                f"{1000 * max(values):.3f}",
                f"{1000 * statistics.pstdev(values):.3f}",
            )
    table.caption = f"missed deadlines: {timing.missed} of {timing.steps}"
    Console(width=max(Console().width, 80)).print(table)


# -- proleg drive --------------------------------------------------------------------------------
def _period_s(run_config: Path | None) -> float:
    """The control period: the run's ``physics.control_step_s``, else the default's."""
    from proleg.config import load_config, read_config

    config = read_config(run_config) if run_config is not None else load_config(None, None, [])
    return config.physics.control_step_s


def check_drive_options(args: argparse.Namespace) -> None:
    """Refuse a bad ``--steps``, ``--baud``, ``--timeout-s`` or ``--log`` (one line, exit 2)."""
    from proleg.config import MAX_STEPS

    arguments.refuse_empty_path("--log", args.log)
    arguments.check_range("--steps", args.steps, 1, MAX_STEPS)
    check_line_options(args)


def check_line_options(args: argparse.Namespace) -> None:
    """Refuse a bad ``--baud`` or ``--timeout-s`` (one line, exit 2)."""
    arguments.check_range("--baud", args.baud, *BAUD_RANGE)
    if not 0 < args.timeout_s <= MAX_TIMEOUT_S:  # (NaN fails this too)
        raise UsageError(f"--timeout-s must be in (0, {MAX_TIMEOUT_S:g}] s, got {args.timeout_s}")


def open_serial_robot(args: argparse.Namespace, port_label: str = "--port ") -> SerialRobot:
    """The robot on ``args.port`` (not yet greeted); no pyserial or a bad port as one line.

    Args:
        args: ``port``, ``baud`` and ``timeout_s``.
        port_label: put before the port's error in the message.
    """
    from proleg.robot.serial_robot import MissingPyserial, PortUnavailable, SerialRobot

    try:
        return SerialRobot(args.port, args.baud, args.timeout_s)
    except MissingPyserial as error:
        raise UsageError(str(error)) from None
    except PortUnavailable as error:
        raise UsageError(f"{port_label}{error}") from None


def report_ending(
    command: str,
    interrupt: BaseException | None,
    fault: RobotFault | None,
    done: str,
    tail: str,
    acknowledged: bool,
) -> int:
    """The last line of a robot command (standard error) and its exit status.

    Args:
        command: the subcommand's name.
        interrupt: the Ctrl-C or signal that ended it, if any.
        fault: the robot fault that ended it, if any.
        done: what was done, in words.
        tail: the safe posture and the rest, in words.
        acknowledged: whether the safe posture was acknowledged.
    """
    from proleg.shell.interrupts import how_stopped

    if interrupt is not None:
        how, status = how_stopped(interrupt)
        print(f"proleg {command}: {how} after {done}; {tail}", file=sys.stderr)
        return status
    if fault is not None:
        print(
            f"proleg {command}: stopped after {done} by a {fault.kind} fault ({fault}); {tail}",
            file=sys.stderr,
        )
        return EXIT_FAILURE
    print(f"proleg {command}: {done}; {tail}", file=sys.stderr)
    return 0 if acknowledged else EXIT_FAILURE


def cmd_drive(args: argparse.Namespace) -> int:
    """Drive a robot on a serial port with a trained policy, in real time."""
    from proleg.formats.policy_file import load_policy
    from proleg.robot import wire_protocol as wire
    from proleg.shell.commands import resolve_policy

    check_drive_options(args)
    policy_path, run_config = resolve_policy(args.target)
    policy_file = load_policy(policy_path)
    if policy_file.policy.sensor_inputs:  # the link carries pad forces only (PL1)
        raise UsageError(
            f"{policy_path}: policy.inputs = {list(policy_file.policy.inputs)} reads the "
            "inertial sensor, which the robot link does not carry (pad forces only)"
        )
    if not policy_file.controller.is_paper_feedback:  # J outputs, |φ| ≤ 2A: the offset only
        raise UsageError(
            f"{policy_path}: controller.feedback = {list(policy_file.controller.feedback)}: "
            "proleg drive runs policies whose outputs drive the offset only (['offset'])"
        )
    reach_deg = 2 * policy_file.controller.amplitude_deg  # |φ| ≤ A + |Ω| ≤ 2A
    if reach_deg > math.degrees(wire.MAX_TARGET_URAD / wire.URAD_PER_RAD) + 1e-3:
        raise UsageError(
            f"{policy_path}: amplitude {policy_file.controller.amplitude_deg:g}° commands up to "
            f"{reach_deg:g}°, more than the ±90° of an RC servo (and of the wire protocol)"
        )
    period_s = _period_s(run_config)
    log_path = Path(args.log or time.strftime("drive-%Y%m%d-%H%M%S.csv"))
    arguments.check_output_file(log_path, "--log", make_folder=True)
    robot = open_serial_robot(args)
    try:
        return _drive_robot(robot, policy_file, period_s, args.steps, log_path)
    finally:
        robot.close()


def _drive_robot(
    robot: SerialRobot, policy_file: PolicyFile, period_s: float, steps: int | None, log_path: Path
) -> int:
    """Hello, the loop, the report; the exit status."""
    from proleg.robot.drive_loop import DriveLog, deterministic_controller, drive

    try:
        n_joints, n_pads = robot.hello()
    except RobotFault as fault:
        print(
            f"proleg drive: the robot on {robot.port_name} did not answer hello: {fault.kind}: "
            f"{fault}; nothing was driven",
            file=sys.stderr,
        )
        return EXIT_FAILURE
    if (n_joints, n_pads) != (policy_file.n_outputs, policy_file.n_modules):
        raise UsageError(
            f"the robot on {robot.port_name} has {n_joints} joints and {n_pads} pads, the "
            f"policy {policy_file.n_outputs} joints and {policy_file.n_modules} pads"
        )
    controller = deterministic_controller(policy_file)
    log = DriveLog(log_path, n_pads, n_joints)
    try:
        with DriveDisplay(steps) as display:
            outcome = drive(robot, controller, period_s, steps, log, display.update)
    finally:
        log.close()
    print_timing(outcome.timing)
    faults = ", ".join(f"{k} {v}" for k, v in outcome.faults.items()) or "none"
    tail = f"safe posture {outcome.safe_posture}; faults: {faults}; log {log_path}"
    done = f"{outcome.steps} steps" + ("" if outcome.interrupt or outcome.fault else " done")
    acknowledged = outcome.safe_posture == "acknowledged"
    return report_ending("drive", outcome.interrupt, outcome.fault, done, tail, acknowledged)


def cmd_robot_sim(args: argparse.Namespace) -> int:
    """Serve a simulated robot on a pseudo-terminal until Ctrl-C."""
    import os

    from proleg.robot.wire_server import RobotServer, open_pseudo_terminal
    from proleg.shell.interrupts import how_stopped
    from proleg.world.simulated_robot import SimulatedRobot

    config = arguments.load_config_from(args)
    link = Path(args.link) if args.link else None
    if link is not None and (link.exists() or link.is_symlink()) and not link.is_symlink():
        raise UsageError(f"--link {link}: a file is in the way (give a new path)")
    robot = SimulatedRobot(config)
    master, slave, name = open_pseudo_terminal()
    if link is not None:
        try:
            if link.is_symlink():
                link.unlink()
            link.symlink_to(name)
        except OSError as error:
            raise UsageError(f"--link {link}: cannot make it ({error.strerror})") from None
    server = RobotServer(robot, on_hello=robot.reset, clock=robot.world_clock)
    port = str(link) if link is not None else name
    print(
        f"proleg robot-sim: scenario {config.scenario.name}, {robot.n_joints} joints, "
        f"{robot.n_pads} pads, on {port}; drive it with: proleg drive POLICY --port {port} "
        "(each drive starts a new episode; Ctrl-C ends)",
        file=sys.stderr,
        flush=True,
    )
    try:
        server.serve(master)
        return 0
    except KeyboardInterrupt as interrupt:
        how, status = how_stopped(interrupt)
        frames = ", ".join(f"{k} {v}" for k, v in sorted(server.frames.items())) or "none"
        print(f"proleg robot-sim: {how}; frames answered: {frames}", file=sys.stderr)
        return status
    finally:
        for fd in (master, slave):
            os.close(fd)
        if link is not None and link.is_symlink():
            link.unlink()


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``drive`` and ``robot-sim``."""
    from proleg.robot.serial_robot import DEFAULT_BAUD, DEFAULT_TIMEOUT_S

    drive_parser = sub.add_parser(
        "drive",
        help="drive a robot on a serial port with a trained policy, in real time",
        description="The deterministic controller of a policy on a robot speaking the PL1 "
        "wire protocol (docs/hardware.md), one control step every 0.05 s; the safe posture "
        "(every joint at 0 rad) at the end, at Ctrl-C and at any fault. Needs pyserial: "
        'pip install "proleg[robot]".',
    )
    drive_parser.add_argument("target", metavar="RUN|POLICY", help="a run folder or a policy file")
    drive_parser.add_argument(
        "--port", required=True, help="serial device (/dev/ttyUSB0, COM3) or a pyserial URL"
    )
    drive_parser.add_argument(
        "--baud", type=int, default=DEFAULT_BAUD, help=f"bits per second (default {DEFAULT_BAUD})"
    )
    drive_parser.add_argument(
        "--steps", type=int, help="control steps, then the safe posture (default: until Ctrl-C)"
    )
    drive_parser.add_argument(
        "--timeout-s",
        type=float,
        default=DEFAULT_TIMEOUT_S,
        help=f"the longest wait for a reply, in seconds (default {DEFAULT_TIMEOUT_S:g}, at most "
        f"{MAX_TIMEOUT_S:g}); a later one is a fault",
    )
    drive_parser.add_argument(
        "--log", metavar="FILE", help="CSV log of every step (default: drive-<time>.csv here)"
    )
    drive_parser.set_defaults(func=cmd_drive)

    sim = sub.add_parser(
        "robot-sim",
        help="a simulated robot on a pseudo-terminal, for proleg drive",
        description="Serves a scenario's MuJoCo robot on a pseudo-terminal with the PL1 wire "
        "protocol: one control step of physics per joint-target frame, a new episode at "
        "each drive's hello. Prints the port to give proleg drive --port.",
    )
    arguments.config_arguments(sim)
    sim.add_argument(
        "--link", metavar="PATH", help="also make PATH a symbolic link to the pseudo-terminal"
    )
    sim.set_defaults(func=cmd_robot_sim)
