"""What an episode means, and the one step that every loop takes (after dm_control's Task).

``Simulation`` is the physics: bodies, contacts, sensors. A ``Task`` says what an episode
of B worlds is on top of it: eq. 10 (η, v0 and its per-step terms of speed and touch), the
success line the tail must pass, when a robot has left the track (and is frozen there), and
what a Gymnasium agent observes. ``StepKernel`` is the one loop body that runs them:

    controller step (Fig. 1: pads → eqs. 2-3 → λ → eq. 4 → eq. 1) → physics step → task terms

It is used by ``EpisodeRunner`` (training, evaluation, plots, video), the v0 measurement,
the Gymnasium environment (which splits the controller step around its agent) and the
interactive viewer, so that what an episode means is written once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from proleg.control import Controller, ControllerConfig
from proleg.control._checks import bounded, in_range
from proleg.control.imu import ImuConfig
from proleg.world.physics import PhysicsConfig
from proleg.world.reward import EpisodeResult, eq10_reward
from proleg.world.robot import RobotConfig
from proleg.world.simulation import Simulation
from proleg.world.terrain import MAX_TRACK_LENGTH_M, TerrainConfig, obstacle_end_x_m

#: A robot whose centre of mass is this far below the flat ground has fallen off the track.
FALL_DEPTH_M = 0.2

#: The most control steps of an episode (and of the v0 run): 1e6 steps are 14 h of simulated
#: time and several minutes of wall time per episode (the paper's episodes have 4000), so a
#: larger value is a typing mistake, not an experiment, and would run for days.
MAX_STEPS = 1_000_000

#: The paper's episode length in control steps: ``EpisodeConfig.steps``'s default, which
#: every shipped scenario but ``flat`` keeps.
DEFAULT_EPISODE_STEPS = 4000


@dataclass(frozen=True)
class EpisodeConfig:
    """Start pose, length and success rule of an episode.

    Attributes:
        steps: control steps per episode (fixed, as in the paper), 1 to ``MAX_STEPS``
            (1 000 000: 14 h of simulated time; anything longer is a typo that would run
            for days).
        head_x_m: x of the head segment's centre at the start (finite).
        success_x_m: the episode is crossed once the tail passes this x; a negative value
            means the end of the terrain's obstacles (finite).

    Both are within ±``MAX_TRACK_LENGTH_M`` (200 m, the longest track) of x = 0.
    """

    steps: int = DEFAULT_EPISODE_STEPS
    head_x_m: float = 0.75
    success_x_m: float = -1.0

    def __post_init__(self) -> None:
        in_range("episode.steps", self.steps, 1, MAX_STEPS)
        for name in ("head_x_m", "success_x_m"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"episode.{name} must be finite, got {getattr(self, name)}")
            x_max = MAX_TRACK_LENGTH_M
            bounded(f"episode.{name}", getattr(self, name), -x_max, x_max, "m")


@dataclass(frozen=True)
class RewardConfig:
    """Eq. 10: reward = η v/v0 + (1 - η) mean(S).

    Attributes:
        eta: η, the weight of the speed term (the paper: 0.8).
        flat_steps: control steps of the open-loop run on flat ground that measures v0,
            20 to ``MAX_STEPS`` (as an episode).
    """

    eta: float = 0.8
    flat_steps: int = 800

    def __post_init__(self) -> None:
        if not 0.0 <= self.eta <= 1.0:
            raise ValueError(f"reward.eta must be in [0, 1], got {self.eta}")
        in_range("reward.flat_steps", self.flat_steps, 20, MAX_STEPS)


class WorldConfig(Protocol):
    """The sections of a configuration that the world reads (``proleg.config.Config`` has them).

    ``world`` sits below ``config`` in the layers, so it names what it needs instead of
    importing the whole configuration.
    """

    @property
    def robot(self) -> RobotConfig:
        """Table I and the servo."""

    @property
    def terrain(self) -> TerrainConfig:
        """The ground."""

    @property
    def physics(self) -> PhysicsConfig:
        """Timestep, control step, solver."""

    @property
    def episode(self) -> EpisodeConfig:
        """Start, length and success line of an episode."""

    @property
    def reward(self) -> RewardConfig:
        """Eq. 10's η and the v0 run."""

    @property
    def controller(self) -> ControllerConfig:
        """Table II."""

    @property
    def imu(self) -> ImuConfig:
        """The inertial sensor's noise and filter (read where ``robot.imu`` is on)."""


def success_line_m(success_x_m: float, terrain: TerrainConfig) -> float:
    """The x the tail must pass to cross the terrain.

    Args:
        success_x_m: ``episode.success_x_m``; a negative value means the end of the
            terrain's obstacles.
        terrain: the ground.
    """
    return obstacle_end_x_m(terrain) if success_x_m < 0 else success_x_m


def off_track(terrain: TerrainConfig, com_m: np.ndarray) -> np.ndarray:
    """Worlds whose robot left the track: beside its width, or below the ground, (B,) bool.

    Args:
        terrain: the ground (a ``flat`` plane has no sides).
        com_m: centres of mass, (B, 3).
    """
    below = com_m[:, 2] < -FALL_DEPTH_M
    if terrain.kind == "flat":
        return below
    return below | (np.abs(com_m[:, 1]) > terrain.width_m / 2)


@dataclass(frozen=True)
class StepTerms:
    """The per-step share of eq. 10 for B worlds: summed over n steps, the episode's reward.

    Attributes:
        speed: η Δx_t / (n dt v0), (B,), Δx_t the centre of mass's forward move in step t.
        touch: (1 - η) mean_i S_(i,t) / n, (B,), S_t the module states the step ran on.
        crossed_now: the worlds whose tail passed the success line in this step, (B,).
        fell_now: the worlds that left the track in this step, (B,).
    """

    speed: np.ndarray
    touch: np.ndarray
    crossed_now: np.ndarray
    fell_now: np.ndarray

    @property
    def reward(self) -> np.ndarray:
        """The step's reward, speed + touch, (B,)."""
        return self.speed + self.touch


class Task:
    """Eq. 10, the success line and leaving the track, for B worlds of one scenario.

    Args:
        terrain: the ground (its obstacles place the default success line, its width the
            track's sides).
        eta: η of eq. 10.
        flat_speed_m_per_s: v0 of eq. 10.
        success_x_m: ``episode.success_x_m`` (negative: the end of the obstacles).
        episode_steps: n of eq. 10, for the per-step terms.
        n_modules: I, the number of module states averaged.
        control_step_s: dt.
        batch_size: B.

    Attributes:
        active: (B,) the worlds still on the track (the others are frozen).
        crossed_at: (B,) the control step count at which the tail passed the line, or -1.
        fell_at: (B,) the control step count at which the robot left the track, or -1.
    """

    def __init__(
        self,
        terrain: TerrainConfig,
        eta: float,
        flat_speed_m_per_s: float,
        success_x_m: float,
        episode_steps: int,
        n_modules: int,
        control_step_s: float,
        batch_size: int = 1,
    ) -> None:
        self.terrain = terrain
        self.eta = float(eta)
        self.flat_speed_m_per_s = float(flat_speed_m_per_s)
        self.success_x_m = success_line_m(success_x_m, terrain)
        self.episode_steps = int(episode_steps)
        self.n_modules = int(n_modules)
        self.control_step_s = float(control_step_s)
        self.batch_size = int(batch_size)
        self._speed_scale = self.eta / (
            self.episode_steps * self.control_step_s * self.flat_speed_m_per_s
        )
        self._touch_scale = (1.0 - self.eta) / self.episode_steps
        self._term_scales = tuple(
            np.array(float(v)) for v in (self._speed_scale, self._touch_scale, self.n_modules)
        )
        self._observed: tuple[np.ndarray, np.ndarray] | None = None  # (A, its 1/A or 0)
        self._half_width_m = None if terrain.kind == "flat" else terrain.width_m / 2
        self.reset(np.zeros((self.batch_size, 3)))

    @classmethod
    def for_config(
        cls,
        config: WorldConfig,
        flat_speed_m_per_s: float,
        batch_size: int = 1,
        steps: int | None = None,
    ) -> Task:
        """The Task of a scenario: its terrain, η, success line and robot, with v0 given.

        Args:
            config: the scenario's configuration.
            flat_speed_m_per_s: v0 of eq. 10.
            batch_size: B.
            steps: n of eq. 10 (default: ``episode.steps``).
        """
        return cls(
            config.terrain,
            config.reward.eta,
            flat_speed_m_per_s,
            config.episode.success_x_m,
            config.episode.steps if steps is None else steps,
            config.robot.n_segments,
            config.physics.control_step_s,
            batch_size,
        )

    def reset(self, com_m: np.ndarray) -> None:
        """A new episode from the robots' centres of mass ``com_m`` (B, 3)."""
        b = self.batch_size
        self.start_x_m = np.array(com_m[:, 0], dtype=np.float64)
        self._com_x_m = self.start_x_m.copy()
        #: Σ_t S_(i,t) per world and module while on the track, (B, I): ``state_sum``
        self._state_counts = np.zeros((b, self.n_modules))
        self.crossed_at = np.full(b, -1, dtype=np.int64)
        self.fell_at = np.full(b, -1, dtype=np.int64)
        self.active = np.ones(b, dtype=bool)
        self._uncrossed = [True] * b  # crossed_at < 0, kept as it changes
        self._fall_z_m = -FALL_DEPTH_M  # read per episode, as off_track reads it
        self.steps = 0

    @property
    def state_sum(self) -> np.ndarray:
        """Σ_t Σ_i S_(i,t) of each world over the steps it was on the track, (B,).

        Kept per module and summed when read: the S are zeros and ones, so every order of
        the sum gives the same (whole) number.
        """
        return self._state_counts.sum(axis=1)

    def after_step(
        self, sim: Simulation, module_state: np.ndarray, terms: bool = False
    ) -> StepTerms | None:
        """Account for one control step that ``sim`` has just taken on ``module_state`` S_t.

        The touch of a world counts while it is on the track; a world whose robot leaves
        the track now is marked (``fell_at``) and inactive from the next step on.

        Args:
            sim: the physics, after its step.
            module_state: S_t, (B, I), the states the controller's step ran on.
            terms: also return this step's terms of eq. 10 (a Gymnasium agent's reward;
                the runner sums the episode's eq. 10 once at its end instead).

        Returns:
            With ``terms``, this step's terms of eq. 10 and the crossings and falls it saw.
        """
        self.steps += 1
        steps = self.steps
        active = self.active
        on = active.tolist()
        touching = module_state.sum(axis=1) * active if terms else None
        if all(on):
            self._state_counts += module_state
        else:
            self._state_counts += module_state * active[:, None]
        # the line and the track per world in Python floats: at the few worlds of a lane
        # that is cheaper than a dozen ufunc calls, and compares the same float64 values
        line, depth, half = self.success_x_m, self._fall_z_m, self._half_width_m
        uncrossed = self._uncrossed
        crossed: list[int] = []
        fell: list[int] = []
        for b, (here, tail_x, com) in enumerate(
            zip(on, sim.tail_x_view.tolist(), sim.com_view.tolist(), strict=True)
        ):
            if not here:
                continue
            if tail_x > line and uncrossed[b]:
                crossed.append(b)
                uncrossed[b] = False
            if com[2] < depth or (half is not None and abs(com[1]) > half):  # off_track
                fell.append(b)
        if crossed:
            self.crossed_at[crossed] = steps
        if fell:
            self.fell_at[fell] = steps
            active[fell] = False
        if not terms:
            return None
        assert touching is not None
        crossed_now = np.zeros(self.batch_size, dtype=bool)
        if crossed:
            crossed_now[crossed] = True
        fell_now = np.zeros(self.batch_size, dtype=bool)
        if fell:
            fell_now[fell] = True
        com_x = sim.com_view[:, 0].copy()
        scale = self._term_scales  # 0-d arrays: the ufuncs take them faster than floats
        speed = scale[0] * (com_x - self._com_x_m)
        self._com_x_m = com_x
        touch = scale[1] * (touching / scale[2])
        return StepTerms(speed, touch, crossed_now, fell_now)

    def results(self, com_m: np.ndarray) -> list[EpisodeResult]:
        """Eq. 10 and the outcome of each world after ``self.steps`` control steps.

        Args:
            com_m: the centres of mass now, (B, 3).
        """
        steps = self.steps
        duration_s = steps * self.control_step_s
        distance = com_m[:, 0] - self.start_x_m
        results = []
        for b in range(self.batch_size):
            speed = float(distance[b] / duration_s)
            speed_ratio = speed / self.flat_speed_m_per_s
            touch_ratio = float(self.state_sum[b] / (steps * self.n_modules))
            crossed, fell = int(self.crossed_at[b]), int(self.fell_at[b])
            results.append(
                EpisodeResult(
                    reward=eq10_reward(self.eta, speed_ratio, touch_ratio),
                    speed_ratio=speed_ratio,
                    touch_ratio=touch_ratio,
                    distance_m=float(distance[b]),
                    speed_m_per_s=speed,
                    crossed=crossed > 0,
                    steps_to_cross=crossed if crossed > 0 else None,
                    eta=self.eta,
                    steps_to_fall=fell if fell > 0 else None,
                )
            )
        return results

    def observation(
        self,
        controller: Controller,
        contact: np.ndarray,
        module_state: np.ndarray,
        pitch_input: np.ndarray | None = None,
    ) -> np.ndarray:
        """What an agent that gives λ sees before step t: (B, 2I + J + 2), ``OBSERVATION``.

        Args:
            controller: the controller at step t (its adapter's Ω and its clock).
            contact: s_t of eq. 2, (B, I).
            module_state: S_t of eq. 3, (B, I).
            pitch_input: the IMU's scaled pitch at step t, (B, I), appended last
                (``IMU_OBSERVATION``: then (B, 3I + J + 2)); None without IMU.
        """
        amplitude = controller.generator.amplitude_rad
        if self._observed is None or self._observed[0] is not amplitude:
            moving = amplitude > 0  # a joint with A = 0 never moves: its Ω / A reads 0
            inverse = np.where(moving, 1.0 / np.where(moving, amplitude, 1.0), 0.0)
            self._observed = (amplitude, inverse)  # kept: A is the generator's, fixed
        inverse = self._observed[1]
        angle = 2.0 * np.pi * controller.t / float(controller.config.period_steps)
        phase = np.empty((controller.batch_size, 2))
        phase[:, 0] = np.sin(angle)
        phase[:, 1] = np.cos(angle)
        offset = controller.adapter.offset_rad * inverse
        if pitch_input is None:
            return np.concatenate([module_state, contact, offset, phase], axis=1)
        return np.concatenate([module_state, contact, offset, phase, pitch_input], axis=1)


#: The parts of ``Task.observation``, in order: (name, what it is).
OBSERVATION = (
    ("module_state", "S of eq. 3, I values in {0, 1}"),
    ("contact", "s of eq. 2, I values in {0, 1}"),
    ("offset", "Ω / A of eq. 4, J values in [-1, 1]"),
    ("phase", "(sin, cos) of 2π t / T, t the next action's control step"),
)

#: What ``Task.observation`` appends for a robot with IMUs (``robot.imu``).
IMU_OBSERVATION = (
    ("pitch", "each module's filtered pitch θ / θ_max (proleg.control.imu), I values in [-1, 1]"),
)


class StepKernel:
    """The one loop body: controller step → physics step → task terms, for B worlds.

    Args:
        simulation: the physics.
        controller: Fig. 1's stack (its feedback gives λ in ``step``; an agent gives it in
            ``act``).
        task: what the episode means.
    """

    def __init__(self, simulation: Simulation, controller: Controller, task: Task) -> None:
        if controller.batch_size != simulation.batch_size:
            raise ValueError(
                f"the controller has batch size {controller.batch_size}, the simulation "
                f"{simulation.batch_size}"
            )
        self.simulation = simulation
        self.controller = controller
        self.task = task

    def reset(self, start_shift_m: np.ndarray | None = None) -> None:
        """Worlds to the initial pose (shifted along x by ``start_shift_m``), all reset."""
        self.simulation.reset(start_shift_m)
        self.controller.reset()
        self.task.reset(self.simulation.com_view)

    def step(self, terms: bool = False) -> StepTerms | None:
        """One closed-loop control step: the controller's own feedback gives λ.

        Args:
            terms: return the step's terms of eq. 10 (``Task.after_step``).
        """
        sim = self.simulation
        if self.controller.imu is None:
            target = self.controller.step(sim.pad_forces_n())
        else:  # the IMUs are read once per control step, after its substeps, as the pads
            target = self.controller.step(sim.pad_forces_n(), sim.imu())
        sim.step(target, self.task.active)
        return self.task.after_step(sim, self.controller.last.module_state, terms)

    def sense(self) -> tuple[np.ndarray, np.ndarray]:
        """The sensor filter on the pads now: (s_t, S_t), each (B, I) (for ``act``)."""
        return self.controller.sense(self.simulation.pad_forces_n())

    def sense_imu(self) -> np.ndarray | None:
        """The IMU filter on the readings now: the scaled pitch (B, I), or None without IMU."""
        if self.controller.imu is None:
            return None
        inertial = self.controller.sense_imu(self.simulation.imu())
        assert inertial is not None
        return inertial.pitch_input

    def act(self, sensory_input: np.ndarray, module_state: np.ndarray) -> StepTerms:
        """One control step under an agent's λ, after ``sense`` gave S_t = ``module_state``."""
        _, target = self.controller.act(sensory_input)
        self.simulation.step(target, self.task.active)
        terms = self.task.after_step(self.simulation, module_state, terms=True)
        assert terms is not None
        return terms

    def results(self) -> list[EpisodeResult]:
        """The episode's results so far (``Task.results``)."""
        return self.task.results(self.simulation.com_view)
