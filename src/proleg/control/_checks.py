"""Input checks shared by every layer's configuration: each names the offending parameter."""

from __future__ import annotations

import math

import numpy as np

# -- physical bounds of the configuration: generous but finite. A value beyond one is a typo
# (1e300 for 0.3), not an experiment: the world it would build is nothing the robot meets,
# and its simulation overflows or never ends. Each layer's section checks its keys against
# these (``bounded``), after its own checks of sign and kind.
#: The longest length of a robot part, the widest track and the highest terrain feature (m).
MAX_LENGTH_M = 100.0
#: The heaviest segment or pad (kg).
MAX_MASS_KG = 1000.0
#: The largest force: a pad's adhesion, the touch threshold (N).
MAX_FORCE_N = 1e5
#: The largest torque: a servo's limit, a joint's dry friction (N·m).
MAX_TORQUE_NM = 1e5
#: The stiffest servo gain (N·m/rad).
MAX_GAIN_NM_PER_RAD = 1e5
#: The largest servo or joint damping (N·m·s/rad).
MAX_DAMPING_NMS_PER_RAD = 1e5
#: The largest servo armature, reflected rotor inertia (kg·m²).
MAX_INERTIA_KGM2 = 1000.0
#: The largest sliding friction coefficient (rubber on rough ground is about 1).
MAX_FRICTION = 10.0
#: The longest physics timestep and control step (s).
MAX_TIMESTEP_S = 1.0
#: The longest time constant: a servo's command filter, a contact, the IMU filter (s).
MAX_TIME_CONSTANT_S = 100.0
#: The largest acceleration: gravity, the accelerometers' noise and bias (m/s²).
MAX_ACCELERATION_M_PER_S2 = 1000.0
#: The largest angular rate: the gyros' noise and bias (rad/s).
MAX_ANGULAR_RATE_RAD_PER_S = 1000.0


def bounded(
    name: str, value: float, low: float, high: float, unit: str = "", open_low: bool = False
) -> float:
    """Refuse a number outside ``[low, high]`` (``(low, high]`` if ``open_low``), naming both.

    Used after a key's own check of its lower side (whose message the tests know), so that
    what it adds is the physical upper bound: ``terrain.height_m must be in [0, 100] m,
    got 1e+300``. NaN and ±inf are refused too.

    Raises:
        ValueError: naming ``name`` and the range.
    """
    value = float(value)
    above = value > low if open_low else value >= low
    if not (math.isfinite(value) and above and value <= high):
        left = "(" if open_low else "["
        units = f" {unit}" if unit else ""
        raise ValueError(
            f"{name} must be in {left}{_plain(low)}, {_plain(high)}]{units}, got {_plain(value)}"
        )
    return value


def _plain(number: float) -> str:
    """A bound or value as written: 1000000 (not 1e+06), 0.005, 1e+300."""
    if math.isfinite(number) and number == int(number) and abs(number) < 1e9:
        return str(int(number))
    return f"{number:g}"


class MissingOptionalPackage(ImportError):
    """An optional package that a chosen option needs is missing; the message says how.

    The shell prints it in one line and exits with status 2.
    """


def positive(name: str, value: float) -> float:
    """Return ``value`` as a float if it is finite and > 0, else raise ``ValueError``."""
    value = float(value)
    if not np.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be > 0, got {value}")
    return value


def in_range(name: str, value: int, low: int, high: int) -> int:
    """Return ``value`` if ``low <= value <= high``, else raise ``ValueError`` naming ``name``."""
    if value < low:
        raise ValueError(f"{name} must be >= {low}, got {value}")
    if value > high:
        raise ValueError(f"{name} must be <= {high}, got {value}")
    return value


def all_finite(array: np.ndarray) -> bool:
    """Whether every entry of a float array is finite (no NaN, no ±inf).

    The sum first: one ufunc call, which NaN or ±inf makes non-finite, so a finite sum
    answers at once; only a non-finite sum (a non-finite entry, or finite entries whose
    sum overflows) runs the entrywise check. At B = 1 that is ~1 µs less a call than
    ``np.isfinite(array).all()``, which the controller pays several times a step. Such a
    sum warns (numpy's RuntimeWarning) where it overflows or meets +inf and -inf.
    """
    return math.isfinite(np.add.reduce(array, axis=None)) or bool(np.isfinite(array).all())


def batch_array(name: str, value: np.ndarray, width: int, batch: int | None = None) -> np.ndarray:
    """Return ``value`` as a float64 (batch, width) array of finite numbers.

    Args:
        name: the parameter's name, used in the error message.
        value: an array of shape (batch, width).
        width: the required length of the last axis.
        batch: the required batch size, or None for any.

    Raises:
        ValueError: if the shape is wrong or an entry is NaN or infinite.
    """
    array = np.asarray(value, dtype=np.float64)
    if (
        array.ndim != 2
        or array.shape[1] != width
        or (batch is not None and array.shape[0] != batch)
    ):
        want = f"({'batch' if batch is None else batch}, {width})"
        raise ValueError(f"{name} must have shape {want}, got {array.shape}")
    if not all_finite(array):
        raise ValueError(f"{name} contains NaN or infinite values")
    return array
