"""Episodes: B worlds and B controllers stepped together, one control step at a time.

Each control step: read the pads → controller (Fig. 1) → servo targets → one native
``Batch.step`` of ``physics.substeps`` MuJoCo steps. The runner measures what eq. 10 needs
(centre-of-mass displacement, mean module state) and the crossing, and can record every
per-step quantity for plots (off while training).
"""

from __future__ import annotations

import functools
import os
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from proleg.control import (
    Controller,
    ControllerConfig,
    ControlStep,
    GaussianPolicy,
    NeuralFeedback,
    OpenLoop,
    PolicyConfig,
    SensoryFeedback,
    TouchReflex,
)
from proleg.control.feedback import Tegotae, TouchAmplitude
from proleg.control.imu import ImuFilter, accelerometer_pitch_rad, imu_generators
from proleg.formats.policy_file import load_policy
from proleg.world.physics import PhysicsConfig
from proleg.world.reward import EpisodeResult
from proleg.world.robot import RobotConfig
from proleg.world.simulation import Simulation, default_threads
from proleg.world.task import (
    FALL_DEPTH_M,
    StepKernel,
    Task,
    WorldConfig,
    off_track,
    success_line_m,
)
from proleg.world.terrain import TerrainConfig

__all__ = [
    "FALL_DEPTH_M",
    "EpisodeRunner",
    "Recording",
    "flat_speed",
    "lane_slices",
    "off_track",
]

#: Called after each control step with the controller's quantities and the (B,) mask of the
#: worlds still on the track.
StepCallback = Callable[[ControlStep, np.ndarray], None]


def lane_slices(batch_size: int, lanes: int) -> list[slice]:
    """The worlds 0..B-1 cut into ``lanes`` contiguous slices (at most B), as even as possible.

    The first ``B mod lanes`` slices have one world more (``numpy.array_split``'s rule).
    """
    if batch_size < 1 or lanes < 1:
        raise ValueError(f"batch_size and lanes must be >= 1, got {batch_size} and {lanes}")
    lanes = min(lanes, batch_size)
    size, extra = divmod(batch_size, lanes)
    bounds = [0]
    for k in range(lanes):
        bounds.append(bounds[-1] + size + (k < extra))
    return [slice(a, b) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]


@dataclass(frozen=True)
class Recording:
    """Every per-step quantity of one episode, for B worlds: arrays of shape (B, steps, ·).

    Attributes:
        time_s: time at the end of each control step, (steps,).
        com_m: centre of mass, (B, steps, 3).
        segment_pos_m: segment centres, head first, (B, steps, n_segments, 3).
        body_pitch_rad: elevation of the tail-to-head line, (B, steps).
        joint_angle_rad: measured hinge angles, (B, steps, J).
        force_n, contact, module_state: R, s, S of eqs. 2-3, (B, steps, I).
        mean, sensory_input, offset_rad, target_rad: y, λ, Ω, φ, (B, steps, J) (y and λ
            (B, steps, J K) under the K targets of ``controller.feedback``).
        crossed_at: (B,) the control step count at which the tail passed the success line
            (``Task.crossed_at``), or -1.
        segment_pitch_rad: with an IMU filter (``robot.imu``), each segment's true pitch
            when its IMU was read for the step, (B, steps, I); else None, as the rest:
        accel_m_per_s2, gyro_rad_per_s: the IMUs' true readings a and ω, (B, steps, I, 3).
        accel_noisy_m_per_s2, gyro_noisy_rad_per_s: ã and ω̃ (noise and bias added).
        accel_pitch_raw_rad: θ_a of the true a, (B, steps, I).
        accel_pitch_rad: θ_a of the noisy ã, (B, steps, I).
        pitch_rad: θ, the complementary filter's pitch, (B, steps, I).
    """

    time_s: np.ndarray
    com_m: np.ndarray
    segment_pos_m: np.ndarray
    body_pitch_rad: np.ndarray
    joint_angle_rad: np.ndarray
    force_n: np.ndarray
    contact: np.ndarray
    module_state: np.ndarray
    mean: np.ndarray
    sensory_input: np.ndarray
    offset_rad: np.ndarray
    target_rad: np.ndarray
    crossed_at: np.ndarray
    segment_pitch_rad: np.ndarray | None = None
    accel_m_per_s2: np.ndarray | None = None
    gyro_rad_per_s: np.ndarray | None = None
    accel_noisy_m_per_s2: np.ndarray | None = None
    gyro_noisy_rad_per_s: np.ndarray | None = None
    accel_pitch_raw_rad: np.ndarray | None = None
    accel_pitch_rad: np.ndarray | None = None
    pitch_rad: np.ndarray | None = None

    @property
    def has_imu(self) -> bool:
        """Whether the episode recorded the inertial sensors."""
        return self.pitch_rad is not None

    def world(self, b: int) -> dict[str, np.ndarray]:
        """World b's arrays (time first), for saving with ``numpy.savez``."""
        out = {"time_s": self.time_s}
        for name, value in self.__dict__.items():
            if name != "time_s" and value is not None:
                out[name] = value[b]
        return out


#: Builds a named high level: (J, B, the robot or None, physics.gravity_m_per_s2).
FeedbackBuilder = Callable[[int, int, RobotConfig | None, float], SensoryFeedback]


def _tegotae(
    n_outputs: int, batch_size: int, robot: RobotConfig | None, gravity_m_per_s2: float
) -> Tegotae:
    """Tegotae with a pad's rest force: the robot's weight over its pads."""
    if robot is None:
        raise ValueError("the tegotae rule needs the robot (its pads' rest force)")
    rest_force_n = robot.total_mass_kg * -gravity_m_per_s2 / robot.n_segments
    return Tegotae(n_outputs, rest_force_n)


#: The high levels ``make_feedback`` knows by name (no learning), in the order the
#: command line lists them: the open loop, the touch reflex and the local rules on the
#: generator.
CONTROLLERS: dict[str, FeedbackBuilder] = {
    "open-loop": lambda n_outputs, batch_size, robot, gravity: OpenLoop(n_outputs),
    "reflex": lambda n_outputs, batch_size, robot, gravity: TouchReflex(n_outputs),
    "tegotae": _tegotae,
    "touch-amplitude": lambda n_outputs, batch_size, robot, gravity: TouchAmplitude(
        n_outputs, batch_size
    ),
}
#: The local rules that act on the generator (``make_feedback`` names, beside "reflex").
GENERATOR_RULES = ("tegotae", "touch-amplitude")
#: The names of ``CONTROLLERS``.
REFERENCE_CONTROLLERS = tuple(CONTROLLERS)


def unknown_controller(name: str) -> str:
    """Why ``name`` names no controller, in one line, with the names that do."""
    import difflib

    names = ", ".join(f"'{known}'" for known in CONTROLLERS)
    close = difflib.get_close_matches(name, CONTROLLERS, n=1)
    hint = f" (did you mean '{close[0]}'?)" if close else ""
    return f"unknown controller {name!r}{hint}; one of {names}, or a policy file"


def _is_a_path(text: str) -> bool:
    """Whether ``text`` means a file rather than a name: it exists, or looks like a path."""
    return Path(text).exists() or "/" in text or os.sep in text or text.endswith(".json")


def make_feedback(
    controller: str,
    n_outputs: int,
    batch_size: int,
    rngs: Sequence[np.random.Generator] | None = None,
    robot: RobotConfig | None = None,
    gravity_m_per_s2: float = PhysicsConfig.gravity_m_per_s2,
) -> tuple[SensoryFeedback, ControllerConfig | None]:
    """The high level ``controller`` names: one of ``CONTROLLERS``, or a policy file path.

    The names: "open-loop", "reflex", and the local rules on the generator
    (``GENERATOR_RULES``): "tegotae" (needs ``controller.generator = "phase_oscillator"``
    and ``robot``, for a pad's rest force, the robot's weight over its pads under
    ``gravity_m_per_s2``) and "touch-amplitude". A policy file runs deterministically (the
    paper's evaluation), unless ``rngs`` is given.

    Args:
        controller: a name of ``CONTROLLERS`` or a policy file's path.
        n_outputs: J, the robot's joints.
        batch_size: B.
        rngs: the policy's exploration generators (None: deterministic).
        robot: the robot (tegotae's rest force; checks a policy's inputs).
        gravity_m_per_s2: ``physics.gravity_m_per_s2`` (negative pulls down; the default's
            by default).

    Returns:
        The feedback and, for a policy file, the controller parameters it was trained with.

    Raises:
        ValueError: an unknown name (naming the known ones), or a policy file that cannot
            be read or does not fit the robot.
    """
    if controller in CONTROLLERS:
        return CONTROLLERS[controller](n_outputs, batch_size, robot, gravity_m_per_s2), None
    if not _is_a_path(controller):  # a mistyped name, not a missing file
        raise ValueError(unknown_controller(controller))
    policy_file = load_policy(controller)
    targets = policy_file.controller.feedback
    if policy_file.n_outputs != n_outputs * len(targets):
        raise ValueError(
            f"{controller}: the policy has {policy_file.n_outputs} outputs, the robot "
            f"{n_outputs} joints and controller.feedback {list(targets)} "
            f"{len(targets)} target(s) per joint"
        )
    names = policy_file.policy.input_names
    if robot is not None and policy_file.n_inputs != robot.n_segments * len(names):
        raise ValueError(
            f"{controller}: the policy has {policy_file.n_inputs} inputs, the robot "
            f"{robot.n_segments} modules and policy.inputs {list(names)} {len(names)} "
            "value(s) per module"
        )
    weights = np.repeat(policy_file.weights[None], batch_size, axis=0)
    policy = GaussianPolicy(weights, policy_file.policy, rngs, deterministic=rngs is None)
    return NeuralFeedback(policy), policy_file.controller


class EpisodeRunner:
    """Runs episodes of one scenario for B worlds in lockstep.

    Args:
        config: the resolved configuration (scenario, robot, physics, controller, reward).
        batch_size: B.
        nthread: threads for ``mujoco.batch.Batch`` (default: one per core, at most B).
        seeds: each world's seed, only for error messages.
    """

    def __init__(
        self,
        config: WorldConfig,
        batch_size: int = 1,
        nthread: int | None = None,
        seeds: list[int] | None = None,
    ) -> None:
        self.config = config
        self.nthread = default_threads(batch_size) if nthread is None else int(nthread)
        self._lanes: list[tuple[slice, EpisodeRunner]] | None = None
        self.simulation = Simulation(
            config.robot,
            config.terrain,
            config.physics,
            config.episode.head_x_m,
            batch_size,
            self.nthread,
            seeds,
        )
        self.batch_size = batch_size
        self.success_x_m = success_line_m(config.episode.success_x_m, config.terrain)

    def task(self, flat_speed_m_per_s: float, steps: int | None = None) -> Task:
        """This scenario's ``Task`` for B worlds: eq. 10 with v0, the line, the track."""
        return Task.for_config(self.config, flat_speed_m_per_s, self.batch_size, steps)

    def controller(
        self, feedback: SensoryFeedback, controller_config: ControllerConfig | None = None
    ) -> Controller:
        """A controller of this robot around ``feedback`` (Table II from the config)."""
        return Controller(
            controller_config or self.config.controller,
            self.config.robot.n_joints,
            self.config.robot.n_segments,
            feedback,
            self.batch_size,
            self.imu_filter() if self.config.robot.imu else None,
        )

    def imu_filter(self) -> ImuFilter:
        """The IMU's noise and filter for these worlds (``[imu]``), each world its own noise.

        World b draws from its seed's IMU stream (``imu_generators``, episode 0) and keeps
        drawing from it episode after episode; the trainer reseeds it for each episode.
        """
        return ImuFilter(
            self.config.imu,
            self.config.robot.n_segments,
            self.config.physics.control_step_s,
            imu_generators(self.simulation.seeds),
        )

    def run(
        self,
        controller: Controller,
        steps: int | None = None,
        flat_speed_m_per_s: float | None = None,
        record: bool = False,
        on_step: StepCallback | None = None,
        start_shift_m: np.ndarray | None = None,
    ) -> tuple[list[EpisodeResult], Recording | None]:
        """Run one episode in every world from the initial pose.

        Args:
            controller: a controller with this runner's batch size (it is reset).
            steps: control steps (default: the scenario's ``episode.steps``).
            flat_speed_m_per_s: v0 of eq. 10 (default: measured, cached per configuration).
            record: keep every per-step quantity.
            on_step: called with the controller's ``ControlStep`` and the mask of worlds
                still on the track after each step (the learner accumulates its
                eligibility here). A robot that leaves the track (its centre of mass beside
                the terrain's width, or ``FALL_DEPTH_M`` below the ground) is frozen there.
            start_shift_m: shift each world's start along x by this much, (B,) (on the
                flat lead-in), e.g. for evaluation episodes that differ.

        Returns:
            One result per world, and the recording (None unless ``record``).
        """
        steps = self.config.episode.steps if steps is None else int(steps)
        if steps < 1:
            raise ValueError(f"steps must be >= 1, got {steps}")
        if flat_speed_m_per_s is None:
            flat_speed_m_per_s = flat_speed(
                self.config.robot,
                self.config.physics,
                controller.config,
                self.config.reward.flat_steps,
            )
        sim = self.simulation
        kernel = StepKernel(sim, controller, self.task(flat_speed_m_per_s, steps))
        kernel.reset(start_shift_m)
        log = None
        if record:
            width = controller.feedback.n_outputs  # y and λ: J per target
            log = _Log(self.batch_size, steps, sim, controller.imu is not None, width)
        for t in range(steps):
            if log is not None:
                log.before(t, sim)
            kernel.step()
            if log is not None:
                log.add(t, sim, controller.last)
            if on_step is not None:
                on_step(controller.last, kernel.task.active)
        recording = log.finish(sim, kernel.task.crossed_at.copy()) if log is not None else None
        return kernel.results(), recording

    @property
    def lanes(self) -> list[tuple[slice, EpisodeRunner]]:
        """The batch cut into ``nthread`` lanes: (its worlds, a one-thread runner of them).

        One lane (this runner itself) when ``nthread`` or B is 1. The lanes' runners are
        built on first use and kept.
        """
        count = min(self.nthread, self.batch_size)
        if count <= 1:
            return [(slice(0, self.batch_size), self)]
        if self._lanes is None:
            seeds = self.simulation.seeds
            self._lanes = [
                (rows, EpisodeRunner(self.config, rows.stop - rows.start, 1, seeds[rows]))
                for rows in lane_slices(self.batch_size, count)
            ]
        return self._lanes

    def run_lanes(
        self,
        build: Callable[[EpisodeRunner, slice], Controller],
        steps: int | None = None,
        flat_speed_m_per_s: float | None = None,
        start_shift_m: np.ndarray | None = None,
    ) -> list[EpisodeResult]:
        """One episode in every world, the lanes stepping concurrently, one thread each.

        Each lane (``lanes``) runs its own episode loop on its own one-thread batch, so
        that one lane's Python (the controller, the task) runs while another lane's
        physics does (``mujoco.batch.Batch.step`` releases the GIL). One batch on a
        thread pool (``run``) instead leaves its threads waiting during the serial Python
        between every two parallel physics calls; ``docs/performance.md`` measures both.
        A world's bits do not depend on the batch it is stepped in, so the results equal
        ``run``'s on the whole batch (``tests/test_episode.py``).

        Args:
            build: ``build(lane_runner, rows)`` gives the controller of the worlds ``rows``
                (a slice of 0..B-1) on that lane's runner.
            steps: control steps (default: the scenario's ``episode.steps``).
            flat_speed_m_per_s: v0 of eq. 10 (default: measured, cached per configuration).
            start_shift_m: shift each world's start along x by this much, (B,).

        Returns:
            One result per world, in the order of the batch.

        Raises:
            SimulationDiverged: from the first lane that diverged; the other lanes stop at
                their next control step, as they do on Ctrl-C.
        """
        lanes = self.lanes
        controllers = [build(runner, rows) for rows, runner in lanes]
        if flat_speed_m_per_s is None:
            flat_speed_m_per_s = flat_speed(
                self.config.robot,
                self.config.physics,
                controllers[0].config,
                self.config.reward.flat_steps,
            )
        shifts: list[np.ndarray | None] = [None] * len(lanes)
        if start_shift_m is not None:
            shift = np.asarray(start_shift_m, dtype=np.float64).reshape(self.batch_size)
            shifts = [shift[rows] for rows, _ in lanes]
        if len(lanes) == 1:
            return self.run(controllers[0], steps, flat_speed_m_per_s, start_shift_m=shifts[0])[0]
        steps = self.config.episode.steps if steps is None else int(steps)
        if steps < 1:
            raise ValueError(f"steps must be >= 1, got {steps}")
        stop = threading.Event()
        results: list[list[EpisodeResult]] = [[] for _ in lanes]
        errors: list[BaseException | None] = [None] * len(lanes)

        def lane(k: int) -> None:
            runner = lanes[k][1]
            try:
                task = runner.task(flat_speed_m_per_s, steps)
                kernel = StepKernel(runner.simulation, controllers[k], task)
                kernel.reset(shifts[k])
                for _ in range(steps):
                    if stop.is_set():
                        return
                    kernel.step()
                results[k] = kernel.results()
            except BaseException as error:  # raised in the caller's thread below
                errors[k] = error
                stop.set()

        threads = [
            threading.Thread(target=lane, args=(k,), daemon=True) for k in range(1, len(lanes))
        ]
        for thread in threads:
            thread.start()
        try:
            lane(0)  # the caller's thread runs lane 0
            for thread in threads:
                thread.join()
        except BaseException:  # Ctrl-C while waiting: stop the lanes, then go on
            stop.set()
            for thread in threads:
                thread.join()
            raise
        for error in errors:
            if error is not None:
                raise error
        return [result for lane_results in results for result in lane_results]


class _Log:
    """Preallocated per-step arrays for ``Recording``."""

    def __init__(
        self, batch: int, steps: int, sim: Simulation, imu: bool = False, width: int = 0
    ) -> None:
        n_seg = sim.index.n_segments
        self.imu = imu
        if imu:
            self.imu_arrays = {
                name: np.zeros((batch, steps, n_seg, 3))
                for name in (
                    "accel_m_per_s2",
                    "gyro_rad_per_s",
                    "accel_noisy_m_per_s2",
                    "gyro_noisy_rad_per_s",
                )
            }
            for name in ("segment_pitch_rad", "accel_pitch_raw_rad", "accel_pitch_rad"):
                self.imu_arrays[name] = np.zeros((batch, steps, n_seg))
            self.imu_arrays["pitch_rad"] = np.zeros((batch, steps, n_seg))
        self.arrays = {
            "com_m": np.zeros((batch, steps, 3)),
            "segment_pos_m": np.zeros((batch, steps, n_seg, 3)),
            "body_pitch_rad": np.zeros((batch, steps)),
            "joint_angle_rad": np.zeros((batch, steps, n_seg - 1)),
        }
        for name in ("force_n", "contact", "module_state"):
            self.arrays[name] = np.zeros((batch, steps, n_seg))
        for name in ("offset_rad", "target_rad"):
            self.arrays[name] = np.zeros((batch, steps, n_seg - 1))
        for name in ("mean", "sensory_input"):  # J per target of controller.feedback
            self.arrays[name] = np.zeros((batch, steps, width or n_seg - 1))
        self.steps = steps

    def before(self, t: int, sim: Simulation) -> None:
        """The segments' true pitch in the state whose IMU readings step t reads."""
        if self.imu:
            self.imu_arrays["segment_pitch_rad"][:, t] = sim.segment_pitch_rad()

    def add(self, t: int, sim: Simulation, last: ControlStep) -> None:
        if self.imu and last.imu is not None:
            imu, a = last.imu, self.imu_arrays
            a["accel_m_per_s2"][:, t] = imu.true_accel_m_per_s2
            a["gyro_rad_per_s"][:, t] = imu.true_gyro_rad_per_s
            a["accel_noisy_m_per_s2"][:, t] = imu.accel_m_per_s2
            a["gyro_noisy_rad_per_s"][:, t] = imu.gyro_rad_per_s
            a["accel_pitch_raw_rad"][:, t] = accelerometer_pitch_rad(imu.true_accel_m_per_s2)
            a["accel_pitch_rad"][:, t] = imu.accel_pitch_rad
            a["pitch_rad"][:, t] = imu.pitch_rad
        a = self.arrays
        a["com_m"][:, t] = sim.com_m()
        segments = sim.segment_pos_m()
        a["segment_pos_m"][:, t] = segments
        rise = segments[:, 0] - segments[:, -1]
        a["body_pitch_rad"][:, t] = np.arctan2(rise[:, 2], rise[:, 0])
        a["joint_angle_rad"][:, t] = sim.joint_angles_rad()
        for name in ("force_n", "contact", "module_state", "mean", "sensory_input"):
            a[name][:, t] = getattr(last, name)
        a["offset_rad"][:, t] = last.offset_rad
        a["target_rad"][:, t] = last.target_rad

    def finish(self, sim: Simulation, crossed_at: np.ndarray) -> Recording:
        time_s = (np.arange(self.steps) + 1) * sim.control_step_s
        extra = self.imu_arrays if self.imu else {}
        return Recording(time_s=time_s, crossed_at=crossed_at, **self.arrays, **extra)


def evaluate_policy_files(
    config: WorldConfig, paths: Sequence[str | Path], steps: int | None = None
) -> list[EpisodeResult]:
    """One deterministic episode (Gaussian units removed) of each policy file, in one batch.

    The episodes start where training starts, so each result equals the first episode of
    ``proleg evaluate`` on that policy. All files must share their controller parameters.
    """
    files = [load_policy(p) for p in paths]
    if any(f.controller != files[0].controller or f.policy != files[0].policy for f in files):
        raise ValueError("the policies were trained with different controller parameters")
    weights = np.stack([f.weights for f in files])
    return evaluate_weights(config, weights, files[0].policy, files[0].controller, steps)


def evaluate_weights(
    config: WorldConfig,
    weights: np.ndarray,
    policy_config: PolicyConfig,
    controller_config: ControllerConfig,
    steps: int | None = None,
) -> list[EpisodeResult]:
    """One deterministic episode of each of B weight sets (B, I', J), in one batch.

    The batch runs in lanes (``EpisodeRunner.run_lanes``), one per core.
    """
    runner = EpisodeRunner(config, batch_size=len(weights))

    def build(lane: EpisodeRunner, rows: slice) -> Controller:
        policy = GaussianPolicy(weights[rows], policy_config, None, deterministic=True)
        return lane.controller(NeuralFeedback(policy), controller_config)

    return runner.run_lanes(build, steps=steps)


#: The least v0 that eq. 10 divides by: 0.1 mm/s, 1/350 of Table II's gait (35 mm/s). A
#: gait of amplitude 0 measures ~1e-15 m/s (numerical drift), which would make a robot
#: that does not move score rewards of 10 and more.
MIN_FLAT_SPEED_M_PER_S = 1e-4


@functools.lru_cache(maxsize=32)
def flat_speed(
    robot: RobotConfig, physics: PhysicsConfig, controller: ControllerConfig, steps: int
) -> float:
    """v0 of eq. 10: the open-loop gait's speed on flat ground, in m/s.

    Measured once per configuration (cached for the process): ``steps`` control steps of
    the same robot, physics and Table II gait on the ``flat`` terrain.
    """
    flat = TerrainConfig(kind="flat")
    sim = Simulation(robot, flat, physics, head_x_m=0.75)
    n_joints = robot.n_joints
    control = Controller(controller, n_joints, robot.n_segments, OpenLoop(n_joints), 1)
    # η = 1 and v0 = 1: the task's speed is all that is read here
    task = Task(flat, 1.0, 1.0, 0.0, steps, robot.n_segments, sim.control_step_s)
    kernel = StepKernel(sim, control, task)
    kernel.reset()
    for _ in range(steps):
        kernel.step()
    speed = kernel.results()[0].speed_m_per_s
    if speed < MIN_FLAT_SPEED_M_PER_S:
        raise ValueError(
            f"the open-loop gait does not move forward on flat ground (v0 = {speed:.3g} m/s, "
            f"under {MIN_FLAT_SPEED_M_PER_S * 1e3:g} mm/s): eq. 10 divides the speed by it "
            "(see controller.amplitude_deg and controller.period_steps)"
        )
    return speed
