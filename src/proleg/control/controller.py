"""The whole controller of Fig. 1: raw pad forces in, joint targets out, once per step.

Data flows one way: sensor filter (eqs. 2-3) → high level (λ) → behaviour adapter (eq. 4)
→ rhythm generator (eq. 1's sine by default; ``generators`` for the others).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from proleg.control._checks import batch_array, positive
from proleg.control.behaviour_adapter import BehaviourAdapter
from proleg.control.feedback import GeneratorInput, SensoryFeedback
from proleg.control.generators import GENERATOR_NAMES, GeneratorKind, make_generator
from proleg.control.imu import ImuFilter, ImuStep
from proleg.control.sensor_filter import SensorFilter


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
    """

    amplitude_deg: float = 20.0
    period_steps: int = 20
    phase_difference_deg: float = 120.0
    tau_steps: float = 5.0
    touch_threshold_n: float = 0.5
    filter_k: int = 1
    generator: GeneratorKind = "sine"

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


class Controller:
    """Fig. 1 for a batch of B robots with I touch pads and J joints.

    Args:
        config: Table II's parameters.
        n_joints: J.
        n_modules: I, the number of touch pads.
        feedback: the high level producing λ (open loop, reflex or the learned policy).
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
        if feedback.n_outputs != n_joints:
            raise ValueError(f"feedback has {feedback.n_outputs} outputs for {n_joints} joints")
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
        )
        self.sensor_filter = SensorFilter(
            n_modules, config.touch_threshold_n, config.period_steps, config.filter_k, batch_size
        )
        self.adapter = BehaviourAdapter(self.generator.amplitude_rad, config.tau_steps, batch_size)
        if getattr(feedback, "needs_phase", False) and config.generator != "phase_oscillator":
            raise ValueError(
                f"{type(feedback).__name__} feeds the oscillators' phases: it needs "
                f"controller.generator = 'phase_oscillator', got {config.generator!r}"
            )
        self.feedback = feedback
        self._modulate = getattr(feedback, "modulate", None)
        self._sensor_inputs = tuple(getattr(feedback, "sensor_inputs", ()))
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
        self.t = 0
        self.last: ControlStep | None = None

    @property
    def n_joints(self) -> int:
        """Number of joints J."""
        return self.generator.n_joints

    def reset(self) -> None:
        """Back to step 0, Ω = 0, the filter in "periodic touch", the generator at step 0."""
        self.sensor_filter.reset()
        self.generator.reset()
        self.adapter.reset()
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

        Args:
            sensory_input: λ, shape (B, J), clipped to [-1, 1].
            generator_input: a local rule's phase load and amplitude factor for this
                step (``feedback.GeneratorInput``), or None (the paper's controller).

        Returns:
            (Ω, φ): the offsets and the joint targets in radians, each (B, J).

        Raises:
            ValueError: λ of the wrong shape or with non-finite values.
        """
        lam = np.asarray(sensory_input, dtype=np.float64)
        if lam.shape != self.adapter.offset_rad.shape or not np.isfinite(lam).all():
            raise ValueError(
                f"sensory_input of shape {lam.shape} with non-finite values or the wrong "
                f"shape (expected {self.adapter.offset_rad.shape}, finite)"
            )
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
        if self._sensor_inputs:
            assert inertial is not None  # checked in __init__
            network_input, mean, lam = self.feedback.respond(contact, state, inertial.pitch_input)
        else:
            network_input, mean, lam = self.feedback.respond(contact, state)
        drive = None if self._modulate is None else self._modulate(force, contact, state)
        t = self.t
        offset, target = self.act(lam, drive)
        self.last = ControlStep(
            t, force, contact, state, network_input, mean, lam, offset, target, inertial
        )
        return target
