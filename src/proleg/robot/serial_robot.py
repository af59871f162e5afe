"""``Robot`` on a serial line (pyserial), speaking ``wire_protocol`` to a microcontroller.

Each control step is two exchanges, each one host frame and the robot's one-line reply
with the same seq: Q → F (the pad forces), then T → A (the joint targets). A reply that
does not come within ``timeout_s``, that is malformed, fails its CRC, answers another seq,
or is an E frame raises ``RobotFault`` (the caller commands the safe posture and stops);
so does a port that vanishes (a USB adapter pulled out). pyserial is imported here only,
when a ``SerialRobot`` is made: ``pip install "proleg[robot]"``.

On the line, at 115200 baud (8N1: 11 520 bytes/s), a step of 7 pads and 6 joints is at most
190 bytes (Q 18, F 71, T 72, A 29), 16.5 ms of the 50 ms control period; 57600 baud still
fits (33 ms).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from proleg.robot import wire_protocol as wire
from proleg.robot.interface import Clock, MonotonicClock, RobotFault, as_targets

#: The default line speed (bits per second).
DEFAULT_BAUD = 115200
#: The default time a reply may take (seconds): five control periods.
DEFAULT_TIMEOUT_S = 0.25
#: How many late replies to earlier frames the safe posture's exchange skips.
STALE_REPLIES = 4
#: The line of advice when pyserial is missing.
INSTALL_HINT = 'pyserial is not installed: pip install "proleg[robot]"'


class MissingPyserial(ImportError):
    """pyserial is not installed (``INSTALL_HINT``)."""


class PortUnavailable(OSError):
    """The port cannot be opened (no such device, no permission, busy)."""


class SerialRobot:
    """The robot on the other end of a serial port.

    Args:
        port: a device (``/dev/ttyUSB0``, ``COM3``) or a pyserial URL (``socket://host:port``).
        baud: bits per second.
        timeout_s: the longest wait for one reply line (and for one write).
        clock: what paces the control steps (default: the wall clock).

    Attributes:
        n_joints, n_pads: what the robot reported in its I frame (``hello``).
        robot_time_ms: the robot's clock in its last F or A frame, or None.

    Raises:
        MissingPyserial: pyserial is not installed.
        PortUnavailable: the port cannot be opened.
    """

    def __init__(
        self,
        port: str,
        baud: int = DEFAULT_BAUD,
        timeout_s: float = DEFAULT_TIMEOUT_S,
        clock: Clock | None = None,
    ) -> None:
        try:
            import serial
        except ImportError:
            raise MissingPyserial(INSTALL_HINT) from None
        self._serial = serial
        self.port_name = port
        self.timeout_s = float(timeout_s)
        self.clock = clock if clock is not None else MonotonicClock()
        try:
            self._port = serial.serial_for_url(
                port, baudrate=int(baud), timeout=self.timeout_s, write_timeout=self.timeout_s
            )
        except (serial.SerialException, OSError, ValueError) as error:
            raise PortUnavailable(f"cannot open {port}: {_reason(error)}") from None
        self._seq = 0
        self.n_joints = 0
        self.n_pads = 0
        self.robot_time_ms: int | None = None

    def hello(self) -> tuple[int, int]:
        """H → I: the robot's joints and pads, (n_joints, n_pads); stray input dropped first."""
        self._port.reset_input_buffer()
        reply = self._exchange("H", wire.hello, "I")
        self.n_joints, self.n_pads = wire.parse_identity(reply)
        return self.n_joints, self.n_pads

    def read_forces_n(self) -> np.ndarray:
        """Q → F: the pad forces R now, (1, I) newtons (1 mN resolution)."""
        reply = self._exchange("Q", wire.query, "F")
        self.robot_time_ms, force = self._parse(wire.parse_forces, reply, self.n_pads)
        return force

    def write_targets_rad(self, target_rad: np.ndarray) -> None:
        """T → A: the joint targets φ, (1, J) or (J,) radians (1 µrad resolution, ±π/2)."""
        target = as_targets(target_rad, self.n_joints)
        try:
            wire.targets(0, target)
        except ValueError as error:
            raise RobotFault("out_of_range", f"not sent: {error}") from None
        reply = self._exchange("T", lambda seq: wire.targets(seq, target), "A")
        self.robot_time_ms = self._parse(wire.parse_done, reply)

    def command_safe_posture(self) -> None:
        """S → A: every joint to 0 rad.

        Input left over from a fault is dropped first, and late replies to earlier frames
        (up to ``STALE_REPLIES``) are skipped while the A of the S frame is awaited.
        """
        try:
            self._port.reset_input_buffer()
        except (self._serial.SerialException, OSError) as error:
            raise RobotFault("port_lost", f"{self.port_name} vanished: {_reason(error)}") from None
        reply = self._exchange("S", wire.safe_posture, "A", stale=STALE_REPLIES)
        self.robot_time_ms = self._parse(wire.parse_done, reply)

    def close(self) -> None:
        """Close the port (a port that has vanished too)."""
        try:
            self._port.close()
        except (self._serial.SerialException, OSError):
            pass

    # -- one exchange ---------------------------------------------------------------------------
    def _exchange(
        self,
        kind: str,
        make_frame: Callable[[int], bytes],
        expected_kind: str,
        stale: int = 0,
    ) -> wire.Frame:
        """Send the ``kind`` frame ``make_frame(seq)``; the robot's reply of ``expected_kind``.

        Args:
            kind: the kind sent (for messages).
            make_frame: the frame's line for a seq.
            expected_kind: the reply's kind.
            stale: how many well-formed replies with another seq to skip.

        Raises:
            RobotFault: timeout, port_lost, malformed, checksum or robot_error.
        """
        seq = self._seq
        self._seq = wire.next_seq(seq)
        what = f"{kind} frame {seq}"
        self._io(what, lambda: self._port.write(make_frame(seq)))
        while True:
            reply = self._io(what, lambda: self._port.read_until(b"\n", wire.MAX_FRAME_BYTES + 1))
            if not reply.endswith(b"\n") and len(reply) <= wire.MAX_FRAME_BYTES:
                partial = f" (only {reply[:40]!r} came)" if reply else ""
                raise RobotFault(
                    "timeout", f"no reply to {what} within {self.timeout_s:g} s{partial}"
                )
            try:
                frame = wire.decode_frame(reply)
            except wire.ChecksumMismatch as error:
                raise RobotFault("checksum", f"reply to {what}: {error}") from None
            except wire.MalformedFrame as error:
                raise RobotFault("malformed", f"reply to {what}: {error}") from None
            if frame.kind == "E":
                raise RobotFault(
                    "robot_error",
                    f"the robot refused {what}: {self._parse(wire.parse_error, frame)}",
                )
            if frame.seq != seq and stale > 0:
                stale -= 1
                continue
            if frame.seq != seq or frame.kind != expected_kind:
                raise RobotFault(
                    "malformed",
                    f"reply to {what} is {frame.kind} frame {frame.seq}, expected "
                    f"{expected_kind} frame {seq}",
                )
            return frame

    def _io(self, what: str, operation: Callable[[], Any]) -> Any:
        """``operation()`` on the port, its failures as ``RobotFault`` (timeout, port_lost)."""
        serial = self._serial
        try:
            return operation()
        except serial.SerialTimeoutException:
            raise RobotFault(
                "timeout", f"{what}: the line did not take it within {self.timeout_s:g} s"
            ) from None
        except (serial.SerialException, OSError) as error:
            raise RobotFault("port_lost", f"{self.port_name} vanished: {_reason(error)}") from None

    @staticmethod
    def _parse(parser, frame: wire.Frame, *args):
        """``parser(frame, *args)`` with a malformed frame as a ``RobotFault``."""
        try:
            return parser(frame, *args)
        except wire.MalformedFrame as error:
            raise RobotFault("malformed", f"reply {error}") from None


def _reason(error: BaseException) -> str:
    """An exception's message in one line."""
    text = getattr(error, "strerror", None) or str(error) or type(error).__name__
    return " ".join(str(text).split())
