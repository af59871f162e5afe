"""Bring-up tools for a robot before its first walk: one joint to an angle, the pads live.

Both speak PL1 through a ``Robot`` (``SerialRobot`` on a real line) and both end in the safe
posture (every joint at 0 rad), after their time, at Ctrl-C and at any fault of the line:

- ``jog``: every joint at 0 rad but one, held at an angle for a while, the T frame resent
  every ``JOG_RESEND_S`` so that the firmware's 0.5 s watchdog does not straighten the
  robot meanwhile. Is the sign right (a positive angle bends the body concave up, Fig. 2),
  is the centre right (0 rad: the segments in line)?
- ``read_pads``: the pad forces, read every period, each against eq. 2's threshold Θ, to
  calibrate the pads near Θ (``firmware/src/calibration.h``).

``proleg jog`` and ``proleg pads`` (``proleg.shell.bring_up_command``) parse and print
around them.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np

from proleg.robot.drive_loop import send_safe_posture
from proleg.robot.interface import Robot, RobotFault

#: How often ``jog`` resends its target: well inside the firmware's 0.5 s watchdog.
JOG_RESEND_S = 0.1


@dataclass
class BringUpOutcome:
    """How a jog or a pad reading ended.

    Attributes:
        exchanges: T frames (jog) or Q frames (pads) answered.
        fault: the fault that stopped it, or None.
        interrupt: the Ctrl-C or signal that stopped it, or None.
        safe_posture: "acknowledged", or "not acknowledged (...)" / "not sent (...)".
        forces_n: the pad forces read (pads), (readings, I) newtons.
    """

    exchanges: int = 0
    fault: RobotFault | None = None
    interrupt: KeyboardInterrupt | None = None
    safe_posture: str = ""
    forces_n: list[np.ndarray] = field(default_factory=list)


def jog_targets_rad(n_joints: int, joint: int, angle_rad: float) -> np.ndarray:
    """The targets of a jog: ``angle_rad`` at ``joint`` (1 = behind the head), 0 elsewhere.

    Raises:
        ValueError: a joint outside 1..n_joints, or an angle not finite or beyond ±π/2.
    """
    if not 1 <= joint <= n_joints:
        raise ValueError(f"joint {joint}: the robot's joints are 1..{n_joints}")
    if not math.isfinite(angle_rad) or abs(angle_rad) > math.pi / 2:
        raise ValueError(f"angle {math.degrees(angle_rad):g}°: must be within ±90°")
    target = np.zeros(n_joints)
    target[joint - 1] = angle_rad
    return target


def jog(robot: Robot, joint: int, angle_rad: float, hold_s: float) -> BringUpOutcome:
    """Hold one joint at an angle (the others at 0 rad) for ``hold_s``, then straighten.

    Args:
        robot: the robot (its ``hello`` done: ``n_joints`` known).
        joint: 1..J, joint 1 behind the head.
        angle_rad: the angle, within ±π/2.
        hold_s: how long to hold it, resending the T frame every ``JOG_RESEND_S``.

    Raises:
        ValueError: as ``jog_targets_rad`` (before anything moves).
    """
    target = jog_targets_rad(robot.n_joints, joint, angle_rad)
    outcome = BringUpOutcome()
    clock = robot.clock
    start = clock.now_s()
    frames = max(1, math.ceil(round(hold_s / JOG_RESEND_S, 9)))  # at 0, 0.1, ... < hold_s
    with _ending_in_safe_posture(robot, outcome):
        for k in range(frames):
            clock.sleep_until(start + k * JOG_RESEND_S)
            robot.write_targets_rad(target)
            outcome.exchanges += 1
        clock.sleep_until(start + hold_s)
    return outcome


def read_pads(
    robot: Robot,
    readings: int | None,
    period_s: float,
    on_reading: Callable[[int, float, np.ndarray], None] | None = None,
) -> BringUpOutcome:
    """Read the pads every ``period_s``, ``readings`` times, then straighten the robot.

    Args:
        robot: the robot (its ``hello`` done).
        readings: how many Q frames; None: until Ctrl-C or a fault.
        period_s: the time between two readings.
        on_reading: called with the reading's index, its time from the start (s) and the
            forces, (I,) newtons.
    """
    outcome = BringUpOutcome()
    clock = robot.clock
    start = clock.now_s()
    with _ending_in_safe_posture(robot, outcome):
        while readings is None or outcome.exchanges < readings:
            clock.sleep_until(start + outcome.exchanges * period_s)
            force = np.asarray(robot.read_forces_n(), dtype=np.float64).reshape(-1)
            outcome.forces_n.append(force)
            if on_reading is not None:
                on_reading(outcome.exchanges, clock.now_s() - start, force)
            outcome.exchanges += 1
    return outcome


@contextlib.contextmanager
def _ending_in_safe_posture(robot: Robot, outcome: BringUpOutcome) -> Iterator[None]:
    """Run a bring-up's exchanges, then straighten the robot, whatever ended them.

    A fault or Ctrl-C is kept in ``outcome`` (``fault``, ``interrupt``) and the safe posture
    sent after it (``outcome.safe_posture`` says what became of it); any other error sends
    it too and goes on up.
    """
    try:
        yield
    except RobotFault as fault:
        outcome.fault = fault
    except KeyboardInterrupt as interrupt:
        outcome.interrupt = interrupt
    except Exception:
        safe_posture(robot, None)
        raise
    outcome.safe_posture = safe_posture(robot, outcome.fault)


def safe_posture(robot: Robot, fault: RobotFault | None) -> str:
    """Send the safe posture (up to ``SAFE_POSTURE_ATTEMPTS`` times); what became of it."""
    return send_safe_posture(robot, fault)
