"""Sources of the sensory input λ of the behaviour adapter (Fig. 1's high level).

Each maps what the sensor filter computed this step (s and S, shape (B, I)) to a
``FeedbackOutput``: the network input x it read, y and λ of shape (B, J):

- ``OpenLoop``: λ = 0, the plain linear gait (Ω stays 0);
- ``TouchReflex``: a hand-made reflex on the raw contacts s, the reference of NOTES.md;
- ``NeuralFeedback``: the paper's learned network (eqs. 5-7) on the module states S.

``SensoryFeedback`` declares what the controller uses of them. Two local rules act on the
generator instead of the offset (λ = 0), through ``modulate``, which the controller calls
after ``respond`` with the raw pad forces
(reference controllers beside the reflex, docs/feedback.md; they learn nothing):

- ``Tegotae``: each phase oscillator's own load slows or speeds its phase,
  dφ_i/dt = ω + (coupling) - σ N_i cos φ_i (Owaki et al. 2013, whose rule has no
  coupling term: ``controller.phase_oscillator_coupling_per_step = 0``);
- ``TouchAmplitude``: a joint next to a pad that lost touch swings wider,
  A_i (1 + κ_T a_i), a_i a leaky integrator of the share of its two pads off the ground.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

import numpy as np

from proleg.control.policy import GaussianPolicy


class FeedbackOutput(NamedTuple):
    """What a high level gives for one control step (unpacks as (x, y, λ)).

    Attributes:
        network_input: x, what it read, (B, I'): S, s, 1 - S (and the bias unit).
        mean: y, its deterministic output, (B, J).
        sensory_input: λ, what goes to the behaviour adapter (eq. 4), (B, J).
    """

    network_input: np.ndarray
    mean: np.ndarray
    sensory_input: np.ndarray


class GeneratorInput(NamedTuple):
    """What a local rule gives the generator for one control step (None: nothing).

    Attributes:
        phase_load: σ N_i, (B, J), rad per control step: the tegotae term -σ N_i cos φ_i
            of the phase-oscillator chain (``PhaseOscillatorChain.step``).
        amplitude_scale: 1 + κ_T a_i, (B, J): the factor on each joint's oscillation.
    """

    phase_load: np.ndarray | None = None
    amplitude_scale: np.ndarray | None = None


class SensoryFeedback(Protocol):
    """What the controller asks of a high level: every attribute and method it uses.

    The feedbacks here subclass it for its defaults (no offset of their own, no phase
    rule, no inertial input, nothing for the generator); any object with these members
    will do.

    Attributes:
        n_outputs: the width of λ: J (the offset, or J per target of
            ``controller.feedback``).
        drives_offset: λ is the offsets' (eq. 4) whatever the controller's other targets:
            a controller whose ``controller.feedback`` lacks ``offset`` refuses it.
        needs_phase: ``modulate`` feeds the oscillators' phases: it needs
            ``controller.generator = "phase_oscillator"``.
        sensor_inputs: the inputs it reads from the inertial sensor (``"pitch"``): the
            controller then needs an IMU filter and passes ``respond`` the pitch.
        clock_inputs: the inputs it reads from the controller's gait clock
            (``"gait_phase"``): the controller then passes ``respond`` the gait's phase
            as a fourth argument (else it calls ``respond`` with three).
    """

    n_outputs: int
    drives_offset: bool = False
    needs_phase: bool = False
    sensor_inputs: tuple[str, ...] = ()
    clock_inputs: tuple[str, ...] = ()

    def reset(self) -> None:
        """Start a new episode."""
        ...

    def respond(
        self,
        contact: np.ndarray,
        module_state: np.ndarray,
        pitch_input: np.ndarray | None = None,
        gait_phase_input: np.ndarray | None = None,
    ) -> FeedbackOutput:
        """(x, y, λ) for one control step.

        Args:
            contact: s of eq. 2, (B, I).
            module_state: S of eq. 3, (B, I).
            pitch_input: the IMU's scaled pitch, (B, I), when ``sensor_inputs`` lists
                "pitch"; else None.
            gait_phase_input: the gait's phase, (B, I) (``Controller.gait_phase_input``),
                when ``clock_inputs`` lists "gait_phase"; else None.
        """
        ...

    def modulate(
        self, force_n: np.ndarray, contact: np.ndarray, module_state: np.ndarray
    ) -> GeneratorInput | None:
        """What a local rule gives the generator this step, after ``respond``; None: nothing.

        Args:
            force_n: the raw pad forces R, (B, I), newtons.
            contact: s of eq. 2, (B, I).
            module_state: S of eq. 3, (B, I).
        """
        return None


class OpenLoop(SensoryFeedback):
    """No feedback: λ = y = 0, so Ω stays 0 and eq. 1 is the plain sine gait."""

    def __init__(self, n_outputs: int) -> None:
        self.n_outputs = int(n_outputs)

    def reset(self) -> None:
        """Nothing to reset: it has no state."""

    def respond(
        self,
        contact: np.ndarray,
        module_state: np.ndarray,
        pitch_input: np.ndarray | None = None,
        gait_phase_input: np.ndarray | None = None,
    ) -> FeedbackOutput:
        """λ = 0 for every joint."""
        zeros = np.zeros((module_state.shape[0], self.n_outputs))
        return FeedbackOutput(module_state, zeros, zeros.copy())


class TouchReflex(SensoryFeedback):
    """A reflex on raw touch that bridges dips (from ``../shared/NOTES.md``).

    λ_i = 1 when both pads next to joint i (pads i and i+1) are unloaded while some pad
    ahead (1..i-1) and some pad behind (i+2..I) are loaded; otherwise λ_i = 0. A positive
    offset bends the body concave up, so it pushes the unloaded middle down into the dip.
    Its λ is the offsets' (eq. 4): a controller refuses it where ``controller.feedback``
    does not list ``offset``.
    """

    #: λ is meant for the offset (eq. 4), whatever other targets the controller has
    drives_offset: bool = True

    def __init__(self, n_outputs: int) -> None:
        self.n_outputs = int(n_outputs)

    def reset(self) -> None:
        """Nothing to reset: it has no state."""

    def respond(
        self,
        contact: np.ndarray,
        module_state: np.ndarray,
        pitch_input: np.ndarray | None = None,
        gait_phase_input: np.ndarray | None = None,
    ) -> FeedbackOutput:
        """λ from the raw contacts s of this step."""
        touching = contact > 0
        n = self.n_outputs
        ahead = np.cumsum(touching, axis=1)[:, : n - 1] > 0  # any of pads 1..i-1, i = 2..n
        ahead = np.concatenate([np.zeros((touching.shape[0], 1), dtype=bool), ahead], axis=1)
        behind_counts = np.cumsum(touching[:, ::-1], axis=1)[:, ::-1]  # pads k..I
        behind = np.zeros_like(ahead)
        behind[:, : n - 1] = behind_counts[:, 2 : n + 1] > 0  # any of pads i+2..I
        free = ~touching[:, :n] & ~touching[:, 1 : n + 1]
        lam = (free & ahead & behind).astype(np.float64)
        return FeedbackOutput(contact, lam, lam.copy())


class NeuralFeedback(SensoryFeedback):
    """The paper's learned policy on the filtered module states S (eqs. 5-7).

    Attributes:
        sensor_inputs: the inputs it reads from the inertial sensor (``policy.inputs``:
            "pitch"), which the controller passes to ``respond``; () for the paper's.
        clock_inputs: the inputs it reads from the gait clock (``policy.inputs``:
            "gait_phase"), which the controller passes to ``respond``; () for the paper's.
    """

    def __init__(self, policy: GaussianPolicy) -> None:
        self.policy = policy
        self.n_outputs = policy.n_outputs
        self.sensor_inputs = policy.config.sensor_inputs
        self.clock_inputs = policy.config.clock_inputs

    def reset(self) -> None:
        """Start an episode (the held exploration noise is drawn anew)."""
        self.policy.reset()

    def respond(
        self,
        contact: np.ndarray,
        module_state: np.ndarray,
        pitch_input: np.ndarray | None = None,
        gait_phase_input: np.ndarray | None = None,
    ) -> FeedbackOutput:
        """(x, y, λ) of the network for S (or s, or 1 - S, or a list: ``policy.inputs``).

        Args:
            contact: s of eq. 2, (B, I).
            module_state: S of eq. 3, (B, I).
            pitch_input: the IMU's scaled pitch, (B, I) (``proleg.control.imu``); needed
                when ``policy.inputs`` lists "pitch".
            gait_phase_input: the gait's phase, (B, I) (``Controller.gait_phase_input``);
                needed when ``policy.inputs`` lists "gait_phase".
        """
        kind = self.policy.config.inputs
        if kind == "contact":
            return FeedbackOutput(*self.policy.act(contact))
        if kind == "loss_of_touch":
            return FeedbackOutput(*self.policy.act(1.0 - module_state))
        if kind == "module_state":
            return FeedbackOutput(*self.policy.act(module_state))
        parts = []
        for name in self.policy.config.input_names:  # concatenated in the listed order
            if name == "module_state":
                parts.append(module_state)
            elif name == "contact":
                parts.append(contact)
            elif name == "loss_of_touch":
                parts.append(1.0 - module_state)
            elif name == "pitch":
                if pitch_input is None:
                    raise ValueError("policy.inputs lists 'pitch' but no IMU pitch was given")
                parts.append(pitch_input)
            else:  # "gait_phase"
                if gait_phase_input is None:
                    raise ValueError("policy.inputs lists 'gait_phase' but no phase was given")
                parts.append(gait_phase_input)
        return FeedbackOutput(*self.policy.act(np.concatenate(parts, axis=1)))


def joint_load(force_n: np.ndarray, rest_force_n: float) -> np.ndarray:
    """N_i, the load of joint i: its two pads' mean force (pads i, i+1) over the rest force.

    1 for the robot at rest on flat ground (``rest_force_n`` = its weight over the I pads).

    Args:
        force_n: raw pad forces R, (B, I).
        rest_force_n: the force of one pad at rest, newtons (> 0).

    Returns:
        N, (B, I - 1).
    """
    return (force_n[:, :-1] + force_n[:, 1:]) / (2.0 * rest_force_n)


class Tegotae(SensoryFeedback):
    """Tegotae phase feedback (Owaki et al. 2013) on the phase-oscillator chain.

        dφ_i/dt = ω + Σ_j w sin(φ_j - φ_i - θ_ij) - σ N_i cos φ_i,

    N_i = ``joint_load``: the mean force of the two pads next to joint i over a pad's rest
    force (1 at rest on flat ground, 0 in the air). Uncoupled (w = 0), under a constant
    load σ N_i > ω a joint stops at the stable zero of ω - σ N_i cos φ_i,
    φ_i = -arccos(ω/(σ N_i)) (mod 2π: sin φ_i < 0, where the slope σ N_i sin φ_i of the
    rate is negative; the zero +arccos(ω/(σ N_i)) is unstable), which tends to 3π/2
    (-π/2) as σ N_i grows; under σ N_i < ω it still runs, slowest near φ = 0, with the
    period 2π/√(ω² - (σ N_i)²) (Adler's equation); a joint in the air runs at ω. In the
    coupled chain the coupling terms move those zeros. Offsets stay 0 (λ = 0). Needs
    ``controller.generator = "phase_oscillator"``.

    The chain's coupling w (``controller.phase_oscillator_coupling_per_step``, 0.5 by
    default: five times σ) is not Owaki's: his oscillators are coupled only through the
    body. w = 0 is his rule, dφ_i/dt = ω - σ N_i cos φ_i, each joint on its own.

    Args:
        n_outputs: J.
        rest_force_n: a pad's force at rest (the robot's weight over its pads), newtons.
        gain_per_step: σ in rad per control step at N = 1 (0.1: 2 rad/s at 0.05 s a step,
            a third of ω = 2π/T for T = 20).
    """

    needs_phase: bool = True

    def __init__(self, n_outputs: int, rest_force_n: float, gain_per_step: float = 0.1) -> None:
        self.n_outputs = int(n_outputs)
        self.rest_force_n = float(rest_force_n)
        if not np.isfinite(self.rest_force_n) or self.rest_force_n <= 0:
            raise ValueError(f"rest_force_n must be > 0, got {rest_force_n}")
        self.gain = float(gain_per_step)

    def reset(self) -> None:
        """Nothing to reset: it has no state."""

    def respond(
        self,
        contact: np.ndarray,
        module_state: np.ndarray,
        pitch_input: np.ndarray | None = None,
        gait_phase_input: np.ndarray | None = None,
    ) -> FeedbackOutput:
        """λ = 0: the rule acts on the phase, not the offset."""
        zeros = np.zeros((contact.shape[0], self.n_outputs))
        return FeedbackOutput(contact, zeros, zeros.copy())

    def modulate(
        self, force_n: np.ndarray, contact: np.ndarray, module_state: np.ndarray
    ) -> GeneratorInput:
        """σ N_i from this step's raw pad forces."""
        return GeneratorInput(phase_load=self.gain * joint_load(force_n, self.rest_force_n))


class TouchAmplitude(SensoryFeedback):
    """A touch-to-amplitude rule: joints next to a pad off the ground swing wider.

        a_i ← a_i + (1 - e^(-1/τ)) ((2 - s_i - s_(i+1))/2 - a_i),   A_i ← A_i (1 + κ_T a_i),

    a_i the share of joint i's two pads without contact (s of eq. 2), smoothed like eq. 4
    (τ in control steps). With κ_T = 1 a joint whose pads are both in the air swings at
    2 A (40° for Table II); on flat ground (all pads touching) the gait is eq. 1's.
    Offsets stay 0 (λ = 0). Works with every generator (it scales the oscillation).

    Args:
        n_outputs: J.
        batch_size: B.
        gain: κ_T (>= 0), the rule's own constant, not ``controller.amplitude_gain``
            (1 went farthest of 0.25, 0.5 and 1 on one climb episode).
        tau_steps: τ of the smoothing, control steps (> 0).
    """

    def __init__(
        self, n_outputs: int, batch_size: int, gain: float = 1.0, tau_steps: float = 5.0
    ) -> None:
        self.n_outputs = int(n_outputs)
        if not np.isfinite(gain) or gain < 0:
            raise ValueError(f"gain must be >= 0, got {gain}")
        if not np.isfinite(tau_steps) or tau_steps <= 0:
            raise ValueError(f"tau_steps must be > 0, got {tau_steps}")
        self.gain = float(gain)
        self.smoothing = float(-np.expm1(-1.0 / tau_steps))
        self.share = np.zeros((int(batch_size), self.n_outputs))

    def reset(self) -> None:
        """Back to a = 0: the plain gait."""
        self.share[...] = 0.0

    def respond(
        self,
        contact: np.ndarray,
        module_state: np.ndarray,
        pitch_input: np.ndarray | None = None,
        gait_phase_input: np.ndarray | None = None,
    ) -> FeedbackOutput:
        """λ = 0: the rule acts on the amplitude, not the offset."""
        zeros = np.zeros((contact.shape[0], self.n_outputs))
        return FeedbackOutput(contact, zeros, zeros.copy())

    def modulate(
        self, force_n: np.ndarray, contact: np.ndarray, module_state: np.ndarray
    ) -> GeneratorInput:
        """1 + κ_T a_i after this step's contacts s."""
        off = 1.0 - 0.5 * (contact[:, :-1] + contact[:, 1:])
        self.share += self.smoothing * (off - self.share)
        return GeneratorInput(amplitude_scale=1.0 + self.gain * self.share)
