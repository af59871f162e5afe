"""The sensor filter of the paper's Section III-B, eqs. 2-3.

It turns the raw force of each touch pad into a module state: 1 for "periodic touch",
0 for "loss of touch".
"""

from __future__ import annotations

import numpy as np

from proleg.control._checks import batch_array, positive


def instantaneous_contact(force_n: np.ndarray, threshold_n: float) -> np.ndarray:
    """Eq. 2: s = 1 where the raw pad force R exceeds the threshold Θ, else 0.

    Args:
        force_n: raw pad forces R, any shape.
        threshold_n: Θ in newtons.

    Returns:
        s as float64 zeros and ones, the shape of ``force_n``.
    """
    return (np.asarray(force_n) > threshold_n).astype(np.float64)


class SensorFilter:
    """Eqs. 2-3 for a batch of robots, each with ``n_modules`` touch pads.

    S_(i,t) = 1 if Σ_{t'=t-kT}^{t} s_(i,t') > 0 else 0: a module is in "periodic touch" while
    its pad touched at least once in the last kT+1 control steps (the current one included).

    The filter starts as "periodic touch": the window before the first step is taken to be
    full of ones, so S stays 1 for the first kT steps even without contact. The window is
    kept as the number of steps since the last contact, which gives the same S as the sum
    of eq. 3 (tested against it) at O(1) cost per step.

    Args:
        n_modules: number of touch pads per robot (I, the policy's inputs).
        threshold_n: Θ of eq. 2, in newtons.
        period_steps: T, the gait period in control steps: the nominal T of Table II
            (``controller.period_steps``), also where feedback changes the oscillators'
            frequency (the ``phase`` target, tegotae): the window stays kT control steps.
        k: the integer window length k >= 1 of eq. 3, in gait periods.
        batch_size: number of robots B.
    """

    def __init__(
        self, n_modules: int, threshold_n: float, period_steps: int, k: int, batch_size: int = 1
    ) -> None:
        if int(n_modules) < 1:
            raise ValueError(f"n_modules must be >= 1, got {n_modules}")
        if int(k) != k or k < 1:
            raise ValueError(f"k must be an integer >= 1, got {k}")
        if int(period_steps) != period_steps or period_steps <= 0:
            raise ValueError(f"period_steps must be an integer > 0, got {period_steps}")
        if int(batch_size) < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        if not np.isfinite(threshold_n) or threshold_n < 0:
            raise ValueError(f"threshold_n must be finite and >= 0, got {threshold_n}")
        positive("period_steps", period_steps)
        self.n_modules = int(n_modules)
        self.threshold_n = float(threshold_n)
        self.window_steps = int(k) * int(period_steps)
        self.batch_size = int(batch_size)
        self._steps_since_contact = np.zeros((self.batch_size, self.n_modules), dtype=np.int64)
        # the constants of ``update`` as 0-d arrays: a ufunc takes one ~3x faster than a
        # Python number on these (B, I) arrays (the same values, the same bits)
        self._threshold = np.array(self.threshold_n)
        self._window = np.array(self.window_steps, dtype=np.int64)
        self._one = np.array(1, dtype=np.int64)
        self.reset()

    def reset(self) -> None:
        """Start again as "periodic touch": the last contact was one step ago."""
        self._steps_since_contact[...] = 0

    def step(self, force_n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Filter one control step of raw pad forces.

        Args:
            force_n: R, shape (batch, n_modules), in newtons.

        Returns:
            (s, S): eq. 2's instantaneous contacts and eq. 3's module states, each
            float64 of shape (batch, n_modules).
        """
        return self.update(batch_array("force_n", force_n, self.n_modules, self.batch_size))

    def update(self, force_n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``step`` without the input check, for callers that checked ``force_n`` already."""
        touching = np.greater(force_n, self._threshold)  # eq. 2: Θ compared once, here
        since = self._steps_since_contact
        np.add(since, self._one, out=since)
        since[touching] = 0  # 0 where touching
        state = np.less_equal(since, self._window).astype(np.float64)
        return touching.astype(np.float64), state
