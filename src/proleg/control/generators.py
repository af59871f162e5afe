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
by default), so ω = 2π/T rad per step with T = ``controller.period_steps``. Each ODE
generator advances by ``substeps`` equal substeps of h = 1/substeps control steps per
control step, with a scheme chosen for its cost (the whole controller must stay under
10 % of a control step's physics, ``benchmarks/bench_generators.py``): the explicit
midpoint rule (phase oscillators), the exact Hopf flow split from an explicit Euler
coupling step (Hopf), and for Matsuoka's oscillators, which their only input (frequency
feedback) keeps on their limit cycle, each joint's phase on that cycle (one exact step),
the cycle computed once by the exact flow of its linear pieces through its kinks. Each
class docstring states its scheme; ``tests/test_generators.py`` compares each with RK4 at
64 substeps of the ODE written out. The state at step t gives the output
of step t, then it is advanced to t + 1. While nothing drives a generator (no feedback on
its phase), it replays its setting's free run, integrated once (``_OdeGenerator``).
Every generator starts on its limit cycle with
joint i at eq. 1's phase i θ (i = 1..J), so it walks from step 0; the phase-oscillator
and Hopf chains then equal eq. 1 (to rounding) while nothing perturbs them.

Feedback targets (``controller.feedback``, ``proleg.control.controller``) reach the ODE
generators through ``modulate(frequency_scale, lag_shift_rad)``, held over the next
``step``: each oscillator's ω scaled by ``frequency_scale`` (B, J) (the ``phase`` target)
and each neighbour lag θ shifted by ``lag_shift_rad`` (B, J - 1) (``phase_difference``).
The sine takes the lag shift through ``SinusoidalGenerator.shifted_oscillation_rad``.

All the per-step arithmetic is elementwise (no matrix products, whose summation order
depends on the batch size in BLAS), so that a robot in a batch follows the same bits as
the robot alone.
"""

from __future__ import annotations

import functools
import math
import threading
from collections import OrderedDict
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


def _amplitudes(amplitude_rad: np.ndarray) -> np.ndarray:
    amplitude = np.atleast_1d(np.asarray(amplitude_rad, dtype=np.float64)).copy()
    if amplitude.ndim != 1 or not np.all(np.isfinite(amplitude)) or np.any(amplitude < 0):
        raise ValueError(f"amplitude_rad must be finite and >= 0 per joint, got {amplitude}")
    amplitude.flags.writeable = False
    return amplitude


def _check_common(period_steps: float, phase_difference_rad: float, substeps: int) -> float:
    """ω = 2π/T after checking T > 0, a finite θ and an integer number of substeps >= 1."""
    omega = 2.0 * np.pi / positive("period_steps", period_steps)
    if not np.isfinite(phase_difference_rad):
        raise ValueError(f"phase_difference_rad must be finite, got {phase_difference_rad}")
    if int(substeps) != substeps or substeps < 1:
        raise ValueError(f"substeps must be an integer >= 1, got {substeps}")
    return float(omega)


class _FreeRun:
    """The trajectory of one generator setting from step 0 with nothing driving it.

    States and outputs of a single row (1, ...), step by step, computed on demand by
    the generator's own scheme and shared by every generator of that setting (and
    thread: a lock guards the extension).
    """

    def __init__(self, initial_state: np.ndarray) -> None:
        self.states = [initial_state[None].copy()]
        self.outputs: list[np.ndarray] = []
        self.lock = threading.Lock()

    def output(self, generator: _OdeGenerator, t: int) -> np.ndarray:
        """The oscillation at step t, (1, J), extended with ``generator``'s scheme."""
        if t >= len(self.outputs):
            with self.lock:
                while t >= len(self.outputs):
                    state = self.states[-1]
                    self.outputs.append(generator._output(state))
                    self.states.append(generator.advance(state))
        return self.outputs[t]


#: The free runs by generator setting, the most recently used last (at most 32 kept).
_FREE_RUNS: OrderedDict[tuple, _FreeRun] = OrderedDict()
_FREE_RUNS_LOCK = threading.Lock()


def _free_run(key: tuple, initial_state: np.ndarray) -> _FreeRun:
    """The shared free run of the setting ``key``, which starts at ``initial_state``."""
    with _FREE_RUNS_LOCK:
        run = _FREE_RUNS.get(key)
        if run is None:
            run = _FREE_RUNS[key] = _FreeRun(initial_state)
            if len(_FREE_RUNS) > 32:
                _FREE_RUNS.popitem(last=False)
        _FREE_RUNS.move_to_end(key)
        return run


class _OdeGenerator:
    """The shared part of the ODE generators: the state, its reset and the step counter.

    Subclasses define ``_substep`` (the state advanced by h = 1/substeps control steps)
    and ``_output`` (the oscillation (B, J) of a state), each for any number of rows.

    While nothing has driven the generator since ``reset`` (no ``modulate``, no phase
    load), every row is on the same trajectory, which depends on the setting alone: the
    step then replays that trajectory (``_FreeRun``, integrated once per setting by the
    same scheme on one row, whose bits are those of any row of a batch) instead of
    integrating B rows again, so that a generator driven only through the offset (eq. 4)
    costs about what the sine does. The first step that drives it sets every row to the
    trajectory's state there and integrates from then on, until the next ``reset``.
    """

    def __init__(
        self,
        amplitude_rad: np.ndarray,
        initial_state: np.ndarray,
        batch_size: int,
        substeps: int,
        setting: tuple = (),
    ) -> None:
        if int(batch_size) < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        self.amplitude_rad = amplitude_rad
        self.batch_size = int(batch_size)
        self.substeps = int(substeps)
        self.h = 1.0 / self.substeps
        initial = np.broadcast_to(initial_state, (self.batch_size, *initial_state.shape))
        self._initial = initial.copy()
        row = np.ascontiguousarray(initial_state)
        key = (
            type(self).__name__,
            self.substeps,
            amplitude_rad.tobytes(),
            *setting,
            row.shape,
            row.dtype.str,
            row.tobytes(),
        )
        self._run = _free_run(key, row)  # kept here: the table may drop it
        self._free = True  # every row still on the undriven trajectory (``_FreeRun``)
        self._state = self._initial.copy()
        self.t = 0
        self._frequency: np.ndarray | None = None  # ω's factor for this step, (B, J)
        self._lag: np.ndarray | None = None  # the neighbour lags' shift, (B, J - 1)
        self._modulated()  # the hook's values for an unmodulated step

    @property
    def state(self) -> np.ndarray:
        """The state of every row at step t, (B, ...)."""
        if self._free:  # the free steps 0..t-1 have put the state of step t there
            row = self._run.states[self.t]
            return np.broadcast_to(row, (self.batch_size, *row.shape[1:])).copy()
        return self._state

    @state.setter
    def state(self, value: np.ndarray) -> None:
        self._state = value
        self._free = False

    def _driven(self) -> bool:
        """Whether this step has inputs that move the state off the undriven trajectory."""
        return self._frequency is not None or self._lag is not None

    #: whether ``modulate`` takes a ``frequency_scale`` / a ``lag_shift_rad``
    takes_frequency = True
    takes_lag = True

    @property
    def n_joints(self) -> int:
        """Number of joints J."""
        return int(self.amplitude_rad.shape[0])

    def reset(self) -> None:
        """Back to the state of step 0 (on the limit cycle at eq. 1's phases)."""
        self._state = self._initial.copy()
        self._free = True
        self.t = 0
        self._frequency = self._lag = None

    def modulate(
        self, frequency_scale: np.ndarray | None = None, lag_shift_rad: np.ndarray | None = None
    ) -> None:
        """Feedback targets for the next ``step`` only (held over it, then dropped).

        Args:
            frequency_scale: each oscillator's ω factor, (B, J) (> 0), or None.
            lag_shift_rad: the shift of the lag θ between joints i and i+1, (B, J - 1)
                radians, or None.

        Raises:
            ValueError: a target the generator does not take.
        """
        if frequency_scale is not None and not self.takes_frequency:
            raise ValueError(f"{type(self).__name__} takes no frequency feedback")
        if lag_shift_rad is not None and not self.takes_lag:
            raise ValueError(f"{type(self).__name__} takes no phase-difference feedback")
        self._frequency = frequency_scale
        self._lag = lag_shift_rad
        self._modulated()

    def _modulated(self) -> None:
        """Hook: precompute what this step's modulation needs."""

    def _substep(self, state: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _output(self, state: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def advance(self, state: np.ndarray) -> np.ndarray:
        """``state`` advanced by one control step (``substeps`` substeps), a new array."""
        for _ in range(self.substeps):
            state = self._substep(state)
        return state

    def step(self, t: int) -> np.ndarray:
        """The oscillation at step t, (B, J); then the state moves on to step t + 1.

        Raises:
            ValueError: t is not the step the generator is at (it only runs forward).
        """
        if t != self.t:
            raise ValueError(f"the generator is at step {self.t}, asked for step {t}")
        if self._free:
            if not self._driven():
                self.t += 1
                return self._run.output(self, t).copy()
            self.state = self.state  # every row at the trajectory's state of step t
        output = self._output(self._state)
        try:
            self._state = self.advance(self._state)
        finally:
            self._frequency = self._lag = None
            self._modulated()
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

    Scheme: the explicit midpoint rule, φ ← φ + h f(φ + h/2 f(φ)), ``substeps`` times per
    control step; exact while the chain is locked (f = ω there).

    Phase feedback (tegotae, Owaki et al. 2013): ``step(t, phase_load)`` adds
    -σ N_i cos φ_i to dφ_i/dt for that step, ``phase_load`` = σ N_i (B, J) in rad per
    control step, held over the step while φ moves.

    Args:
        amplitude_rad: A_i per joint, (J,).
        period_steps: T, control steps per period.
        phase_difference_rad: θ.
        batch_size: B.
        coupling_per_step: w in rad per control step (0.5: 10 rad/s at 0.05 s per step).
        substeps: midpoint substeps per control step.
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
        self.omega = _check_common(period_steps, phase_difference_rad, substeps)
        self.theta = float(phase_difference_rad)
        self.coupling = float(coupling_per_step)
        if not np.isfinite(self.coupling) or self.coupling < 0:
            raise ValueError(f"coupling_per_step must be >= 0, got {coupling_per_step}")
        # the coupling on i is w (c_i - c_(i-1)), c_k = sin(φ_(k+1) - φ_k - θ), c_0 = c_J = 0
        self._load: np.ndarray | None = None  # σ N_i of this step, or None
        initial = np.arange(1, n + 1) * self.theta
        setting = (self.omega, self.theta, self.coupling)
        super().__init__(amplitude, initial, batch_size, substeps, setting)

    def _modulated(self) -> None:
        """This step's lags θ + Δ_i and frequencies ω f_i (computed once, not per call)."""
        self._theta_step = self.theta if self._lag is None else self.theta + self._lag
        self._omega_step = self.omega if self._frequency is None else self.omega * self._frequency

    def _driven(self) -> bool:
        return self._load is not None or super()._driven()

    def derivative(self, phase: np.ndarray) -> np.ndarray:
        """dφ/dt of a (B, J) state, in rad per control step (with this step's σ N_i).

        Under ``modulate``: ω_i = ω f_i (``frequency_scale``) and θ_(i,i+1) = θ + Δ_i
        (``lag_shift_rad``) for this step.
        """
        padded = np.zeros((phase.shape[0], phase.shape[1] + 1))  # c_0 = c_J = 0
        np.sin(phase[:, 1:] - phase[:, :-1] - self._theta_step, out=padded[:, 1:-1])
        rate = (padded[:, 1:] - padded[:, :-1]) * self.coupling + self._omega_step
        if self._load is not None:
            rate = rate - self._load * np.cos(phase)
        return rate

    def _substep(self, phase: np.ndarray) -> np.ndarray:
        return phase + self.h * self.derivative(phase + (0.5 * self.h) * self.derivative(phase))

    def step(self, t: int, phase_load: np.ndarray | None = None) -> np.ndarray:
        """The oscillation at step t, (B, J); then on to t + 1 under σ N_i = ``phase_load``.

        Args:
            t: the control step the generator is at.
            phase_load: σ N_i, (B, J), rad per control step (tegotae), or None.
        """
        self._load = None if phase_load is None else np.asarray(phase_load, dtype=np.float64)
        try:
            return super().step(t)
        finally:
            self._load = None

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
    the lag θ (Righetti & Ijspeert couple through y alone, Σ k_ij y_j, which gives in- and
    anti-phase gaits; rotations give any lag). α_i = γ / (2 μ_i), so that a radius off the
    cycle relaxes at the rate γ = 2 α μ whatever the amplitude (α = γ where μ = 0: that
    oscillator rests at 0). Their stance/swing frequency switch is not used: ω is constant.

    Scheme (Lie splitting), ``substeps`` times per control step: an explicit Euler step of
    the coupling, z ← z + h k Σ_j (e^(-iθ_ij) z_j - z_i), then the exact flow of the
    uncoupled oscillator over h, z ← z e^(iωh) / √(E + r² (1 - E)/μ) with E = e^(-2αμh)
    (r² obeys the logistic equation dr²/dt = 2α (μ - r²) r²). Exact while the chain is
    locked (the coupling vanishes there); first order in h k in a transient. Feedback
    (``modulate``) replaces e^(iωh) by e^(iω f_i h) and θ_ij by θ + Δ_i for that step.

    Args:
        amplitude_rad: A_i = √μ_i per joint, (J,).
        period_steps: T.
        phase_difference_rad: θ.
        batch_size: B.
        radial_rate_per_step: γ, per control step.
        coupling_per_step: k, per control step.
        substeps: substeps per control step.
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
        self.omega = _check_common(period_steps, phase_difference_rad, substeps)
        self.theta = float(phase_difference_rad)
        gamma = positive("radial_rate_per_step", radial_rate_per_step)
        k = float(coupling_per_step)
        if not np.isfinite(k) or k < 0:
            raise ValueError(f"coupling_per_step must be >= 0, got {coupling_per_step}")
        self.coupling = k
        self.mu = amplitude**2
        moving = self.mu > 0
        self.alpha = np.where(moving, gamma / (2.0 * np.where(moving, self.mu, 1.0)), gamma)
        h = 1.0 / int(substeps)
        # the coupling over one substep: h k (e^(-iθ) z_(i+1) + e^(iθ) z_(i-1) - n_i z_i),
        # n_i the number of neighbours of i
        joint = np.arange(n)
        self._up = np.where(joint < n - 1, h * k * np.exp(-1j * self.theta), 0.0)
        self._down = np.where(joint > 0, h * k * np.exp(1j * self.theta), 0.0)
        self._keep = 1.0 - h * k * ((joint < n - 1).astype(float) + (joint > 0))
        # the exact flow: z e^(iωh) (E + r² c)^(-1/2), c = (1 - E)/μ (→ 2αh as μ → 0)
        rate = 2.0 * self.alpha * self.mu * h
        self._decay = np.exp(-rate)
        self._growth = np.where(moving, -np.expm1(-rate) / np.where(moving, self.mu, 1.0), 0.0)
        self._growth = np.where(moving, self._growth, 2.0 * self.alpha * h)
        self._turn = np.exp(1j * self.omega * h)
        self._base = (self._up, self._down, self._turn)
        self._edge = np.zeros((int(batch_size), 1), dtype=complex)
        initial = amplitude * np.exp(1j * np.arange(1, n + 1) * self.theta)
        setting = (self.omega, self.theta, gamma, k)
        super().__init__(amplitude, initial, batch_size, substeps, setting)

    def _modulated(self) -> None:
        """This step's rotations: e^(iω f_i h) and the couplings' e^(∓i(θ + Δ_i))."""
        self._up, self._down, self._turn = self._base
        h, k = self.h, self.coupling
        if self._frequency is not None:
            self._turn = np.exp(1j * self.omega * h * self._frequency)
        if self._lag is not None:
            lag = self.theta + self._lag  # (B, J - 1)
            zero = np.zeros((lag.shape[0], 1))
            self._up = np.concatenate((h * k * np.exp(-1j * lag), zero), axis=1)
            self._down = np.concatenate((zero, h * k * np.exp(1j * lag)), axis=1)

    def derivative(self, z: np.ndarray) -> np.ndarray:
        """dz/dt of a (B, J) complex state, per control step (the ODE written out).

        Under ``modulate``: ω_i = ω f_i and θ_(i,i+1) = θ + Δ_i for this step.
        """
        b = z.shape[0]
        padded = np.concatenate((self._edge[:b], z, self._edge[:b]), axis=1)
        omega = self.omega if self._frequency is None else self.omega * self._frequency
        radial = self.alpha * (self.mu - np.abs(z) ** 2) + 1j * omega
        joint = np.arange(self.n_joints)
        neighbours = (joint < self.n_joints - 1).astype(float) + (joint > 0)
        lag = np.full((b, self.n_joints - 1), self.theta)
        if self._lag is not None:
            lag = lag + self._lag
        zero = np.zeros((b, 1))
        up = np.exp(-1j * np.concatenate((lag, zero), axis=1)) * (joint < self.n_joints - 1)
        down = np.exp(1j * np.concatenate((zero, lag), axis=1)) * (joint > 0)
        coupling = up * padded[:, 2:] + down * padded[:, :-2] - neighbours * z
        return radial * z + self.coupling * coupling

    def _substep(self, z: np.ndarray) -> np.ndarray:
        edge = self._edge[: z.shape[0]]
        padded = np.concatenate((edge, z, edge), axis=1)
        z = self._keep * z + self._up * padded[:, 2:] + self._down * padded[:, :-2]
        r2 = z.real * z.real + z.imag * z.imag
        return z * (self._turn * (self._decay + r2 * self._growth) ** -0.5)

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


def expm(matrix: np.ndarray) -> np.ndarray:
    """e^M of a small square matrix: Taylor series to order 20 with scaling and squaring.

    M is scaled by 2^-s until its 1-norm is <= 0.5 (the series' remainder is then below
    1e-24 relative), and the result squared s times.
    """
    norm = float(np.abs(matrix).sum(axis=0).max())
    s = max(0, math.ceil(math.log2(norm / 0.5))) if norm > 0.5 else 0
    scaled = matrix / 2.0**s
    term = np.eye(matrix.shape[0])
    total = term.copy()
    for k in range(1, 21):
        term = term @ scaled / k
        total = total + term
    for _ in range(s):
        total = total @ total
    return total


class MatsuokaFlow:
    """The exact flow over a time h of Matsuoka's ODE within each of its linear pieces.

    With y_k = max(0, x_k) the ODE of ``MatsuokaOscillators`` is linear in each of four
    pieces (x1 > 0 or not, x2 > 0 or not): ds/dt = M_p s + u for s = (x1, x2, v1, v2).
    Over h its exact solution is s ← E_p s + F_p; with the state extended by a constant 1,
    s = (x1, x2, v1, v2, 1), that is s ← G_p s with G_p = e^([[M_p, u], [0, 0]] h). The
    piece is read at the start of each step (an error of first order in the part of a step
    after a kink; ``MatsuokaKinkFlow`` locates the kinks).

    Args:
        tau_r, tau_a, a, b, c: the ODE's constants (τ's in control steps).
        h: the time step, in control steps.
    """

    #: the piece's number from the signs of (x1, x2): x1 > 0 adds 1, x2 > 0 adds 2
    _bits = np.array([1, 2])

    def __init__(self, tau_r: float, tau_a: float, a: float, b: float, c: float, h: float):
        self.h = float(h)
        self.transition = np.zeros((4, 5, 5))
        #: each piece's [[M_p, u], [0, 0]]: ds/dt of the extended state (its last row 0)
        self.generator = np.zeros((4, 5, 5))
        for piece in range(4):
            on1, on2 = piece & 1, piece >> 1  # x1 > 0, x2 > 0
            generator = np.zeros((5, 5))
            generator[0] = [-1.0, -a * on2, -b, 0.0, c]
            generator[1] = [-a * on1, -1.0, 0.0, -b, c]
            generator[:2] /= tau_r
            generator[2] = [on1 / tau_a, 0.0, -1.0 / tau_a, 0.0, 0.0]
            generator[3] = [0.0, on2 / tau_a, 0.0, -1.0 / tau_a, 0.0]
            self.generator[piece] = generator
            self.transition[piece] = expm(generator * self.h)
            self.transition[piece, 4] = [0.0, 0.0, 0.0, 0.0, 1.0]  # the constant stays 1

    def __call__(self, state: np.ndarray) -> np.ndarray:
        """``state`` (..., 5) advanced by h (elementwise sums, no matrix products)."""
        piece = (state[..., :2] > 0.0) @ self._bits
        return (self.transition[piece] * state[..., None, :]).sum(axis=-1)


def matsuoka_derivative(
    state: np.ndarray, tau_r: float, tau_a: float, a: float, b: float, c: float
) -> np.ndarray:
    """``MatsuokaOscillators``'s ODE written out, ds/dt of states (..., 4) = (x1, x2, v1, v2)."""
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


def _matsuoka_output(state: np.ndarray) -> float:
    """y1 - y2 of one oscillator's (5,) state."""
    return float(max(state[0], 0.0) - max(state[1], 0.0))


def _piece(state: np.ndarray) -> int:
    """The linear piece one (5,) state is in (``MatsuokaFlow``'s numbering)."""
    return int(state[0] > 0.0) + 2 * int(state[1] > 0.0)


def _bisect(inside: Callable[[float], bool], longest: float) -> float:
    """The least τ in (0, ``longest``] where ``inside(τ)`` is false, to 2^-52 of ``longest``.

    ``inside`` is true at 0 and false at ``longest``; bisection halves the interval 52
    times (fewer where its midpoint rounds onto an end) and returns its upper end, where
    ``inside`` is false.
    """
    low, high = 0.0, longest
    for _ in range(52):
        middle = 0.5 * (low + high)
        if not low < middle < high:
            break
        if inside(middle):
            low = middle
        else:
            high = middle
    return high


class MatsuokaKinkFlow:
    """The exact flow of one Matsuoka oscillator through its kinks, for its limit cycle.

    A step of h is ``MatsuokaFlow``'s exact step of the piece the state starts in, where it
    ends in that piece. Where it would end in another piece, the kink (the first x_k = 0)
    is located by bisection (to 2^-52 of the step) on the piece's exact flow written as its
    Taylor series, and the rest of the step is taken from there in the new piece (a matrix
    exponential), kink by kink. Exact to rounding, as long as no x_k crosses zero and back
    within one step (h is a small share of the period). For one state (5,) at a time, with
    matrix products: it computes the cycle once per setting (``matsuoka_cycle``), not the
    batch's steps.

    Args:
        tau_r, tau_a, a, b, c: the ODE's constants.
        h: the time step.
    """

    def __init__(self, tau_r: float, tau_a: float, a: float, b: float, c: float, h: float):
        self.steps = MatsuokaFlow(tau_r, tau_a, a, b, c, h)
        self.h = self.steps.h

    def within(self, piece: int, state: np.ndarray, duration: float) -> np.ndarray:
        """``state`` advanced by ``duration`` under the linear ODE of ``piece``."""
        transition = expm(self.steps.generator[piece] * duration)
        transition[4] = [0.0, 0.0, 0.0, 0.0, 1.0]
        return transition @ state

    #: terms of the Taylor series of a piece's flow over a step (``_kink``): for
    #: |M_p h|_1 <= 0.5 the remainder is below 1e-24 relative
    TAYLOR_TERMS = 20

    def _kink(self, piece: int, state: np.ndarray, longest: float) -> tuple[np.ndarray, float]:
        """The state just past the first kink from ``state`` (in ``piece``) within ``longest``.

        The flow of the piece as its Taylor series in τ, Σ_n (M_p^n s) τ^n/n! (the vectors
        once, Horner's rule for each τ), bisected on the piece of the sum; returns the sum
        at the bisection's upper end, which is in another piece, and the time there.
        """
        generator = self.steps.generator[piece]
        terms = [state]
        for n in range(1, self.TAYLOR_TERMS):
            terms.append(generator @ terms[-1] / n)

        def at(tau: float) -> np.ndarray:
            total = terms[-1]
            for term in terms[-2::-1]:
                total = total * tau + term
            return total

        kink = _bisect(lambda tau: _piece(at(tau)) == piece, longest)
        return at(kink), kink

    def __call__(self, state: np.ndarray, duration: float | None = None) -> np.ndarray:
        """``state`` (5,) advanced by ``duration`` (h where None), kinks located."""
        remaining = self.h if duration is None else float(duration)
        while True:
            piece = _piece(state)
            if remaining == self.h:
                after = self.steps.transition[piece] @ state
            else:
                after = self.within(piece, state, remaining)
            if _piece(after) == piece:
                return after
            state, kink = self._kink(piece, state, remaining)  # in the new piece
            remaining -= kink
            if remaining <= 0.0:
                return state

    def to_upward_crossing(self, state: np.ndarray, longest: float) -> tuple[np.ndarray, float]:
        """From ``state``, to the next upward zero of y1 - y2: (the state there, the time).

        Steps of h, then bisection on the time inside the step that crosses.

        Raises:
            ValueError: no crossing within ``longest`` (the oscillator does not oscillate).
        """
        elapsed = 0.0
        while True:
            after = self(state)
            if _matsuoka_output(state) < 0.0 <= _matsuoka_output(after):
                break
            state, elapsed = after, elapsed + self.h
            if elapsed > longest:
                raise ValueError("Matsuoka's oscillator does not oscillate")
        at = _bisect(lambda tau: _matsuoka_output(self(state, tau)) < 0.0, self.h)
        return self(state, at), elapsed + at


class MatsuokaCycle(NamedTuple):
    """One Matsuoka oscillator of period T on its limit cycle (``matsuoka_cycle``).

    Attributes:
        tau_r: τ_r, the rise time constant, in control steps.
        tau_a: τ_a, the adaptation time constant, in control steps.
        formula_period_steps: P0, the period under the formula's τ's (measured).
        crossing: the state (x1, x2, v1, v2, 1) at an upward zero crossing of y1 - y2.
        states: the cycle's states (x1, x2, v1, v2, 1) at the phases 2π k / n,
            k = 0..n (n = ``CYCLE_SAMPLES``; k = 0 and k = n are ``crossing``), (n + 1, 5).
        peak: max |y1 - y2| over the cycle, at its samples.
    """

    tau_r: float
    tau_a: float
    formula_period_steps: float
    crossing: np.ndarray
    states: np.ndarray
    peak: float


#: Samples of the limit cycle per period: linear interpolation of x between them is off
#: by at most (2π/n)²/8 max|d²x/dψ²| (3e-6 of the peak of y1 - y2 for the defaults).
CYCLE_SAMPLES = 4096


@functools.lru_cache(maxsize=16)
def _unit_cycle(a: float, b: float, c: float, time_ratio: float) -> tuple[float, float, np.ndarray]:
    """The cycle for the formula's τ's at ω_n = 2π (a period of about 1).

    Returns (τ_a, the measured period P1, the states at n equally spaced times from an
    upward crossing, (n + 1, 5)). The shape of the cycle over its phase does not depend on
    T: scaling both τ's scales the ODE's time and nothing else.
    """
    # ω_n = (1/τ_a) √(((1 + r) b - a)/a) with τ_r = τ_a / r, at ω_n = 2π
    tau_a = math.sqrt(((1.0 + time_ratio) * b - a) / a) / (2.0 * math.pi)
    constants = (tau_a / time_ratio, tau_a, a, b, c)
    pieces = MatsuokaFlow(*constants, 1.0).generator
    norm = float(np.abs(pieces).sum(axis=1).max())  # the largest |M_p|_1
    steps = max(64, math.ceil(2.0 * norm))  # h = 1/steps <= 0.5 / |M_p|_1
    flow = MatsuokaKinkFlow(*constants, 1.0 / steps)
    state = np.array([0.1, 0.0, 0.0, 0.0, 1.0])
    for _ in range(10 * steps):  # 10 periods: it is on the cycle to rounding after ~6
        state = flow(state)
    state, _ = flow.to_upward_crossing(state, 10.0)
    crossing, elapsed = flow.to_upward_crossing(flow(state), 10.0)
    period = flow.h + elapsed
    sampling = MatsuokaKinkFlow(*constants, period / CYCLE_SAMPLES)
    states = [crossing]
    for _ in range(CYCLE_SAMPLES - 1):
        states.append(sampling(states[-1]))
    states.append(crossing)
    return tau_a, period, np.array(states)


@functools.lru_cache(maxsize=16)
def matsuoka_cycle(
    period_steps: float, a: float, b: float, c: float, time_ratio: float
) -> MatsuokaCycle:
    """Time constants and limit cycle of one Matsuoka oscillator of period T.

    τ_a from Matsuoka's formula, ω_n(τ_r, τ_a) = 2π/T with τ_r = τ_a / ``time_ratio``;
    the oscillator, under the exact flow through its kinks (``MatsuokaKinkFlow``), is
    warmed up from x1 = 0.1 for 10 periods, and its period P0 measured between two upward
    zero crossings of y1 - y2 (each located by bisection). Both τ's are then scaled by
    T / P0, which makes the period T exactly (the ODE's time scales with its τ's), and the
    cycle is sampled at ``CYCLE_SAMPLES`` equally spaced phases. Cached: each setting runs
    once (the cycle's shape once per a, b, c and τ_a/τ_r).
    """
    unit_tau_a, unit_period, states = _unit_cycle(a, b, c, time_ratio)
    tau_a = unit_tau_a * period_steps / unit_period
    peak = float(np.max(np.abs(np.maximum(states[:, 0], 0) - np.maximum(states[:, 1], 0))))
    states = states.copy()
    states.flags.writeable = False
    crossing = states[0].copy()
    crossing.flags.writeable = False
    formula_period = period_steps * unit_period
    return MatsuokaCycle(tau_a / time_ratio, tau_a, formula_period, crossing, states, peak)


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
    phase i θ past an upward zero crossing of y_1 - y_2, and identical oscillators keep
    that lag, whatever θ (a perturbed phase stays perturbed, unlike the phase-oscillator
    and Hopf chains). Defaults: a = b = 3, c = 1, τ_a/τ_r = 3, which give τ_r ≈ 1.83 and
    τ_a ≈ 5.48 control steps for T = 20.

    Scheme: the only input, frequency feedback (``modulate``, ω f_i: the ODE's time scaled
    by f_i, ds/dt = f_i F(s)), moves a state along its orbit, so every joint stays on the
    limit cycle it starts on, at a phase ψ_i: ψ_i = i θ at step 0, ψ_i ← ψ_i + ω f_i per
    control step (ω = 2π/T; exact for f_i held over the step). The state is ψ (B, J); the
    output is the cycle at ψ_i, its x_1 and x_2 interpolated linearly between
    ``CYCLE_SAMPLES`` samples (the cycle computed once, by the exact flow through the
    kinks, ``MatsuokaKinkFlow``), then y_k = max(0, x_k): within 3e-6 A of the ODE (RK4 at
    64 substeps per step, ``tests/test_generators.py``). So the lags are the phases', to
    rounding (``tests/test_generator_lags.py``): before this scheme each joint integrated its
    own neurons, 3 substeps per step of the exact flow of the piece a substep started in,
    whose error at the kinks locked the phases near a grid of 6° (θ = 100° ran at
    96.5-101.5°). A state off the cycle, which no input of the generator produces, has no
    representation; ``neurons`` gives each joint's neurons at its phase.

    Args:
        amplitude_rad: A_i per joint (peak), (J,).
        period_steps: T.
        phase_difference_rad: θ.
        batch_size: B.
        a: the mutual inhibition weight.
        b: the fatigue (adaptation) weight.
        c: the tonic input.
        time_ratio: τ_a / τ_r.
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
    ) -> None:
        amplitude = _amplitudes(amplitude_rad)
        n = amplitude.shape[0]
        self.omega = _check_common(period_steps, phase_difference_rad, 1)
        positive("c", c)
        positive("time_ratio", time_ratio)
        if not 1.0 + 1.0 / time_ratio < a < 1.0 + b:
            raise ValueError(
                f"Matsuoka's oscillator needs 1 + τ_r/τ_a < a < 1 + b, got a = {a}, b = {b}, "
                f"τ_a/τ_r = {time_ratio}"
            )
        self.theta = float(phase_difference_rad)
        cycle = matsuoka_cycle(float(period_steps), float(a), float(b), float(c), float(time_ratio))
        self.cycle = cycle
        self.constants = (cycle.tau_r, cycle.tau_a, float(a), float(b), float(c))
        self.gain = amplitude / cycle.peak
        #: the cycle's phases 2π k / n, k = 0..n, and its states there
        self._phases = np.linspace(0.0, 2.0 * np.pi, cycle.states.shape[0])
        self._x1 = np.ascontiguousarray(cycle.states[:, 0])
        self._x2 = np.ascontiguousarray(cycle.states[:, 1])
        initial = np.arange(1, n + 1) * self.theta
        setting = (float(period_steps), self.theta, float(a), float(b), float(c))
        super().__init__(amplitude, initial, batch_size, 1, (*setting, float(time_ratio)))

    takes_lag = False  # the joints are not coupled: no lag to shift

    def _modulated(self) -> None:
        """This step's phase advance ω f_i (computed once per step)."""
        self._advance = self.omega if self._frequency is None else self.omega * self._frequency

    def _substep(self, phase: np.ndarray) -> np.ndarray:
        return phase + self._advance

    def _output(self, phase: np.ndarray) -> np.ndarray:
        on_cycle = np.mod(phase, 2.0 * np.pi)
        x1 = np.interp(on_cycle, self._phases, self._x1)
        x2 = np.interp(on_cycle, self._phases, self._x2)
        return (np.maximum(x1, 0.0) - np.maximum(x2, 0.0)) * self.gain

    @property
    def phase_rad(self) -> np.ndarray:
        """ψ_i, each joint's phase on the cycle past an upward crossing, (B, J), unwrapped."""
        return self.state

    @property
    def neurons(self) -> np.ndarray:
        """Each joint's (x1, x2, v1, v2, 1) at its phase, (B, J, 5), interpolated linearly."""
        on_cycle = np.mod(self.state, 2.0 * np.pi)
        columns = [np.interp(on_cycle, self._phases, column) for column in self.cycle.states.T]
        return np.stack(columns, axis=-1)


def make_generator(
    kind: str,
    n_joints: int,
    amplitude_deg: float,
    period_steps: float,
    phase_difference_deg: float,
    batch_size: int = 1,
    phase_oscillator_coupling_per_step: float = 0.5,
) -> Generator:
    """The generator ``kind`` (one of ``GENERATOR_NAMES``) at Table II's parameters.

    ``phase_oscillator_coupling_per_step`` is the phase-oscillator chain's w (the other
    generators ignore it).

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
        return PhaseOscillatorChain(
            amplitude, period_steps, theta, batch_size, phase_oscillator_coupling_per_step
        )
    if kind == "hopf":
        return HopfChain(amplitude, period_steps, theta, batch_size)
    if kind == "matsuoka":
        return MatsuokaOscillators(amplitude, period_steps, theta, batch_size)
    raise ValueError(
        f"controller.generator must be one of {', '.join(GENERATOR_NAMES)}, got {kind!r}"
    )
