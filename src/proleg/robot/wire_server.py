"""The robot's side of ``wire_protocol``: answer each host frame on behalf of a ``Robot``.

This is what a microcontroller's firmware does (docs/hardware.md), written once in Python:
the simulated robot (``proleg robot-sim``, the tests) serves its MuJoCo world with it over a
pseudo-terminal. Every host line gets exactly one reply line with its seq::

    H → I (n_joints, n_pads)     Q → F (time_ms, forces)
    T → A (time_ms)              S → A (time_ms)
    a line it cannot use → E (code), and nothing moves

``answer`` is the pure part (one line in, one line out); ``serve`` runs it on a file
descriptor until told to stop or the other side hangs up.
"""

from __future__ import annotations

import errno
import os
import select
import threading
from collections.abc import Callable

from proleg.robot import wire_protocol as wire
from proleg.robot.interface import Clock, Robot


class RobotServer:
    """Answers ``wire_protocol`` frames with a robot's pads and servos.

    Args:
        robot: the robot served.
        on_hello: called at each H frame (the simulator starts a new episode there).
        clock: the clock of the frames' ``time_ms`` (default: the robot's).

    Attributes:
        frames: host frames answered, per kind (E replies under "E").
    """

    def __init__(
        self,
        robot: Robot,
        on_hello: Callable[[], None] | None = None,
        clock: Clock | None = None,
    ) -> None:
        self.robot = robot
        self.on_hello = on_hello
        self.clock = clock if clock is not None else robot.clock
        self.frames: dict[str, int] = {}

    def _time_ms(self) -> int:
        return int(round(self.clock.now_s() * 1000)) % (wire.MAX_TIME_MS + 1)

    def answer(self, line: bytes) -> bytes:
        """The reply to one host line (``wire_protocol``'s table of kinds)."""
        try:
            frame = wire.decode_frame(line)
        except wire.ChecksumMismatch:
            return self._refuse(0, 1)
        except wire.MalformedFrame as error:
            unknown = str(error).startswith("unknown frame kind")
            return self._refuse(0, 3 if unknown else 2)
        seq, kind = frame.seq, frame.kind
        if kind not in ("H", "Q", "T", "S"):
            return self._refuse(seq, 3)  # a robot's kind sent by the host
        if kind != "T" and frame.fields:
            return self._refuse(seq, 4)
        try:
            if kind == "T":
                target = wire.parse_targets(frame, self.robot.n_joints)
        except wire.MalformedFrame:
            return self._refuse(seq, 4)
        self.frames[kind] = self.frames.get(kind, 0) + 1
        try:
            if kind == "H":
                if self.on_hello is not None:
                    self.on_hello()
                return wire.identity(seq, self.robot.n_joints, self.robot.n_pads)
            if kind == "Q":
                return wire.forces(seq, self._time_ms(), self.robot.read_forces_n())
            if kind == "T":
                self.robot.write_targets_rad(target)
            else:
                self.robot.command_safe_posture()
            return wire.done(seq, self._time_ms())
        except Exception:  # noqa: BLE001  (the robot failed: say so on the line, keep serving)
            return self._refuse(seq, 5)

    def _refuse(self, seq: int, code: int) -> bytes:
        self.frames["E"] = self.frames.get("E", 0) + 1
        return wire.error(seq, code)

    def serve(
        self,
        fd: int,
        stop: threading.Event | None = None,
        reply_hook: Callable[[int, bytes], bytes | None] | None = None,
    ) -> None:
        """Answer the lines read from ``fd`` (a pseudo-terminal's master, a socket's fd).

        Args:
            fd: read from and written to.
            stop: ends the loop when set (checked every 50 ms).
            reply_hook: called with the count of lines answered so far and each reply; it
                returns the bytes to send instead (None: send nothing). For fault
                injection in tests.

        Returns when ``stop`` is set or the other side hangs up (EOF or EIO).
        """
        buffer = b""
        answered = 0
        while stop is None or not stop.is_set():
            ready, _, _ = select.select([fd], [], [], 0.05)
            if not ready:
                continue
            try:
                chunk = os.read(fd, 4096)
            except OSError as error:
                if error.errno == errno.EIO:  # a pseudo-terminal whose other end closed
                    return
                raise
            if not chunk:
                return
            buffer += chunk
            while b"\n" in buffer:
                line, buffer = buffer.split(b"\n", 1)
                reply = self.answer(line + b"\n")
                if reply_hook is not None:
                    reply = reply_hook(answered, reply)
                answered += 1
                if reply:
                    os.write(fd, reply)
            if len(buffer) > wire.MAX_FRAME_BYTES:  # no line end in sight: drop it, say so
                buffer = b""
                os.write(fd, self._refuse(0, 2))


def open_pseudo_terminal() -> tuple[int, int, str]:
    """A pseudo-terminal pair in raw mode: (master fd, slave fd, the slave's path).

    ``proleg robot-sim`` serves a robot on its master end (POSIX only).
    """
    import tty  # POSIX only (termios)

    master, slave = os.openpty()
    tty.setraw(slave)
    return master, slave, os.ttyname(slave)
