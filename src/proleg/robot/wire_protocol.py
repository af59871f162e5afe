r"""The wire protocol between ``proleg drive`` and a robot: ASCII lines, versioned, CRC-checked.

Pure functions, no I/O: ``SerialRobot`` (host side) and ``RobotServer`` (robot side, what a
microcontroller's firmware does) both speak through them. Protocol ``PL1``, one frame a line::

    $PL1,<seq>,<kind>[,<field>...]*<CRC>\n

- ``$`` starts a frame; ``PL1`` names the protocol and its version (1). A frame of another
  version is refused (``MalformedFrame``), never guessed at.
- ``seq``: the host's sequence number, 0..65535, one more per host frame (65535 → 0); the
  robot's reply carries the seq of the host frame it answers.
- ``kind``: one upper-case letter (``KINDS``); its fields are signed decimal integers in
  canonical form (no sign on positive values, no leading zeros, no ``-0``), each within the
  limits of its kind (below).
- ``CRC``: CRC-16/CCITT-FALSE (polynomial 0x1021, initial value 0xFFFF, no reflection, no
  final XOR) of every byte between ``$`` and ``*``, as 4 upper-case hexadecimal digits. It
  detects every corruption of up to 16 consecutive bits (any one changed byte, two swapped
  neighbours) and every odd number of flipped bits; other damage passes with probability
  2^-16 per frame.
- ``\n`` ends the frame; a ``\r`` before it is accepted (Arduino's ``println``) and never
  sent. A frame is at most ``MAX_FRAME_BYTES`` (256) bytes with its line end.

Kinds (host: ``proleg drive``; robot: the microcontroller), units in the field names::

    H  host   (none)                          hello; the robot answers I
    I  robot  n_joints, n_pads (1..16 each)   the robot's joints J and pads I
    Q  host   (none)                          query the pads; the robot answers F
    F  robot  time_ms, force_mn x I           pad forces now, pad 1 (head) first
    T  host   target_urad x J                 joint targets; the robot answers A
    S  host   (none)                          safe posture: every joint to 0 rad; answers A
    A  robot  time_ms                         done (the targets are being applied)
    E  robot  code                            the frame could not be used (``ERROR_CODES``)

- ``time_ms``: the robot's own clock in milliseconds, 0..2^32 - 1 (it wraps), for the log.
- ``force_mn``: a pad's force in millinewtons, 0..65535 (an ADC of 16 bits at 1 mN; a
  force sensor saturates there: 65.5 N, far above eq. 2's threshold Θ = 0.5 N, so the
  controller is the same).
- ``target_urad``: a joint's target angle φ of eq. 1 in microradians, -1570796..1570796
  (±π/2, an RC servo's ±90°), joint 1 (head) first.
- ``code`` of E: 1 checksum, 2 malformed, 3 unknown kind, 4 wrong number of fields or a
  value out of range, 5 the robot failed (its seq: the frame's, when it could be read, else 0).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

#: The protocol's name and version, the first field of every frame.
PROTOCOL = "PL1"
#: The longest frame, its line end included.
MAX_FRAME_BYTES = 256
#: Sequence numbers run 0..SEQ_MODULUS - 1 and wrap.
SEQ_MODULUS = 65536
#: The most joints or pads a robot may report (so that every frame fits MAX_FRAME_BYTES).
MAX_CHANNELS = 16
#: The limits of the fields.
MAX_FORCE_MN = 65535
MAX_TARGET_URAD = 1_570_796
MAX_TIME_MS = 2**32 - 1
#: Force units per newton and target units per radian (a value on the line is the
#: physical one times this, rounded; decoded, the integer divided by it).
MN_PER_NEWTON = 1000.0
URAD_PER_RAD = 1e6

#: kind → (who sends it, what it is).
KINDS = {
    "H": ("host", "hello; the robot answers I"),
    "I": ("robot", "n_joints, n_pads"),
    "Q": ("host", "query the pads; the robot answers F"),
    "F": ("robot", "time_ms, then one force_mn per pad"),
    "T": ("host", "one target_urad per joint; the robot answers A"),
    "S": ("host", "safe posture (every joint to 0 rad); the robot answers A"),
    "A": ("robot", "time_ms: the command is being applied"),
    "E": ("robot", "code: the frame could not be used"),
}
#: E's codes.
ERROR_CODES = {
    1: "checksum error",
    2: "malformed frame",
    3: "unknown kind",
    4: "wrong number of fields or a value out of range",
    5: "the robot failed",
}

_INTEGER = re.compile(r"-?(0|[1-9][0-9]*)\Z")
_SEQ = re.compile(r"(0|[1-9][0-9]{0,4})\Z")
_CRC = re.compile(r"[0-9A-F]{4}\Z")


class FrameError(ValueError):
    """A line that is not a usable frame; the message says why in one line."""


class MalformedFrame(FrameError):
    """Not a ``PL1`` frame: syntax, version, length, kind, field count or a value's range."""


class ChecksumMismatch(FrameError):
    """A well-formed frame whose CRC does not match its content."""


@dataclass(frozen=True)
class Frame:
    """One frame: its sequence number, its kind and its integer fields.

    Attributes:
        seq: 0..65535.
        kind: one of ``KINDS``.
        fields: the integer fields, in order.
    """

    seq: int
    kind: str
    fields: tuple[int, ...] = ()


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE of ``data``, bit by bit as a microcontroller without a table does it.

    Polynomial 0x1021, initial value 0xFFFF, no reflection, no final XOR; its check value
    ``crc16(b"123456789")`` is 0x29B1.
    """
    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else crc << 1
            crc &= 0xFFFF
    return crc


def encode_frame(frame: Frame) -> bytes:
    r"""The line of ``frame``: ``$PL1,<seq>,<kind>,<fields>*<CRC>\n``.

    Raises:
        ValueError: a seq outside 0..65535, an unknown kind, or a frame too long.
    """
    if not 0 <= frame.seq < SEQ_MODULUS:
        raise ValueError(f"seq must be in 0..{SEQ_MODULUS - 1}, got {frame.seq}")
    if frame.kind not in KINDS:
        raise ValueError(f"unknown frame kind {frame.kind!r} (known: {''.join(KINDS)})")
    body = ",".join(
        [PROTOCOL, str(int(frame.seq)), frame.kind, *(str(int(v)) for v in frame.fields)]
    )
    line = f"${body}*{crc16(body.encode('ascii')):04X}\n".encode("ascii")
    if len(line) > MAX_FRAME_BYTES:
        raise ValueError(f"a frame of {len(line)} bytes, more than {MAX_FRAME_BYTES}")
    return line


def decode_frame(line: bytes) -> Frame:
    r"""The frame of one line (with its ``\n``; a ``\r`` before it is accepted).

    The checks, in order: the length, the line end, ASCII, ``$``, one ``*`` and a CRC of 4
    upper-case hex digits, the CRC itself, then the protocol version, the seq, the kind
    and canonical integer fields. Field counts and ranges are the kind's parser's
    (``parse_identity``, ``parse_forces``, ...).

    Raises:
        ChecksumMismatch: the CRC does not match.
        MalformedFrame: anything else.
    """
    if len(line) > MAX_FRAME_BYTES:
        raise MalformedFrame(f"a line of {len(line)} bytes, more than {MAX_FRAME_BYTES}")
    if not line.endswith(b"\n"):
        raise MalformedFrame(f"no line end: {_show(line)}")
    text_bytes = line[:-2] if line.endswith(b"\r\n") else line[:-1]
    try:
        text = text_bytes.decode("ascii")
    except UnicodeDecodeError:
        raise MalformedFrame(f"not ASCII: {_show(line)}") from None
    if not text.startswith("$") or text.count("*") != 1 or not text.isprintable():
        raise MalformedFrame(f"not a frame ('$...*CRC'): {_show(line)}")
    body, crc_text = text[1:].split("*")
    if not _CRC.match(crc_text):
        raise MalformedFrame(f"no CRC of 4 upper-case hex digits after '*': {_show(line)}")
    computed = crc16(body.encode("ascii"))
    if int(crc_text, 16) != computed:
        raise ChecksumMismatch(f"CRC {crc_text} but the content's is {computed:04X}: {_show(line)}")
    parts = body.split(",")
    if parts[0] != PROTOCOL:
        raise MalformedFrame(f"protocol {parts[0][:8]!r}, this proleg speaks {PROTOCOL}")
    if len(parts) < 3 or not _SEQ.match(parts[1]) or int(parts[1]) >= SEQ_MODULUS:
        raise MalformedFrame(f"no seq in 0..{SEQ_MODULUS - 1}: {_show(line)}")
    kind = parts[2]
    if kind not in KINDS:
        raise MalformedFrame(f"unknown frame kind {kind[:8]!r}: {_show(line)}")
    fields = parts[3:]
    bad = [f for f in fields if not _INTEGER.match(f) or f == "-0"]
    if bad:
        raise MalformedFrame(f"field {bad[0][:12]!r} is not an integer: {_show(line)}")
    return Frame(int(parts[1]), kind, tuple(int(f) for f in fields))


def next_seq(seq: int) -> int:
    """The seq after ``seq`` (65535 → 0)."""
    return (seq + 1) % SEQ_MODULUS


# -- the frames of each kind --------------------------------------------------------------------
def hello(seq: int) -> bytes:
    """H: the host's first frame; the robot answers ``identity``."""
    return encode_frame(Frame(seq, "H"))


def identity(seq: int, n_joints: int, n_pads: int) -> bytes:
    """I: the robot's joints and pads, in answer to H."""
    for name, n in (("n_joints", n_joints), ("n_pads", n_pads)):
        if not 1 <= n <= MAX_CHANNELS:
            raise ValueError(f"{name} must be in 1..{MAX_CHANNELS}, got {n}")
    return encode_frame(Frame(seq, "I", (n_joints, n_pads)))


def query(seq: int) -> bytes:
    """Q: ask for the pad forces; the robot answers ``forces``."""
    return encode_frame(Frame(seq, "Q"))


def forces(seq: int, time_ms: int, force_n: np.ndarray) -> bytes:
    """F: pad forces R (I,) in newtons, rounded to mN and saturated at 0..65.535 N.

    Args:
        seq: the seq of the Q frame answered.
        time_ms: the robot's clock (taken modulo 2^32).
        force_n: raw pad forces, pad 1 first, shape (I,) or (1, I).

    Raises:
        ValueError: a force that is NaN, or more than ``MAX_CHANNELS`` pads.
    """
    force = np.asarray(force_n, dtype=np.float64).reshape(-1)
    if np.isnan(force).any():
        raise ValueError("a pad force is NaN")
    if not 1 <= force.size <= MAX_CHANNELS:
        raise ValueError(f"{force.size} pads: must be 1..{MAX_CHANNELS}")
    millinewton = np.clip(np.rint(force * MN_PER_NEWTON), 0, MAX_FORCE_MN).astype(np.int64)
    return encode_frame(Frame(seq, "F", (int(time_ms) % (MAX_TIME_MS + 1), *millinewton.tolist())))


def targets(seq: int, target_rad: np.ndarray) -> bytes:
    """T: joint targets φ (J,) in radians, rounded to µrad.

    Raises:
        ValueError: a target that is not finite or beyond ±π/2, or more than
            ``MAX_CHANNELS`` joints.
    """
    target = np.asarray(target_rad, dtype=np.float64).reshape(-1)
    if not 1 <= target.size <= MAX_CHANNELS:
        raise ValueError(f"{target.size} joints: must be 1..{MAX_CHANNELS}")
    microrad = np.rint(target * URAD_PER_RAD)
    if not np.isfinite(target).all() or (np.abs(microrad) > MAX_TARGET_URAD).any():
        raise ValueError(
            f"joint targets must be finite and within ±{MAX_TARGET_URAD} µrad (±90°), got "
            f"{np.round(np.degrees(target), 3).tolist()} degrees"
        )
    return encode_frame(Frame(seq, "T", tuple(int(v) for v in microrad)))


def safe_posture(seq: int) -> bytes:
    """S: every joint to 0 rad (the straight body); the robot answers ``done``."""
    return encode_frame(Frame(seq, "S"))


def done(seq: int, time_ms: int) -> bytes:
    """A: the robot applies the T or S frame ``seq``."""
    return encode_frame(Frame(seq, "A", (int(time_ms) % (MAX_TIME_MS + 1),)))


def error(seq: int, code: int) -> bytes:
    """E: the robot could not use frame ``seq`` (``ERROR_CODES``)."""
    if code not in ERROR_CODES:
        raise ValueError(f"unknown error code {code} (known: {sorted(ERROR_CODES)})")
    return encode_frame(Frame(seq, "E", (code,)))


def _count(frame: Frame, n: int) -> tuple[int, ...]:
    if len(frame.fields) != n:
        raise MalformedFrame(
            f"a {frame.kind} frame with {len(frame.fields)} fields, expected {n} (seq {frame.seq})"
        )
    return frame.fields


def _within(frame: Frame, name: str, values: tuple[int, ...], low: int, high: int) -> None:
    wrong = [v for v in values if not low <= v <= high]
    if wrong:
        raise MalformedFrame(
            f"{frame.kind} frame {frame.seq}: {name} {wrong[0]} outside {low}..{high}"
        )


def parse_identity(frame: Frame) -> tuple[int, int]:
    """(n_joints, n_pads) of an I frame."""
    n_joints, n_pads = _count(frame, 2)
    _within(frame, "a count", (n_joints, n_pads), 1, MAX_CHANNELS)
    return n_joints, n_pads


def parse_forces(frame: Frame, n_pads: int) -> tuple[int, np.ndarray]:
    """(time_ms, pad forces R in newtons, shape (1, I)) of an F frame of ``n_pads`` pads."""
    fields = _count(frame, 1 + n_pads)
    _within(frame, "time_ms", fields[:1], 0, MAX_TIME_MS)
    _within(frame, "force_mn", fields[1:], 0, MAX_FORCE_MN)
    return fields[0], np.array(fields[1:], dtype=np.float64)[None, :] / MN_PER_NEWTON


def parse_targets(frame: Frame, n_joints: int) -> np.ndarray:
    """Joint targets φ in radians, shape (1, J), of a T frame of ``n_joints`` joints."""
    fields = _count(frame, n_joints)
    _within(frame, "target_urad", fields, -MAX_TARGET_URAD, MAX_TARGET_URAD)
    return np.array(fields, dtype=np.float64)[None, :] / URAD_PER_RAD


def parse_done(frame: Frame) -> int:
    """time_ms of an A frame."""
    fields = _count(frame, 1)
    _within(frame, "time_ms", fields, 0, MAX_TIME_MS)
    return fields[0]


def parse_error(frame: Frame) -> str:
    """What an E frame says, in words."""
    (code,) = _count(frame, 1)
    return ERROR_CODES.get(code, f"unknown error code {code}")


def quantised_targets_rad(target_rad: np.ndarray) -> np.ndarray:
    """The targets as a robot receives them: rounded to whole µrad (what T carries)."""
    return np.rint(np.asarray(target_rad, dtype=np.float64) * URAD_PER_RAD) / URAD_PER_RAD


def quantised_forces_n(force_n: np.ndarray) -> np.ndarray:
    """The forces as the host receives them: whole mN, saturated at 0..65.535 N (F's)."""
    millinewton = np.clip(
        np.rint(np.asarray(force_n, dtype=np.float64) * MN_PER_NEWTON), 0, MAX_FORCE_MN
    )
    return millinewton / MN_PER_NEWTON


def _show(line: bytes) -> str:
    """A line for an error message: at most 40 bytes, escapes for the unprintable."""
    shown = repr(line[:40])
    return shown + ("..." if len(line) > 40 else "")
