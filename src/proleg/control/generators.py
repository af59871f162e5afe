"""Rhythm generators behind one interface: the paper's sine (eq. 1) and three CPG models.

Each generator gives, once per control step t = 0, 1, 2, ..., the oscillating part of the
joint targets of B robots with J joints; the controller adds the behaviour adapter's
offset Ω (eq. 4) to it exactly as eq. 1 does, whatever the generator:

    φ_(i,t) = osc_(i,t) + Ω_(i,t).

``controller.generator`` picks one:

- ``sine``: eq. 1 itself, A_i sin(2π t/T + i θ) (``SinusoidalGenerator``; the paper);
- ``phase_oscillator``: a chain of phase oscillators coupled with phase biases θ
  (Kuramoto type; Ijspeert's salamander, FARMS), output A_i sin φ_i;
- ``hopf``: Hopf oscillators (Righetti & Ijspeert 2008), limit-cycle radius √μ_i = A_i,
  coupled by rotations so that neighbours lock at the phase lag θ;
- ``matsuoka``: Matsuoka's two-neuron oscillator per joint, its time constants chosen
  from Matsuoka's frequency formula so that its period is T.

Time in the ODE generators is counted in control steps (``physics.control_step_s``, 0.05 s
by default), so ω = 2π/T rad per step with T = ``controller.period_steps``. Each ODE is
integrated by the classical fourth-order Runge-Kutta method (RK4) with ``substeps`` equal
substeps of h = 1/substeps control steps; the state at step t gives the output of step t,
then it is integrated on to t + 1. Every generator starts on its limit cycle with joint i
at eq. 1's phase i θ (i = 1..J), so it walks from step 0: the phase-oscillator and Hopf
chains then equal eq. 1 up to the integration error while nothing perturbs them.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import Literal, NamedTuple, Protocol, get_args

import numpy as np

from proleg.control._checks import positive
from proleg.control.sinusoidal_generator import SinusoidalGenerator

GeneratorKind = Literal["sine", "phase_oscillator", "hopf", "matsuoka"]
#: The names ``controller.generator`` takes, the paper's first.
GENERATOR_NAMES: tuple[str, ...] = get_args(GeneratorKind)


class Generator(Protocol):
    """What the controller asks of a rhythm generator.

    Attributes:
        amplitude_rad: A_i per joint, (J,): the amplitude of the oscillation, and the
            scale of the behaviour adapter's offset (eq. 4: Ω → A λ).
    """

    amplitude_rad: np.ndarray

    @property
    def n_joints(self) -> int:
        """Number of joints J."""
        ...

    def reset(self) -> None:
        """Back to the state of control step 0."""
        ...

    def step(self, t: int) -> np.ndarray:
        """The oscillation at control step t, (B, J) or (1, J) for the whole batch.

        Called with t = 0, 1, 2, ... after ``reset``; the generator then moves on to t + 1.
        """
        ...


def rk4(
    derivative: Callable[[np.ndarray], np.ndarray], state: np.ndarray, h: float, n: int
) -> np.ndarray:
    """``n`` classical Runge-Kutta steps of size ``h`` of ds/dt = f(s), a new array.

    s ← s + h/6 (k1 + 2 k2 + 2 k3 + k4), k1 = f(s), k2 = f(s + h/2 k1),
    k3 = f(s + h/2 k2), k4 = f(s + h k3).
    """
    half, sixth = 0.5 * h, h / 6.0
    for _ in range(n):
        k1 = derivative(state)
        k2 = derivative(state + half * k1)
        k3 = derivative(state + half * k2)
        k4 = derivative(state + h * k3)
        state = state + sixth * (k1 + k4 + 2.0 * (k2 + k3))
    return state


def _amplitudes(amplitude_rad: np.ndarray) -> np.ndarray:
    amplitude = np.atleast_1d(np.asarray(amplitude_rad, dtype=np.float64)).copy()
    if amplitude.ndim != 1 or not np.all(np.isfinite(amplitude)) or np.any(amplitude < 0):
        raise ValueError(f"amplitude_rad must be finite and >= 0 per joint, got {amplitude}")
    amplitude.flags.writeable = False
    return amplitude


class _OdeGenerator:
    """The shared part of the ODE generators: RK4 substeps and the step counter.

    Subclasses set ``_derivative`` (ds/dt of the (B, S) state) and ``_output`` (the
    oscillation (B, J) of a state).
    """

    def __init__(
        self,
        amplitude_rad: np.ndarray,
        initial_state: np.ndarray,
        batch_size: int,
        substeps: int,
    ) -> None:
        if int(batch_size) < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps must be an integer >= 1, got {substeps}")
        self.amplitude_rad = amplitude_rad
        self.batch_size = int(batch_size)
        self.substeps = int(substeps)
        self.h = 1.0 / self.substeps
        initial = np.broadcast_to(initial_state, (self.batch_size, initial_state.shape[-1]))
        self._initial = initial.copy()
        self.state = self._initial.copy()
        self.t = 0

    @property
    def n_joints(self) -> int:
        """Number of joints J."""
        return int(self.amplitude_rad.shape[0])

    def reset(self) -> None:
        """Back to the state of step 0 (on the limit cycle at eq. 1's phases)."""
        self.state = self._initial.copy()
        self.t = 0

    def _derivative(self, state: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _output(self, state: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def step(self, t: int) -> np.ndarray:
        """The oscillation at step t, (B, J); then ``substeps`` RK4 steps on to t + 1.

        Raises:
            ValueError: t is not the step the generator is at (it only runs forward).
        """
        if t != self.t:
            raise ValueError(f"the generator is at step {self.t}, asked for step {t}")
        output = self._output(self.state)
        self.state = rk4(self._derivative, self.state, self.h, self.substeps)
        self.t += 1
        return output


class PhaseOscillatorChain(_OdeGenerator):
    """A chain of J phase oscillators with phase biases (Kuramoto type, as in FARMS).

        dφ_i/dt = ω + Σ_(j = i±1) w sin(φ_j - φ_i - θ_ij),   osc_i = A_i sin φ_i,

    with θ_(i,i+1) = θ and θ_(i,i-1) = -θ (eq. 1's lag between neighbours) and ω = 2π/T
    per control step. The coupling vanishes when φ_(i+1) - φ_i = θ, so the chain started
    there runs at ω and equals eq. 1; from other phases it locks back to the lags θ at the
    rate of the chain's slowest mode, 2w(1 - cos(π/J)) per step. The coupling terms cancel
    in the sum over i, so the mean phase always advances at ω. Amplitudes are held at A_i
    (FARMS' amplitude ODE dr/dt = a(R - r) started at r = R stays there).

    Args:
        amplitude_rad: A_i per joint, (J,).
        period_steps: T, control steps per period.
        phase_difference_rad: θ.
        batch_size: B.
        coupling_per_step: w in rad per control step (0.5: 10 rad/s at 0.05 s per step).
        substeps: RK4 substeps per control step.
    """

    def __init__(
        self,
        amplitude_rad: np.ndarray,
        period_steps: float,
        phase_difference_rad: float,
        batch_size: int = 1,
        coupling_per_step: float = 0.5,
        substeps: int = 2,
    ) -> None:
        amplitude = _amplitudes(amplitude_rad)
        n = amplitude.shape[0]
        self.omega = 2.0 * np.pi / positive("period_steps", period_steps)
        self.theta = float(phase_difference_rad)
        self.coupling = float(coupling_per_step)
        if not np.isfinite(self.theta) or not np.isfinite(self.coupling) or self.coupling < 0:
            raise ValueError("phase_difference_rad must be finite and coupling_per_step >= 0")
        # the coupling on i is w (c_i - c_(i-1)), c_k = sin(φ_(k+1) - φ_k - θ), c_0 = c_J = 0
        self._edge = np.zeros((max(int(batch_size), 1), 1))
        initial = np.arange(1, n + 1) * self.theta
        super().__init__(amplitude, initial, batch_size, substeps)

    def _derivative(self, phase: np.ndarray) -> np.ndarray:
        # elementwise only (no matrix products), so that a batch row equals a lone robot
        # bit for bit
        c = np.sin(phase[:, 1:] - phase[:, :-1] - self.theta)
        padded = np.concatenate((self._edge, c, self._edge), axis=1)
        return (padded[:, 1:] - padded[:, :-1]) * self.coupling + self.omega

    def _output(self, phase: np.ndarray) -> np.ndarray:
        return self.amplitude_rad * np.sin(phase)

    @property
    def phase_rad(self) -> np.ndarray:
        """φ_i, (B, J), unwrapped."""
        return self.state


class HopfChain(_OdeGenerator):
    """J Hopf oscillators (Righetti & Ijspeert 2008) coupled by rotations into a chain.

    With z_i = x_i + i y_i:

        dx_i/dt = α_i (μ_i - r_i²) x_i - ω y_i + (coupling)_x,
        dy_i/dt = α_i (μ_i - r_i²) y_i + ω x_i + (coupling)_y,     r_i² = x_i² + y_i²,
        coupling: k Σ_(j = i±1) (e^(-i θ_ij) z_j - z_i),   osc_i = y_i,

    with θ_(i,i+1) = θ, θ_(i,i-1) = -θ and ω = 2π/T per step. The uncoupled oscillator has
    the limit cycle r = √μ, run at ω; μ_i = A_i², so the output y_i has eq. 1's amplitude
    A_i. The rotated coupling vanishes when z_i = e^(-iθ) z_(i+1), so neighbours lock at
    the lag θ (a variant of the paper's y-only coupling Σ k_ij y_j, which only gives in- and
    anti-phase). α_i = γ / (2 μ_i), so that a radius off the cycle relaxes at the rate
    γ = 2 α μ whatever the amplitude (α = γ where μ = 0: that oscillator rests at 0).
    Righetti & Ijspeert's stance/swing frequency switch is not used: ω is constant.

    Args:
        amplitude_rad: A_i = √μ_i per joint, (J,).
        period_steps: T.
        phase_difference_rad: θ.
        batch_size: B.
        radial_rate_per_step: γ, per control step.
        coupling_per_step: k, per control step.
        substeps: RK4 substeps per control step.
    """

    def __init__(
        self,
        amplitude_rad: np.ndarray,
        period_steps: float,
        phase_difference_rad: float,
        batch_size: int = 1,
        radial_rate_per_step: float = 1.0,
        coupling_per_step: float = 0.5,
        substeps: int = 2,
    ) -> None:
        amplitude = _amplitudes(amplitude_rad)
        n = amplitude.shape[0]
        self.omega = 2.0 * np.pi / positive("period_steps", period_steps)
        self.theta = float(phase_difference_rad)
        gamma = positive("radial_rate_per_step", radial_rate_per_step)
        k = float(coupling_per_step)
        if not np.isfinite(self.theta) or not np.isfinite(k) or k < 0:
            raise ValueError("phase_difference_rad must be finite and coupling_per_step >= 0")
        self.mu = amplitude**2
        moving = self.mu > 0
        self.alpha = np.where(moving, gamma / (2.0 * np.where(moving, self.mu, 1.0)), gamma)
        # the linear part of dz_i/dt: (iω - k n_i) z_i + k e^(-iθ) z_(i+1) + k e^(iθ) z_(i-1),
        # n_i the number of neighbours; the state is z (B, J), complex
        joint = np.arange(n)
        self._up = np.where(joint < n - 1, k * np.exp(-1j * self.theta), 0.0)
        self._down = np.where(joint > 0, k * np.exp(1j * self.theta), 0.0)
        self._diagonal = 1j * self.omega - k * ((joint < n - 1).astype(float) + (joint > 0))
        self._alpha_mu = self.alpha * self.mu
        self._edge = np.zeros((max(int(batch_size), 1), 1), dtype=complex)
        initial = amplitude * np.exp(1j * np.arange(1, n + 1) * self.theta)
        super().__init__(amplitude, initial, batch_size, substeps)

    def _derivative(self, z: np.ndarray) -> np.ndarray:
        # elementwise only, so that a batch row equals a lone robot bit for bit
        padded = np.concatenate((self._edge, z, self._edge), axis=1)
        radial = self._alpha_mu - self.alpha * (z.real * z.real + z.imag * z.imag)
        return (
            (radial + self._diagonal) * z + self._up * padded[:, 2:] + self._down * padded[:, :-2]
        )

    def _output(self, z: np.ndarray) -> np.ndarray:
        return z.imag.copy()

    @property
    def radius(self) -> np.ndarray:
        """r_i = |z_i|, (B, J)."""
        return np.abs(self.state)


def matsuoka_frequency(tau_r: float, tau_a: float, a: float, b: float) -> float:
    """Matsuoka's (2011) natural frequency ω_n = (1/τ_a) √(((τ_r + τ_a) b - τ_r a)/(τ_r a)).

    In rad per unit of τ's time; an approximation of the oscillator's actual frequency
    (``MatsuokaOscillators`` measures the actual one and corrects for the difference).
    """
    return math.sqrt(((tau_r + tau_a) * b - tau_r * a) / (tau_r * a)) / tau_a


def matsuoka_derivative(
    state: np.ndarray, tau_r: float, tau_a: float, a: float, b: float, c: float
) -> np.ndarray:
    """``MatsuokaOscillators``'s ODE written out for one oscillator, state (..., 4).

    The state is (x1, x2, v1, v2); the generator uses the same ODE in matrix form.
    """
    x1, x2, v1, v2 = state[..., 0], state[..., 1], state[..., 2], state[..., 3]
    y1, y2 = np.maximum(x1, 0.0), np.maximum(x2, 0.0)
    return np.stack(
        [
            (-x1 - a * y2 - b * v1 + c) / tau_r,
            (-x2 - a * y1 - b * v2 + c) / tau_r,
            (-v1 + y1) / tau_a,
            (-v2 + y2) / tau_a,
        ],
        axis=-1,
    )


def _matsuoka_field(
    n: int, tau_r: float, tau_a: float, a: float, b: float, c: float
) -> Callable[[np.ndarray], np.ndarray]:
    """``MatsuokaOscillators``'s ODE for n oscillators, state s = [x1, x2, v1, v2] (B, 4n).

    Each block is n wide (x1 of every joint, then x2, v1, v2). Elementwise only (no matrix
    products), so that a batch row equals a lone robot bit for bit.
    """
    width = 2 * n
    swap = np.concatenate([np.arange(n, width), np.arange(n)])  # y1 ↔ y2
    tonic, inv_r, inv_a, a_r = c / tau_r, 1.0 / tau_r, 1.0 / tau_a, a / tau_r

    def derivative(state: np.ndarray) -> np.ndarray:
        x, v = state[:, :width], state[:, width:]
        y = np.maximum(x, 0.0)
        dx = tonic - (x + b * v) * inv_r - y[:, swap] * a_r
        return np.concatenate((dx, (y - v) * inv_a), axis=1)

    return derivative


def _matsuoka_output(state: np.ndarray) -> float:
    """y1 - y2 of one oscillator's (1, 4) state."""
    return float(max(state[0, 0], 0.0) - max(state[0, 1], 0.0))


def _upward_crossing(
    derivative: Callable[[np.ndarray], np.ndarray], state: np.ndarray, h: float
) -> tuple[np.ndarray, float]:
    """From ``state``, RK4 steps of h to the next upward zero of y1 - y2: (state, time).

    The crossing inside the last step is found by bisection on one shortened RK4 step
    from the step before it.
    """
    elapsed = 0.0
    while True:
        after = rk4(derivative, state, h, 1)
        if _matsuoka_output(state) < 0.0 <= _matsuoka_output(after):
            break
        state, elapsed = after, elapsed + h
    low, high = 0.0, h
    for _ in range(50):
        middle = 0.5 * (low + high)
        if _matsuoka_output(rk4(derivative, state, middle, 1)) < 0.0:
            low = middle
        else:
            high = middle
    return rk4(derivative, state, high, 1), elapsed + high


class MatsuokaCycle(NamedTuple):
    """One Matsuoka oscillator of period T on its limit cycle (``matsuoka_cycle``).

    Attributes:
        tau_r: τ_r, the rise time constant, in control steps.
        tau_a: τ_a, the adaptation time constant, in control steps.
        formula_period_steps: P0, the measured period under the formula's τ's.
        period_steps: P, the measured period under the corrected τ's (T to ~1e-4).
        crossing: the state (x1, x2, v1, v2) at an upward zero crossing of y1 - y2.
        peak: max |y1 - y2| over the cycle (sampled at h/8).
    """

    tau_r: float
    tau_a: float
    formula_period_steps: float
    period_steps: float
    crossing: np.ndarray
    peak: float


@functools.lru_cache(maxsize=16)
def matsuoka_cycle(
    period_steps: float, a: float, b: float, c: float, time_ratio: float, substeps: int
) -> MatsuokaCycle:
    """Time constants, period and limit cycle of one Matsuoka oscillator of period T.

    τ_a from Matsuoka's formula, ω_n(τ_r, τ_a) = 2π/T with τ_r = τ_a / ``time_ratio``; the
    oscillator (the generator's own RK4, ``substeps`` per step) is warmed up from x1 = 0.1
    for 30 periods and its period P0 measured between two upward zero crossings of
    y1 - y2. Both τ's are then scaled by T / P (the ODE's period scales with them), three
    times, each after 3 periods of warm-up, since the RK4 error at the ReLU kinks makes
    the discrete period not quite proportional. Cached: each configuration runs once.
    """
    omega = 2.0 * math.pi / period_steps
    # ω_n = (1/τ_a) √(((1 + r) b - a)/a) with τ_r = τ_a / r
    tau_a = math.sqrt(((1.0 + time_ratio) * b - a) / a) / omega
    h = 1.0 / substeps
    state = np.array([[0.1, 0.0, 0.0, 0.0]])
    periods = []
    for warm_periods in (30, 3, 3, 3):
        derivative = _matsuoka_field(1, tau_a / time_ratio, tau_a, a, b, c)
        state = rk4(derivative, state, h, int(warm_periods * period_steps / h))
        state, _ = _upward_crossing(derivative, state, h)
        crossing, elapsed = _upward_crossing(derivative, rk4(derivative, state, h, 1), h)
        periods.append(h + elapsed)
        if warm_periods == 3 and len(periods) == 4:
            break
        tau_a *= period_steps / periods[-1]
    samples = [crossing]
    for _ in range(int(round(8 * periods[-1] / h))):
        samples.append(rk4(derivative, samples[-1], h / 8, 1))
    trace = np.concatenate(samples)
    peak = float(np.max(np.abs(np.maximum(trace[:, 0], 0) - np.maximum(trace[:, 1], 0))))
    crossing = crossing[0].copy()
    crossing.flags.writeable = False
    return MatsuokaCycle(tau_a / time_ratio, tau_a, periods[0], periods[-1], crossing, peak)


class MatsuokaOscillators(_OdeGenerator):
    """One Matsuoka (1985) two-neuron oscillator per joint, mutual inhibition and fatigue.

        τ_r dx_(i,1)/dt = -x_(i,1) - a y_(i,2) - b v_(i,1) + c,   y_(i,k) = max(0, x_(i,k)),
        τ_r dx_(i,2)/dt = -x_(i,2) - a y_(i,1) - b v_(i,2) + c,
        τ_a dv_(i,k)/dt = -v_(i,k) + y_(i,k),
        osc_i = g_i (y_(i,1) - y_(i,2)),

    It oscillates for 1 + τ_r/τ_a < a < 1 + b. Its frequency is near Matsuoka's (2011)
    natural frequency ω_n = (1/τ_a) √(((τ_r + τ_a) b - τ_r a)/(τ_r a)): τ_a is chosen from
    it so that ω_n = 2π/T (τ_r = τ_a / ``time_ratio``), then both are scaled by T over
    the measured period (the formula is 0.55 % off for the defaults) so that the period is
    T (``matsuoka_cycle``). The gain g_i = A_i / max|y_1 - y_2| over the cycle gives eq. 1's
    peak amplitude. The joints are not coupled: joint i starts on the limit cycle at the
    phase i θ past an upward zero crossing (the cycle integrated on by (i θ mod 2π)/2π of a
    period), and identical oscillators keep that lag (a perturbed phase stays perturbed,
    unlike the phase-oscillator and Hopf chains). Defaults: a = b = 3, c = 1,
    τ_a/τ_r = 3, which give τ_r ≈ 1.82 and τ_a ≈ 5.45 control steps for T = 20.

    Args:
        amplitude_rad: A_i per joint (peak), (J,).
        period_steps: T.
        phase_difference_rad: θ.
        batch_size: B.
        a: the mutual inhibition weight.
        b: the fatigue (adaptation) weight.
        c: the tonic input.
        time_ratio: τ_a / τ_r.
        substeps: RK4 substeps per control step.
    """

    def __init__(
        self,
        amplitude_rad: np.ndarray,
        period_steps: float,
        phase_difference_rad: float,
        batch_size: int = 1,
        a: float = 3.0,
        b: float = 3.0,
        c: float = 1.0,
        time_ratio: float = 3.0,
        substeps: int = 4,
    ) -> None:
        amplitude = _amplitudes(amplitude_rad)
        n = amplitude.shape[0]
        positive("period_steps", period_steps)
        positive("c", c)
        positive("time_ratio", time_ratio)
        if not 1.0 + 1.0 / time_ratio < a < 1.0 + b:
            raise ValueError(
                f"Matsuoka's oscillator needs 1 + τ_r/τ_a < a < 1 + b, got a = {a}, b = {b}, "
                f"τ_a/τ_r = {time_ratio}"
            )
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps must be an integer >= 1, got {substeps}")
        theta = float(phase_difference_rad)
        if not np.isfinite(theta):
            raise ValueError(f"phase_difference_rad must be finite, got {theta}")
        cycle = matsuoka_cycle(
            float(period_steps), float(a), float(b), float(c), float(time_ratio), int(substeps)
        )
        self.cycle = cycle
        self.gain = amplitude / cycle.peak
        one = _matsuoka_field(1, cycle.tau_r, cycle.tau_a, a, b, c)
        h = 1.0 / substeps
        # joint i: the cycle on from the crossing by (iθ mod 2π)/2π of a period
        starts = np.zeros((n, 4))
        for i in range(n):
            lag = (((i + 1) * theta) % (2.0 * np.pi)) / (2.0 * np.pi) * cycle.period_steps
            m = max(1, math.ceil(lag / h))
            starts[i] = rk4(one, cycle.crossing[None], lag / m, m)[0] if lag > 0 else cycle.crossing
        self._derivative = _matsuoka_field(n, cycle.tau_r, cycle.tau_a, a, b, c)
        self._n = n
        initial = starts.T.reshape(-1)  # [x1 of every joint, x2, v1, v2]
        super().__init__(amplitude, initial, batch_size, substeps)

    def _output(self, state: np.ndarray) -> np.ndarray:
        n = self._n
        return (np.maximum(state[:, :n], 0.0) - np.maximum(state[:, n : 2 * n], 0.0)) * self.gain


def make_generator(
    kind: str,
    n_joints: int,
    amplitude_deg: float,
    period_steps: float,
    phase_difference_deg: float,
    batch_size: int = 1,
) -> Generator:
    """The generator ``kind`` (one of ``GENERATOR_NAMES``) at Table II's parameters.

    Raises:
        ValueError: an unknown ``kind`` (the message lists the known ones).
    """
    if kind == "sine":
        return SinusoidalGenerator.uniform(
            n_joints, amplitude_deg, period_steps, phase_difference_deg
        )
    if int(n_joints) < 1:
        raise ValueError(f"n_joints must be >= 1, got {n_joints}")
    amplitude = np.full(int(n_joints), np.deg2rad(amplitude_deg))
    theta = float(np.deg2rad(phase_difference_deg))
    if kind == "phase_oscillator":
        return PhaseOscillatorChain(amplitude, period_steps, theta, batch_size)
    if kind == "hopf":
        return HopfChain(amplitude, period_steps, theta, batch_size)
    if kind == "matsuoka":
        return MatsuokaOscillators(amplitude, period_steps, theta, batch_size)
    raise ValueError(
        f"controller.generator must be one of {', '.join(GENERATOR_NAMES)}, got {kind!r}"
    )
