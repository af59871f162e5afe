"""The sinusoidal generator of the paper's Section III-A, eq. 1.

Joint 1 is the head joint (between the head segment and the one behind it); joint n is
the tail joint. With a positive phase difference θ, joint i+1 reaches each phase
θ·T/(2π) steps before joint i, so the bending wave runs from the tail to the head and the
robot moves head first (measured in ``docs/physics.md``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from proleg.control._checks import batch_array, positive

#: The longest period (control steps) whose oscillation ``SinusoidalGenerator.step`` keeps
#: per residue (T rows of n values); a longer one is computed every step.
MAX_CACHED_PERIOD = 10_000


@dataclass(frozen=True)
class SinusoidalGenerator:
    """One sinusoidal generator per joint (eq. 1).

    φ_(i,t) = A_i · sin(2π t / T_i + i θ) + Ω_(i,t),  i = 1..n, integer control step t.

    Attributes:
        amplitude_rad: A_i per joint, shape (n,).
        period_steps: T_i per joint in control steps, shape (n,).
        phase_difference_rad: θ, the phase lag between neighbouring joints.
    """

    amplitude_rad: np.ndarray
    period_steps: np.ndarray
    phase_difference_rad: float

    def __post_init__(self) -> None:
        amplitude = np.atleast_1d(np.asarray(self.amplitude_rad, dtype=np.float64))
        period = np.broadcast_to(
            np.asarray(self.period_steps, dtype=np.float64), amplitude.shape
        ).copy()
        if amplitude.ndim != 1 or not np.all(np.isfinite(amplitude)) or np.any(amplitude < 0):
            raise ValueError(f"amplitude_rad must be finite and >= 0 per joint, got {amplitude}")
        if not np.all(np.isfinite(period)) or np.any(period <= 0):
            raise ValueError(f"period_steps must be > 0, got {period}")
        if not np.isfinite(self.phase_difference_rad):
            raise ValueError(
                f"phase_difference_rad must be finite, got {self.phase_difference_rad}"
            )
        amplitude.flags.writeable = False
        period.flags.writeable = False
        object.__setattr__(self, "amplitude_rad", amplitude)
        object.__setattr__(self, "period_steps", period)
        # eq. 1's 2π/T_i and i·θ, i = 1..n, computed once
        object.__setattr__(self, "_angular_rate", 2.0 * np.pi / period)
        joint_number = np.arange(1, amplitude.shape[0] + 1)
        object.__setattr__(self, "_joint_phase", joint_number * float(self.phase_difference_rad))
        # ``step``'s oscillation per residue t mod T, filled as met (``_period``: T where
        # every joint has the same whole period of at most ``MAX_CACHED_PERIOD`` steps)
        same = bool(np.all(period == period[0])) and float(period[0]).is_integer()
        cached = same and period[0] <= MAX_CACHED_PERIOD
        object.__setattr__(self, "_period", int(period[0]) if cached else 0)
        object.__setattr__(self, "_steps", {})

    @classmethod
    def uniform(
        cls, n_joints: int, amplitude_deg: float, period_steps: float, phase_difference_deg: float
    ) -> SinusoidalGenerator:
        """The same amplitude and period on every joint, given in degrees (Table II)."""
        if int(n_joints) < 1:
            raise ValueError(f"n_joints must be >= 1, got {n_joints}")
        positive("period_steps", period_steps)
        return cls(
            amplitude_rad=np.full(int(n_joints), np.deg2rad(amplitude_deg)),
            period_steps=np.full(int(n_joints), float(period_steps)),
            phase_difference_rad=float(np.deg2rad(phase_difference_deg)),
        )

    @property
    def n_joints(self) -> int:
        """Number of joints n."""
        return int(self.amplitude_rad.shape[0])

    def reset(self) -> None:
        """The ``Generator`` interface: nothing to reset, eq. 1 is a function of t alone."""

    def step(self, t: int) -> np.ndarray:
        """The ``Generator`` interface: ``oscillation_rad(t)`` as (1, n), for any batch.

        Read-only. Where every joint has the same whole period T, the value at t is that
        at t mod T to the last bit (the phase is ``np.fmod(t, T)``, exact), so it is
        computed once per residue and kept: one dictionary look-up a step instead of five
        ufunc calls.
        """
        if not self._period:
            return self.oscillation_rad(t)[None, :]
        residue = t % self._period
        value = self._steps.get(residue)
        if value is None:
            value = self.oscillation_rad(residue)[None, :]
            value.flags.writeable = False
            self._steps[residue] = value
        return value

    def _phase_rad(self, step: int) -> np.ndarray:
        """2π (t mod T_i)/T_i, shape (n,): eq. 1's phase with t reduced mod T_i.

        The reduction is exact (``np.fmod`` of an integer step), so the sine's argument
        stays below 2π + nθ at any t, as in the C export; without it the argument's rounding
        grows with t (9e-12 rad at 10^6 steps).
        """
        return np.fmod(float(step), self.period_steps) * self._angular_rate

    def oscillation_rad(self, step: int) -> np.ndarray:
        """The sine part A_i sin(2π t/T_i + i θ) of eq. 1 at control step t, shape (n,)."""
        return self.amplitude_rad * np.sin(self._phase_rad(step) + self._joint_phase)

    def shifted_oscillation_rad(self, step: int, lag_shift_rad: np.ndarray) -> np.ndarray:
        """Eq. 1's sine with the neighbour lags shifted, (B, n) (``phase_difference``).

        A_i sin(2π t/T_i + i θ + ψ_i), ψ_i = Σ_(k<i) Δ_k: the lag between joints i and
        i+1 is θ + Δ_i (i = 1..n-1); joint 1 keeps eq. 1's phase.

        Args:
            step: the control step t.
            lag_shift_rad: Δ, (B, n - 1), radians.
        """
        shift = np.cumsum(lag_shift_rad, axis=1)
        psi = np.concatenate((np.zeros((shift.shape[0], 1)), shift), axis=1)
        return self.amplitude_rad * np.sin(self._phase_rad(step) + self._joint_phase + psi)

    def joint_angles_rad(self, step: int, offset_rad: np.ndarray) -> np.ndarray:
        """Eq. 1: the desired joint angles φ at control step t.

        Args:
            step: the control step t (an integer, the same for the whole batch).
            offset_rad: Ω, shape (batch, n).

        Returns:
            φ, shape (batch, n).
        """
        offset = batch_array("offset_rad", offset_rad, self.n_joints)
        return self.oscillation_rad(step)[None, :] + offset
