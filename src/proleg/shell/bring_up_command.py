"""``proleg jog`` and ``proleg pads``: bring a robot up before its first walk, over PL1.

``jog PORT JOINT DEGREES`` holds one joint at an angle (the others at 0°) to check its sign
and centre against docs/hardware.md's convention; ``pads PORT`` prints the pad forces live,
each against eq. 2's Θ, to calibrate the pads. Both end in the safe posture, after their
time, at Ctrl-C and at any fault (``proleg.robot.bring_up``); this module checks the
options and prints.
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import TYPE_CHECKING

from proleg.shell import arguments
from proleg.shell.arguments import EXIT_FAILURE, UsageError
from proleg.shell.drive_command import check_line_options

if TYPE_CHECKING:
    from proleg.robot.bring_up import BringUpOutcome
    from proleg.robot.serial_robot import SerialRobot

#: ``--hold-s`` and ``--period-s`` ranges (seconds); the most ``--readings``.
HOLD_RANGE_S = (0.0, 600.0)
PERIOD_RANGE_S = (0.02, 10.0)
MAX_READINGS = 1_000_000


def _open(args: argparse.Namespace) -> SerialRobot:
    """The robot on ``args.port``, its hello done; bad ports as one line (exit 2)."""
    from proleg.robot.interface import RobotFault
    from proleg.shell.drive_command import open_serial_robot

    robot = open_serial_robot(args, port_label="")
    try:
        robot.hello()
    except RobotFault as fault:
        robot.close()
        message = f"the robot on {args.port} did not answer hello: {fault.kind}: {fault}"
        raise _NoHello(message) from None
    return robot


class _NoHello(Exception):
    """The robot did not answer H: nothing was sent to it."""


def _report(command: str, outcome: BringUpOutcome, done: str) -> int:
    """The last line (standard error) and the exit status."""
    from proleg.shell.drive_command import report_ending

    tail = f"safe posture {outcome.safe_posture}"
    acknowledged = outcome.safe_posture == "acknowledged"
    return report_ending(command, outcome.interrupt, outcome.fault, done, tail, acknowledged)


def cmd_jog(args: argparse.Namespace) -> int:
    """One joint to an angle for a while, then the safe posture."""
    from proleg.robot.bring_up import JOG_RESEND_S, jog, safe_posture

    check_line_options(args)
    if args.joint < 1:
        raise UsageError(f"JOINT {args.joint}: joints are numbered from 1 (behind the head)")
    if not math.isfinite(args.degrees) or abs(args.degrees) > 90:
        raise UsageError(f"DEGREES {args.degrees:g}: must be within ±90")
    if not HOLD_RANGE_S[0] < args.hold_s <= HOLD_RANGE_S[1]:
        raise UsageError(f"--hold-s must be in (0, {HOLD_RANGE_S[1]:g}] s, got {args.hold_s}")
    try:
        robot = _open(args)
    except _NoHello as error:
        print(f"proleg jog: {error}; nothing was moved", file=sys.stderr)
        return EXIT_FAILURE
    try:
        if args.joint > robot.n_joints:
            safe_posture(robot, None)  # nothing moved; straight all the same
            raise UsageError(
                f"JOINT {args.joint}: the robot on {args.port} has joints 1..{robot.n_joints}"
            )
        print(
            f"proleg jog: joint {args.joint} of {robot.n_joints} to {args.degrees:g}° for "
            f"{args.hold_s:g} s, the others at 0°. A positive angle bends the body concave up "
            "(the tail-side segment rises, Fig. 2); at 0° the segments are in line.",
            flush=True,
        )
        outcome = jog(robot, args.joint, math.radians(args.degrees), args.hold_s)
    finally:
        robot.close()
    done = (
        f"joint {args.joint} held at {args.degrees:g}° ({outcome.exchanges} T frames, one "
        f"every {JOG_RESEND_S:g} s)"
    )
    return _report("jog", outcome, done)


def cmd_pads(args: argparse.Namespace) -> int:
    """The pad forces live, against Θ, then the safe posture."""
    from proleg.control import ControllerConfig
    from proleg.robot.bring_up import read_pads

    check_line_options(args)
    arguments.check_range("--readings", args.readings, 1, MAX_READINGS)
    if not PERIOD_RANGE_S[0] <= args.period_s <= PERIOD_RANGE_S[1]:
        raise UsageError(
            f"--period-s must be in [{PERIOD_RANGE_S[0]:g}, {PERIOD_RANGE_S[1]:g}] s, got "
            f"{args.period_s}"
        )
    threshold_n = (
        ControllerConfig().touch_threshold_n if args.threshold_n is None else args.threshold_n
    )
    if not math.isfinite(threshold_n) or threshold_n < 0:
        raise UsageError(f"--threshold-n must be a force of at least 0 N, got {threshold_n}")
    try:
        robot = _open(args)
    except _NoHello as error:
        print(f"proleg pads: {error}; nothing was read", file=sys.stderr)
        return EXIT_FAILURE
    pads = "  ".join(f"pad {i + 1:<3}" for i in range(robot.n_pads))
    print(
        f"pad forces in N, * = touch (eq. 2: more than Θ = {threshold_n:g} N), pad 1 under the head"
    )
    print(f"{'time s':>8}  {pads}", flush=True)

    def show(index: int, time_s: float, force_n) -> None:
        cells = "  ".join(f"{f:6.3f}{'*' if f > threshold_n else ' '}" for f in force_n)
        print(f"{time_s:8.2f}  {cells}", flush=True)

    try:
        outcome = read_pads(robot, args.readings, args.period_s, show)
    finally:
        robot.close()
    return _report("pads", outcome, f"{outcome.exchanges} readings")


def _line_arguments(parser: argparse.ArgumentParser) -> None:
    from proleg.robot.serial_robot import DEFAULT_BAUD, DEFAULT_TIMEOUT_S

    parser.add_argument(
        "port", metavar="PORT", help="serial device (/dev/ttyUSB0, COM3) or a pyserial URL"
    )
    parser.add_argument(
        "--baud", type=int, default=DEFAULT_BAUD, help=f"bits per second (default {DEFAULT_BAUD})"
    )
    parser.add_argument(
        "--timeout-s",
        type=float,
        default=DEFAULT_TIMEOUT_S,
        help=f"the longest wait for a reply, in seconds (default {DEFAULT_TIMEOUT_S:g})",
    )


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``jog`` and ``pads``."""
    jog_parser = sub.add_parser(
        "jog",
        help="hold one joint of a robot at an angle (PL1), then straighten it",
        description="Bring-up: every joint at 0° but JOINT, held at DEGREES for --hold-s (the "
        "T frame resent every 0.1 s, inside the firmware's 0.5 s watchdog), then the safe "
        "posture, also at Ctrl-C and at any fault. Check the servo's sign (a positive angle "
        "bends the body concave up) and centre (docs/hardware.md).",
    )
    _line_arguments(jog_parser)
    jog_parser.add_argument("joint", metavar="JOINT", type=int, help="1..J, 1 behind the head")
    jog_parser.add_argument("degrees", metavar="DEGREES", type=float, help="the angle, within ±90")
    jog_parser.add_argument(
        "--hold-s", type=float, default=3.0, help="how long to hold it, in seconds (default 3)"
    )
    jog_parser.set_defaults(func=cmd_jog)

    pads_parser = sub.add_parser(
        "pads",
        help="print a robot's pad forces live against the touch threshold (PL1)",
        description="Bring-up: the pad forces (Q → F) every --period-s, in newtons, each "
        "marked * when above eq. 2's threshold Θ, to calibrate the pads; then the safe "
        "posture, also at Ctrl-C and at any fault.",
    )
    _line_arguments(pads_parser)
    pads_parser.add_argument(
        "--readings", type=int, help="how many readings (default: until Ctrl-C)"
    )
    pads_parser.add_argument(
        "--period-s", type=float, default=0.2, help="seconds between readings (default 0.2)"
    )
    pads_parser.add_argument(
        "--threshold-n",
        type=float,
        help="Θ in newtons (default: the default configuration's, 0.5)",
    )
    pads_parser.set_defaults(func=cmd_pads)
