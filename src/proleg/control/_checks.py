"""Input checks shared by every layer's configuration: each names the offending parameter."""

from __future__ import annotations

import math

import numpy as np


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
