"""The behaviour adapter of the paper's Section III-C, eq. 4.

τ dΩ_i/dt = -Ω_i + A_i λ_i, a leaky integrator that moves the offset Ω of each sinusoidal
generator smoothly towards A_i λ_i.

Discretisation: the sensory input λ is computed once per control step and held for that
step, so eq. 4 is integrated exactly over one step with λ constant (zero-order hold):

    Ω_(t) = Ω_(t-1) + (1 - e^(-1/τ)) · (A λ_(t) - Ω_(t-1)),   τ in control steps.

Unlike forward Euler (gain 1/τ), this is exact for a held input, never overshoots A λ and
is stable for every τ > 0. For Table II's τ = 5 the gain is 0.181 instead of Euler's 0.2.
"""

from __future__ import annotations

import numpy as np

from proleg.control._checks import batch_array, positive

#: -1 and 1 as 0-d arrays: a ufunc takes one ~3x faster than a Python float at B = 1
_MINUS_ONE = np.array(-1.0)
_ONE = np.array(1.0)


def _clip_unit(value: np.ndarray) -> np.ndarray:
    """``np.clip(value, -1, 1)`` in two ufunc calls.

    The same values; np.clip's Python wrapper costs more than its arithmetic at B = 1.
    """
    return np.minimum(np.maximum(value, _MINUS_ONE), _ONE)


class BehaviourAdapter:
    """Eq. 4 for a batch of robots.

    Args:
        amplitude_rad: A_i per joint, shape (n,).
        tau_steps: τ, the time constant in control steps (> 0).
        batch_size: number of robots B.
    """

    def __init__(self, amplitude_rad: np.ndarray, tau_steps: float, batch_size: int = 1) -> None:
        self.amplitude_rad = np.asarray(amplitude_rad, dtype=np.float64).reshape(-1)
        self.tau_steps = positive("tau_steps", tau_steps)
        if int(batch_size) < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        self.gain = float(-np.expm1(-1.0 / self.tau_steps))
        self._gain = np.array(self.gain)  # ``gain`` as a 0-d array, for ``update``
        self.offset_rad = np.zeros((int(batch_size), self.amplitude_rad.shape[0]))

    @property
    def n_joints(self) -> int:
        """Number of joints n."""
        return int(self.amplitude_rad.shape[0])

    def reset(self) -> None:
        """Set Ω back to zero: the undistorted linear gait."""
        self.offset_rad[...] = 0.0

    def step(self, sensory_input: np.ndarray) -> np.ndarray:
        """Advance Ω by one control step under the sensory input λ.

        Args:
            sensory_input: λ, shape (batch, n); clipped to [-1, 1] as the paper requires.

        Returns:
            The new offset Ω in radians, shape (batch, n) (a copy).
        """
        lam = batch_array("sensory_input", sensory_input, self.n_joints, self.offset_rad.shape[0])
        return self.update(lam)

    def update(self, sensory_input: np.ndarray) -> np.ndarray:
        """``step`` without the input check, for callers that checked the shape already."""
        target = self.amplitude_rad * _clip_unit(sensory_input)
        self.offset_rad += self._gain * (target - self.offset_rad)
        return self.offset_rad.copy()


class LeakyIntegrator:
    """Eq. 4's exact step with A = 1 and a τ per column: the feedback targets' adapters.

        u_j ← u_j + (1 - e^(-1/τ_j)) (clip(λ_j, -1, 1) - u_j),

    so a held λ_j = c gives u_j = c (1 - e^(-(t+1)/τ_j)) after t + 1 steps, never beyond c.
    The controller smooths the amplitude, phase-difference and phase blocks of λ with one
    of these (``controller.feedback``; each target its own τ).

    Args:
        tau_steps: τ_j per column, control steps (> 0), shape (n,).
        batch_size: B.
    """

    def __init__(self, tau_steps: np.ndarray, batch_size: int = 1) -> None:
        tau = np.asarray(tau_steps, dtype=np.float64).reshape(-1)
        for value in tau:
            positive("tau_steps", value)
        if int(batch_size) < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        self.gain = -np.expm1(-1.0 / tau)
        self.state = np.zeros((int(batch_size), tau.shape[0]))

    def reset(self) -> None:
        """Back to u = 0."""
        self.state[...] = 0.0

    def update(self, sensory_input: np.ndarray) -> np.ndarray:
        """One step under λ (B, n), unchecked; returns u (a copy)."""
        self.state += self.gain * (_clip_unit(sensory_input) - self.state)
        return self.state.copy()
