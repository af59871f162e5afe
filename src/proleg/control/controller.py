"""The whole controller of Fig. 1: raw pad forces in, joint targets out, once per step.

Data flows one way: sensor filter (eqs. 2-3) → high level (λ) → behaviour adapter (eq. 4)
→ rhythm generator (eq. 1's sine by default; ``generators`` for the others).

**Feedback targets** (``controller.feedback``, docs/feedback.md): the high level's outputs drive
the listed targets, J outputs each, in the listed order: λ = (λ^(1), ..., λ^(K)), (B, J K).
Each block goes through its own leaky integrator (eq. 4's exact zero-order-hold step with
its own τ, ``behaviour_adapter``), u_i ← u_i + (1 - e^(-1/τ)) (clip(λ_i, -1, 1) - u_i):

- ``offset``: Ω_i → A_i λ_i, eq. 4 itself (the paper; the default, ``["offset"]``);
- ``amplitude``: osc_i × (1 + κ_A u_i^A), κ_A = ``amplitude_gain`` in [0, 1]: a held
  λ^A = 1 settles at the amplitude A (1 + κ_A); every generator;
- ``phase_difference``: the lag between joints i and i+1 becomes θ + κ_θ u_i^θ (i = 1..J-1;
  the J-th output of the block drives nothing), κ_θ = ``phase_difference_gain_deg`` in
  [0°, 180°]: the sine's phases become 2πt/T + iθ + κ_θ Σ_(k<i) u_k^θ, the phase-oscillator
  and Hopf chains' coupling biases θ + κ_θ u_i^θ (they lock to them at the coupling's rate);
  not Matsuoka's (its joints are not coupled: refused);
- ``phase``: each oscillator's frequency ω (1 + κ_φ u_i^φ), κ_φ = ``phase_gain`` in [0, 1)
  (frequency feedback, like tegotae's phase term): phase_oscillator, hopf and matsuoka
  (its time scaled); the sine's phase 2πt/T is a function of t alone: refused.

Where the period is no longer fixed (``phase``, or the tegotae rule), the sensor filter's
window kT and the gym observation's gait phase (sin, cos of 2πt/T) keep the nominal
T = ``period_steps``: eq. 3's window stays k T control steps whatever the oscillators do.
A high level with J outputs (the open loop, the reflex, the local rules) under several
targets drives the offset (which must be listed); the other targets are held at λ = 0.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np

from proleg.control._checks import MAX_FORCE_N, all_finite, batch_array, bounded, positive
from proleg.control.behaviour_adapter import BehaviourAdapter, LeakyIntegrator
from proleg.control.feedback import GeneratorInput, SensoryFeedback
from proleg.control.generators import GENERATOR_NAMES, GeneratorKind, make_generator
from proleg.control.imu import ImuFilter, ImuStep
from proleg.control.sensor_filter import SensorFilter
from proleg.control.sinusoidal_generator import SinusoidalGenerator

FeedbackTarget = Literal["offset", "amplitude", "phase_difference", "phase"]
#: The targets ``controller.feedback`` may list, the paper's first.
FEEDBACK_TARGETS: tuple[str, ...] = get_args(FeedbackTarget)
#: The generators whose oscillators' frequency the ``phase`` target can drive.
PHASE_GENERATORS = ("phase_oscillator", "hopf", "matsuoka")
#: The generators whose neighbour lag the ``phase_difference`` target can drive.
LAG_GENERATORS = ("sine", "phase_oscillator", "hopf")
#: The longest gait period and τ, in control steps: an episode's most steps
#: (``proleg.world.task.MAX_STEPS``); a period that long never completes within one.
MAX_PERIOD_STEPS = 1_000_000
#: The largest neighbour lag θ, either way (degrees): one more period is the same lag.
MAX_PHASE_DIFFERENCE_DEG = 360.0
#: The longest window of eq. 3, in gait periods.
MAX_FILTER_K = 1000


@dataclass(frozen=True)
class ControllerConfig:
    """Table II and the sensor filter's constants.

    Attributes:
        amplitude_deg: A, the amplitude of every generator (Table II: 20°).
        period_steps: T, control steps per gait period (Table II: 20).
        phase_difference_deg: θ (Table II: 2π/3 = 120°); > 0 runs the wave tail to head.
        tau_steps: τ of eq. 4 in control steps (Table II: 5).
        touch_threshold_n: Θ of eq. 2 in newtons.
        filter_k: k of eq. 3, the window length in gait periods.
        generator: the rhythm generator that Ω is added to: "sine" (eq. 1, the paper),
            "phase_oscillator", "hopf" or "matsuoka" (``proleg.control.generators``), each
            at amplitude A, period T and neighbour lag θ.
        feedback: the targets the high level's outputs drive (module docstring), J
            outputs each in this order: "offset" (eq. 4, the paper: the default),
            "amplitude", "phase_difference", "phase"; a TOML list, e.g.
            ``["offset", "amplitude"]`` (2J outputs).
        amplitude_gain: κ_A of the amplitude target, in [0, 1]: A_i (1 + κ_A u_i^A).
        amplitude_tau_steps: τ of the amplitude target's smoothing, control steps.
        phase_difference_gain_deg: κ_θ of the phase_difference target, in [0, 180]°:
            the neighbour lag θ + κ_θ u_i^θ.
        phase_difference_tau_steps: τ of the phase_difference target's smoothing.
        phase_gain: κ_φ of the phase target, in [0, 1): each oscillator's frequency
            ω (1 + κ_φ u_i^φ).
        phase_tau_steps: τ of the phase target's smoothing, control steps.
        phase_oscillator_coupling_per_step: w of the phase-oscillator chain (``generator
            = "phase_oscillator"``; the other generators ignore it), rad per control step,
            in [0, 1] (the chain's fastest mode relaxes at up to 4w, which its 2 midpoint
            substeps of half a step follow stably up to w = 1): 0.5 (10 rad/s), the
            default; 0 leaves the oscillators uncoupled, which makes the tegotae rule
            Owaki's dφ_i/dt = ω - σ N_i cos φ_i, and is refused under the
            ``phase_difference`` target (no coupling to shift).

    T and each τ are at most ``MAX_PERIOD_STEPS`` (10⁶), θ within ±``MAX_PHASE_DIFFERENCE_DEG``
    (360°), k at most ``MAX_FILTER_K`` (1000) and Θ at most ``MAX_FORCE_N`` (1e5 N).
    """

    amplitude_deg: float = 20.0
    period_steps: int = 20
    phase_difference_deg: float = 120.0
    tau_steps: float = 5.0
    touch_threshold_n: float = 0.5
    filter_k: int = 1
    generator: GeneratorKind = "sine"
    feedback: tuple[FeedbackTarget, ...] = ("offset",)
    amplitude_gain: float = 0.5
    amplitude_tau_steps: float = 5.0
    phase_difference_gain_deg: float = 30.0
    phase_difference_tau_steps: float = 5.0
    phase_gain: float = 0.25
    phase_tau_steps: float = 5.0
    phase_oscillator_coupling_per_step: float = 0.5

    def __post_init__(self) -> None:
        if not np.isfinite(self.amplitude_deg) or not 0 <= self.amplitude_deg <= 90:
            raise ValueError(
                f"controller.amplitude_deg must be in [0, 90], got {self.amplitude_deg}"
            )
        if int(self.period_steps) != self.period_steps or self.period_steps <= 0:
            raise ValueError(
                f"controller.period_steps must be an integer > 0, got {self.period_steps}"
            )
        if not np.isfinite(self.phase_difference_deg):
            raise ValueError("controller.phase_difference_deg must be finite")
        positive("controller.tau_steps", self.tau_steps)
        if not np.isfinite(self.touch_threshold_n) or self.touch_threshold_n < 0:
            raise ValueError(
                f"controller.touch_threshold_n must be >= 0, got {self.touch_threshold_n}"
            )
        if int(self.filter_k) != self.filter_k or self.filter_k < 1:
            raise ValueError(f"controller.filter_k must be an integer >= 1, got {self.filter_k}")
        if self.generator not in GENERATOR_NAMES:
            raise ValueError(
                f"controller.generator must be one of {', '.join(GENERATOR_NAMES)}, "
                f"got {self.generator!r}"
            )
        coupling = self.phase_oscillator_coupling_per_step
        if not np.isfinite(coupling) or not 0 <= coupling <= 1:
            raise ValueError(
                f"controller.phase_oscillator_coupling_per_step must be in [0, 1], got {coupling}"
            )
        self._check_feedback()
        self._check_bounds()

    def _check_bounds(self) -> None:
        """The upper bounds of the gait's times, lag and threshold (their sign checked before)."""
        in_steps = ("period_steps", "tau_steps", "amplitude_tau_steps")
        for key in (*in_steps, "phase_difference_tau_steps", "phase_tau_steps"):
            bounded(f"controller.{key}", getattr(self, key), 0, MAX_PERIOD_STEPS, "steps", True)
        lag = MAX_PHASE_DIFFERENCE_DEG
        bounded("controller.phase_difference_deg", self.phase_difference_deg, -lag, lag, "°")
        bounded("controller.touch_threshold_n", self.touch_threshold_n, 0, MAX_FORCE_N, "N")
        bounded("controller.filter_k", self.filter_k, 1, MAX_FILTER_K, "periods")

    def _check_feedback(self) -> None:
        """The targets, their gains and τ's, and whether the generator can take them."""
        targets = self.feedback
        if isinstance(targets, str) or not isinstance(targets, list | tuple):
            raise ValueError(
                f"controller.feedback must be a list of {', '.join(FEEDBACK_TARGETS)}, "
                f"got {targets!r}"
            )
        targets = tuple(targets)
        if (
            not targets
            or any(t not in FEEDBACK_TARGETS for t in targets)
            or len(set(targets)) != len(targets)
        ):
            raise ValueError(
                f"controller.feedback must list distinct targets of "
                f"{', '.join(FEEDBACK_TARGETS)} (at least one), got {list(targets)!r}"
            )
        object.__setattr__(self, "feedback", targets)
        for key, high in (("amplitude_gain", 1.0), ("phase_difference_gain_deg", 180.0)):
            value = getattr(self, key)
            if not np.isfinite(value) or not 0 <= value <= high:
                raise ValueError(f"controller.{key} must be in [0, {high:g}], got {value}")
        if not np.isfinite(self.phase_gain) or not 0 <= self.phase_gain < 1:
            raise ValueError(f"controller.phase_gain must be in [0, 1), got {self.phase_gain}")
        for key in ("amplitude_tau_steps", "phase_difference_tau_steps", "phase_tau_steps"):
            positive(f"controller.{key}", getattr(self, key))
        if "phase" in targets and self.generator not in PHASE_GENERATORS:
            raise ValueError(
                f"controller.feedback lists 'phase' (each oscillator's frequency), but "
                f"controller.generator = {self.generator!r} has no phase of its own (eq. 1's "
                f"is 2πt/T): use {', '.join(map(repr, PHASE_GENERATORS))}"
            )
        if "phase_difference" in targets and self.generator not in LAG_GENERATORS:
            raise ValueError(
                f"controller.feedback lists 'phase_difference', but controller.generator = "
                f"{self.generator!r} has no coupling between joints to shift: use "
                f"{', '.join(map(repr, LAG_GENERATORS))}"
            )
        if (
            "phase_difference" in targets
            and self.generator == "phase_oscillator"
            and self.phase_oscillator_coupling_per_step == 0
        ):
            raise ValueError(
                "controller.feedback lists 'phase_difference', but the phase oscillators are "
                "uncoupled (controller.phase_oscillator_coupling_per_step = 0): no coupling "
                "between joints to shift"
            )

    @property
    def is_paper_feedback(self) -> bool:
        """Whether the outputs drive the offset alone (eq. 4, the paper)."""
        return self.feedback == ("offset",)


@dataclass(slots=True)
class ControlStep:
    """What the controller computed in one control step, each (B, ·).

    Attributes:
        step: the control step t.
        force_n: raw pad forces R (B, I).
        contact: s of eq. 2 (B, I).
        module_state: S of eq. 3 (B, I).
        network_input: x, the input units the high level read (B, I'): S, s or 1 - S, with
            the bias unit if any.
        mean: y of eq. 5 (B, J).
        sensory_input: λ of eq. 7 (B, J).
        offset_rad: Ω of eq. 4 (B, J).
        target_rad: φ of eq. 1 (B, J): the generator's oscillation plus Ω.
        imu: the inertial sensor's noisy readings and filtered pitch (``ImuStep``), or
            None for a controller without IMU filter.
        targets: for a controller whose outputs drive more than the offset
            (``controller.feedback``), each target's smoothed state u, (B, J), by name
            (the offset's is Ω itself); None for the paper's ``["offset"]``.
    """

    step: int
    force_n: np.ndarray
    contact: np.ndarray
    module_state: np.ndarray
    network_input: np.ndarray
    mean: np.ndarray
    sensory_input: np.ndarray
    offset_rad: np.ndarray
    target_rad: np.ndarray
    imu: ImuStep | None = None
    targets: dict[str, np.ndarray] | None = None


class Controller:
    """Fig. 1 for a batch of B robots with I touch pads and J joints.

    Args:
        config: Table II's parameters.
        n_joints: J.
        n_modules: I, the number of touch pads.
        feedback: the high level producing λ (open loop, reflex or the learned policy):
            J outputs per target of ``config.feedback`` (J K), or J (the offset alone,
            the other targets held at λ = 0: the reference controllers).
        batch_size: B.
        imu: the inertial sensor's noise and pitch filter (``proleg.control.imu``), for a
            robot with IMUs (``robot.imu``); ``step`` then takes their readings. A
            feedback whose ``sensor_inputs`` name the IMU's pitch needs it.
    """

    def __init__(
        self,
        config: ControllerConfig,
        n_joints: int,
        n_modules: int,
        feedback: SensoryFeedback,
        batch_size: int = 1,
        imu: ImuFilter | None = None,
    ) -> None:
        targets = config.feedback
        width = n_joints * len(targets)
        if "offset" not in targets and (
            feedback.drives_offset or (feedback.n_outputs == n_joints and width != n_joints)
        ):
            raise ValueError(
                f"{type(feedback).__name__} drives the offset (eq. 4) with its {n_joints} "
                f"outputs: controller.feedback must list 'offset', got {list(targets)}"
            )
        if feedback.n_outputs != width and not (
            feedback.n_outputs == n_joints and "offset" in targets
        ):
            message = f"feedback has {feedback.n_outputs} outputs for {n_joints} joints"
            if not config.is_paper_feedback:
                message += (
                    f" and the {len(targets)} targets of controller.feedback "
                    f"{list(targets)} (expected {width})"
                )
            raise ValueError(message)
        #: λ's width: J outputs per target
        self.n_outputs = width
        #: the feedback's λ is padded with zeros to the targets' width (a J-output one)
        self._pad = feedback.n_outputs != width
        self.config = config
        self.batch_size = int(batch_size)
        self.n_modules = int(n_modules)
        self.generator = make_generator(
            config.generator,
            n_joints,
            config.amplitude_deg,
            config.period_steps,
            config.phase_difference_deg,
            batch_size,
            config.phase_oscillator_coupling_per_step,
        )
        self.sensor_filter = SensorFilter(
            n_modules, config.touch_threshold_n, config.period_steps, config.filter_k, batch_size
        )
        self.adapter = BehaviourAdapter(self.generator.amplitude_rad, config.tau_steps, batch_size)
        #: the other targets' leaky integrator (eq. 4 with A = 1, a τ per target), over
        #: their blocks of λ side by side; None for the paper's ["offset"]
        self.target_adapter: LeakyIntegrator | None = None
        self._others = tuple(name for name in targets if name != "offset")
        self._offset_columns: slice | None = None
        if not config.is_paper_feedback:
            taus = {
                "amplitude": config.amplitude_tau_steps,
                "phase_difference": config.phase_difference_tau_steps,
                "phase": config.phase_tau_steps,
            }
            columns = np.arange(width).reshape(len(targets), n_joints)
            others = np.concatenate([columns[targets.index(name)] for name in self._others])
            #: their columns of λ: a slice (a view, not a gather) where they are side by side
            self._other_columns: slice | np.ndarray = (
                slice(int(others[0]), int(others[-1]) + 1)
                if np.array_equal(others, np.arange(others[0], others[-1] + 1))
                else others
            )
            if "offset" in targets:
                k = targets.index("offset")
                self._offset_columns = slice(k * n_joints, (k + 1) * n_joints)
            tau = np.repeat([taus[name] for name in self._others], n_joints)
            self.target_adapter = LeakyIntegrator(tau, batch_size)
        self._lag_gain_rad = float(np.deg2rad(config.phase_difference_gain_deg))
        if feedback.needs_phase and config.generator != "phase_oscillator":
            raise ValueError(
                f"{type(feedback).__name__} feeds the oscillators' phases: it needs "
                f"controller.generator = 'phase_oscillator', got {config.generator!r}"
            )
        self.feedback = feedback
        self._sensor_inputs = tuple(feedback.sensor_inputs)
        if self._sensor_inputs and imu is None:
            raise ValueError(
                f"policy.inputs lists {', '.join(map(repr, self._sensor_inputs))}, read from "
                "the inertial sensor, but the robot has none (set robot.imu = true)"
            )
        if imu is not None and (imu.batch_size, imu.n_modules) != (batch_size, n_modules):
            raise ValueError(
                f"the IMU filter is for {imu.batch_size} robots of {imu.n_modules} modules, "
                f"the controller for {batch_size} of {n_modules}"
            )
        self.imu = imu
        self._clock_inputs = tuple(feedback.clock_inputs)
        # the gait clock of ``gait_phase_input``: eq. 1's 2π/T and m θ for m = 1..I
        self._clock_rate = 2.0 * np.pi / float(config.period_steps)
        self._module_phase = np.arange(1, n_modules + 1) * float(
            np.deg2rad(config.phase_difference_deg)
        )
        self._gait_phase: dict[int, np.ndarray] = {}
        self.t = 0
        self.last: ControlStep | None = None
        self._target_state: dict[str, np.ndarray] = {}

    @property
    def n_joints(self) -> int:
        """Number of joints J."""
        return self.generator.n_joints

    def reset(self) -> None:
        """Back to step 0, Ω = 0, the filter in "periodic touch", the generator at step 0."""
        self.sensor_filter.reset()
        self.generator.reset()
        self.adapter.reset()
        if self.target_adapter is not None:
            self.target_adapter.reset()
        self.feedback.reset()
        if self.imu is not None:
            self.imu.reset()
        self.t = 0
        self.last = None

    def sense(self, force_n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The sensor filter of Fig. 1 (eqs. 2-3) on the raw pad forces of step t.

        ``step`` is ``sense``, the high level, then ``act``; a caller whose high level is
        elsewhere (a Gymnasium agent) calls the two halves itself.

        Args:
            force_n: raw pad forces R, shape (B, I), newtons.

        Returns:
            (s, S): the instantaneous contacts and module states, each (B, I).
        """
        force = batch_array("force_n", force_n, self.n_modules, self.batch_size)
        return self.sensor_filter.update(force)

    def act(
        self, sensory_input: np.ndarray, generator_input: GeneratorInput | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """The behaviour adapter (eq. 4) and the generator (eq. 1) under λ; t advances.

        Under several targets (``controller.feedback``) λ is (B, J K), J per target in
        the listed order, each block through its own adapter (module docstring).

        Args:
            sensory_input: λ, shape (B, J) (B, J K under K targets), clipped to [-1, 1].
            generator_input: a local rule's phase load and amplitude factor for this
                step (``feedback.GeneratorInput``), or None (the paper's controller).

        Returns:
            (Ω, φ): the offsets and the joint targets in radians, each (B, J).

        Raises:
            ValueError: λ of the wrong shape or with non-finite values.
        """
        lam = np.asarray(sensory_input, dtype=np.float64)
        expected = (self.batch_size, self.n_outputs)
        if lam.shape != expected or not all_finite(lam):
            raise ValueError(
                f"sensory_input of shape {lam.shape} with non-finite values or the wrong "
                f"shape (expected {expected}, finite)"
            )
        return self._act(lam, generator_input)

    def _act(
        self, lam: np.ndarray, generator_input: GeneratorInput | None
    ) -> tuple[np.ndarray, np.ndarray]:
        """``act`` on a λ of the right shape, unchecked (``step``'s own feedback's)."""
        if self.target_adapter is not None:
            return self._act_targets(lam, generator_input)
        offset = self.adapter.update(lam)
        if generator_input is None:
            target = self.generator.step(self.t) + offset  # eq. 1: oscillation + Ω
        else:
            if generator_input.phase_load is None:
                oscillation = self.generator.step(self.t)
            else:
                oscillation = self.generator.step(self.t, generator_input.phase_load)
            if generator_input.amplitude_scale is not None:
                oscillation = oscillation * generator_input.amplitude_scale
            target = oscillation + offset
        self.t += 1
        return offset, target

    def _act_targets(
        self, lam: np.ndarray, generator_input: GeneratorInput | None
    ) -> tuple[np.ndarray, np.ndarray]:
        """``act`` under several targets: each block of λ through its adapter."""
        n = self.n_joints
        assert self.target_adapter is not None
        if self._offset_columns is None:
            offset = np.zeros_like(self.adapter.offset_rad)
        else:
            offset = self.adapter.update(lam[:, self._offset_columns])
        other = self.target_adapter.update(lam[:, self._other_columns])
        state = {name: other[:, k * n : (k + 1) * n] for k, name in enumerate(self._others)}
        state["offset"] = offset
        lag = state.get("phase_difference")
        lag_shift = None if lag is None else self._lag_gain_rad * lag[:, : n - 1]
        phase = state.get("phase")
        frequency = None if phase is None else 1.0 + self.config.phase_gain * phase
        load = None if generator_input is None else generator_input.phase_load
        if isinstance(self.generator, SinusoidalGenerator):
            if lag_shift is None:
                oscillation = self.generator.step(self.t)
            else:
                oscillation = self.generator.shifted_oscillation_rad(self.t, lag_shift)
        else:
            if frequency is not None or lag_shift is not None:
                self.generator.modulate(frequency, lag_shift)
            if load is None:
                oscillation = self.generator.step(self.t)
            else:
                oscillation = self.generator.step(self.t, load)
        amplitude = state.get("amplitude")
        if amplitude is not None:
            oscillation = oscillation * (1.0 + self.config.amplitude_gain * amplitude)
        if generator_input is not None and generator_input.amplitude_scale is not None:
            oscillation = oscillation * generator_input.amplitude_scale
        self.t += 1
        self._target_state = state
        return offset, oscillation + offset

    def gait_phase_input(self, t: int) -> np.ndarray:
        """Where the gait is at step t: sin(2π (t mod T)/T + m θ), m = 1..I, as (B, I).

        The network's "gait_phase" input (``policy.inputs``): eq. 1's phase of joint m for
        the J joints and one more, from the controller's clock (T =
        ``controller.period_steps``, θ = ``controller.phase_difference_deg``), so the
        sinusoidal generator's own phase; the same for every robot of the batch. Read-only,
        kept per residue t mod T.
        """
        residue = t % self.config.period_steps  # (an integer: checked in the config)
        value = self._gait_phase.get(residue)
        if value is None:
            phase = float(residue) * self._clock_rate + self._module_phase
            value = np.broadcast_to(np.sin(phase), (self.batch_size, self.n_modules))
            self._gait_phase[residue] = value
        return value

    def sense_imu(self, imu_reading: tuple[np.ndarray, np.ndarray] | None) -> ImuStep | None:
        """The IMU filter on step t's readings (accelerometers, gyros), each (B, I, 3).

        Returns:
            The ``ImuStep``, or None for a controller without IMU filter.

        Raises:
            ValueError: the controller has an IMU filter and no readings were given.
        """
        if self.imu is None:
            return None
        if imu_reading is None:
            raise ValueError("the controller filters an IMU: step needs its readings")
        return self.imu.update(*imu_reading)

    def step(
        self, force_n: np.ndarray, imu_reading: tuple[np.ndarray, np.ndarray] | None = None
    ) -> np.ndarray:
        """One control step of Fig. 1: ``sense``, the high level's λ, ``act``.

        Args:
            force_n: raw pad forces R, shape (B, I), newtons.
            imu_reading: the accelerometers (m/s²) and gyros (rad/s) of the I segments,
                each (B, I, 3), for a controller with an IMU filter (else ignored).

        Returns:
            Joint targets φ in radians, shape (B, J). ``self.last`` holds every quantity.
        """
        force = batch_array("force_n", force_n, self.n_modules, self.batch_size)
        contact, state = self.sensor_filter.update(force)
        inertial = self.sense_imu(imu_reading) if self.imu is not None else None
        pitch = None
        if self._sensor_inputs:
            assert inertial is not None  # checked in __init__
            pitch = inertial.pitch_input
        if self._clock_inputs:
            gait = self.gait_phase_input(self.t)
            network_input, mean, lam = self.feedback.respond(contact, state, pitch, gait)
        else:
            network_input, mean, lam = self.feedback.respond(contact, state, pitch)
        drive = self.feedback.modulate(force, contact, state)
        t = self.t
        if self._pad:  # a J-output high level drives the offset; the other targets rest
            full = np.zeros((self.batch_size, self.n_outputs))
            full[:, self._offset_columns] = lam
            offset, target = self._act(full, drive)
        elif lam.shape != (self.batch_size, self.n_outputs):
            offset, target = self.act(lam, drive)  # raises, naming the shape
        else:  # λ of the checked inputs through the feedback: not checked again
            offset, target = self._act(lam, drive)
        self.last = ControlStep(
            t, force, contact, state, network_input, mean, lam, offset, target, inertial
        )
        if self.target_adapter is not None:
            self.last.targets = self._target_state
        return target
