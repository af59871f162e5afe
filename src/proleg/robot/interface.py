"""What the controller needs of a robot, real or simulated: pad forces in, joint targets out.

One control step of Fig. 1 on any robot::

    R_t = robot.read_forces_n()        # (1, I) newtons, pad 1 (head) first
    φ_t = controller.step(R_t)         # eqs. 1-8, (1, J) radians
    robot.write_targets_rad(φ_t)       # the servos follow; the world moves for one step

and at the end, or at any fault, ``robot.command_safe_posture()``: every joint to 0 rad,
the straight body. ``SerialRobot`` is this protocol on a serial line (``wire_protocol``),
``proleg.world.simulated_robot.SimulatedRobot`` on the MuJoCo world (one control step of
physics per ``write_targets_rad``). A robot's ``clock`` paces the steps: the wall clock for
hardware, a simulated one that never sleeps for a fast test.
"""

from __future__ import annotations

import time
from typing import Protocol, runtime_checkable

import numpy as np

#: The kinds of fault a robot raises, in the order ``proleg drive`` reports them.
#: ``out_of_range``: the controller asked for a target beyond what the line carries (±90°);
#: it is not sent.
FAULT_KINDS = ("malformed", "checksum", "timeout", "port_lost", "robot_error", "out_of_range")


class RobotFault(RuntimeError):
    """The robot or its line failed; ``kind`` is one of ``FAULT_KINDS``.

    Args:
        kind: what failed (``FAULT_KINDS``).
        message: one line saying what happened.
    """

    def __init__(self, kind: str, message: str) -> None:
        if kind not in FAULT_KINDS:
            raise ValueError(f"unknown fault kind {kind!r} (known: {', '.join(FAULT_KINDS)})")
        super().__init__(message)
        self.kind = kind


class Clock(Protocol):
    """Time for pacing the control steps, in seconds from an arbitrary origin."""

    def now_s(self) -> float:
        """The time now."""

    def sleep_until(self, time_s: float) -> None:
        """Return at ``time_s`` (at once when it has passed)."""


class MonotonicClock:
    """The wall clock (``time.monotonic``): real time, for hardware."""

    def now_s(self) -> float:
        """``time.monotonic()``."""
        return time.monotonic()

    def sleep_until(self, time_s: float) -> None:
        """Sleep until ``time_s`` (no busy waiting: the OS's scheduling is the jitter)."""
        delay = time_s - time.monotonic()
        if delay > 0:
            time.sleep(delay)


class SimulatedClock:
    """A clock that jumps instead of sleeping: steps at the control rate without waiting.

    Args:
        start_s: the time at the start.
    """

    def __init__(self, start_s: float = 0.0) -> None:
        self.time_s = float(start_s)

    def now_s(self) -> float:
        """The simulated time."""
        return self.time_s

    def sleep_until(self, time_s: float) -> None:
        """Jump to ``time_s`` (never back)."""
        self.time_s = max(self.time_s, float(time_s))


@runtime_checkable
class Robot(Protocol):
    """A robot of ``n_joints`` servos and ``n_pads`` touch pads, one control step at a time.

    Attributes:
        n_joints: J.
        n_pads: I.
        clock: what paces its control steps.
    """

    n_joints: int
    n_pads: int
    clock: Clock

    def read_forces_n(self) -> np.ndarray:
        """The raw pad forces R now, (1, I) newtons.

        Raises:
            RobotFault: the robot did not answer, or answered nonsense.
        """

    def write_targets_rad(self, target_rad: np.ndarray) -> None:
        """Command the joint targets φ, (1, J) or (J,) radians, within ±π/2.

        Raises:
            RobotFault: as ``read_forces_n``.
        """

    def command_safe_posture(self) -> None:
        """Every joint to 0 rad (the straight body), as after the last step or a fault.

        Raises:
            RobotFault: the command was not acknowledged.
        """

    def close(self) -> None:
        """Release the line (the robot holds its last command)."""


def as_targets(target_rad: np.ndarray, n_joints: int) -> np.ndarray:
    """``target_rad`` as a (J,) float64 array, (J,) or (1, J) accepted.

    Raises:
        ValueError: another shape.
    """
    target = np.asarray(target_rad, dtype=np.float64)
    if target.shape not in ((n_joints,), (1, n_joints)):
        raise ValueError(
            f"joint targets must have shape ({n_joints},) or (1, {n_joints}), got {target.shape}"
        )
    return target.reshape(n_joints)
