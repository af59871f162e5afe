"""The inertial sensor's numpy side: noise and bias, and the pitch filter (docs/feedback.md).

The world gives each segment's accelerometer a (specific force, m/s², gravity included)
and gyro ω (rad/s), both in the segment's frame (x forward, y the joint axis, z up out of
the segment; ``proleg.world.robot``), once per control step. MuJoCo adds no noise in
simulation (its sensor ``noise`` attribute is metadata), so this module adds it:

    ã = a + b_a + σ_a n,     ω̃ = ω + b_ω + σ_ω n,     n ~ N(0, 1) each step and axis,

with a bias b ~ N(0, σ_b²) per axis drawn once per episode (a turn-on bias) and a fresh
white noise every control step, all from an explicit ``numpy.random.Generator`` per world.

The filter turns them into one pitch per module (nose, the +x end, up positive), a
complementary filter of the accelerometer's gravity direction and the gyro's rate, whose
accelerometer correction is gated off while the reading is far from 1 g:

    θ_a,t = atan2(ã_x, ã_z)                        (the pitch gravity gives, at rest exact)
    q_t   = -ω̃_y                                   (nose-up pitch rate: +y rotation is nose down)
    w_t   = 1 - α if | |ã_t| / g - 1 | < γ else 0,  α = τ / (τ + Δt)
    θ_t   = (1 - w_t) (θ_(t-1) + q_t Δt) + w_t θ_a,t,     θ_0 = θ_a,0,

Δt the control step, τ ``imu.filter_time_constant_s``, γ ``imu.accel_gate`` and g =
9.81 m/s². The gyro's integral carries the fast changes, the accelerometer the slow ones;
the accelerometer is wrong by the segment's own acceleration over g, which in the world
is mostly the short jolts of pad impacts (|a| up to 5 g, sampled once per control step
with no anti-aliasing filter), hence the gate. With γ = inf it is the plain
complementary filter θ_t = α (θ_(t-1) + q_t Δt) + (1 - α) θ_a,t. A gyro bias leaves a
constant error, -τ b_ω,y while the gate is open (the fixed point of e = α (e - b Δt)),
instead of the gyro alone's drift. The network reads the pitch scaled to its input range,

    x = clip(θ_t / θ_max, -1, 1),     θ_max = ``imu.pitch_range_deg``.

Default magnitudes: a hobby MEMS IMU of the MPU-6050 class (InvenSense MPU-6000/6050
Product Specification, rev. 3.4: accelerometer noise density 400 µg/√Hz, zero-g offset
±50 mg on x and y; gyro rate noise density 0.005 °/s/√Hz, zero-rate offset ±20 °/s before
calibration), sampled at the control rate (20 Hz) behind its low-pass filter at ~10 Hz:

- accelerometer noise σ_a = 400 µg/√Hz × √(1.57 × 10 Hz) ≈ 1.6 mg ≈ 0.016 m/s²
  (1.57: a first-order filter's noise bandwidth over its cut-off);
- accelerometer bias σ_b,a = 0.2 m/s² (~20 mg: the datasheet's ±50 mg taken as 2.5 σ,
  uncalibrated);
- gyro noise σ_ω = 0.005 °/s/√Hz × √15.7 Hz ≈ 0.02 °/s ≈ 3.5e-4 rad/s;
- gyro bias σ_b,ω = 0.5 °/s ≈ 8.7e-3 rad/s (an estimate: what is left of the ±20 °/s after
  the usual still calibration at start-up, with temperature drift).

The servos' vibration, which dominates on a real robot, is not modelled (the simulated
segments' own accelerations are in a).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from proleg.control._checks import MAX_ACCELERATION_M_PER_S2, MAX_ANGULAR_RATE_RAD_PER_S, bounded

#: The ``SeedSequence`` spawn key of the IMU's noise stream of a seed: children 0 and 1 are
#: the trainer's initial weights and exploration noise (``seed_generators``).
IMU_STREAM = 2

#: The longest τ of the complementary filter (s): α = 1 - 5e-11 at a 0.05 s step, the gyro
#: alone (the accelerometer's correction gone), a filter that can still be asked for.
MAX_FILTER_TIME_CONSTANT_S = 1e9

#: The gravity an IMU's filter assumes (m/s²): the magnitude of a still accelerometer.
STANDARD_GRAVITY_M_PER_S2 = 9.81


@dataclass(frozen=True)
class ImuConfig:
    """The ``[imu]`` section: the noise model and the pitch filter (``robot.imu`` turns it on).

    Attributes:
        accel_noise_std_m_per_s2: σ_a, white noise of each accelerometer axis per reading.
        accel_bias_std_m_per_s2: σ_b,a, std of each accelerometer axis's per-episode bias.
        gyro_noise_std_rad_per_s: σ_ω, white noise of each gyro axis per reading.
        gyro_bias_std_rad_per_s: σ_b,ω, std of each gyro axis's per-episode bias.
        filter_time_constant_s: τ of the complementary filter (> 0); α = τ / (τ + Δt).
            1 s: on ``climb`` under the reflex (4000 steps) the filtered pitch's RMS error
            was 2.8 / 2.7 / 3.0° at τ = 0.5 / 1 / 2 s (γ = 0.1), 6.7° without the gate
            (``docs/feedback.md``, "Inertial sensor").
        accel_gate: γ, the accelerometer corrects the pitch only in steps where its
            magnitude is within γ g of g (> 0; inf: always, the plain filter).
        pitch_range_deg: θ_max, the pitch that the network input reads as ±1 (clipped
            beyond), in (0, 180].

    The accelerometer's σ's are at most ``MAX_ACCELERATION_M_PER_S2`` (1000 m/s²), the
    gyro's ``MAX_ANGULAR_RATE_RAD_PER_S`` (1000 rad/s) and τ ``MAX_FILTER_TIME_CONSTANT_S``
    (1e9 s).
    """

    accel_noise_std_m_per_s2: float = 0.016
    accel_bias_std_m_per_s2: float = 0.2
    gyro_noise_std_rad_per_s: float = 3.5e-4
    gyro_bias_std_rad_per_s: float = 8.7e-3
    filter_time_constant_s: float = 1.0
    accel_gate: float = 0.1
    pitch_range_deg: float = 45.0

    def __post_init__(self) -> None:
        for name in (
            "accel_noise_std_m_per_s2",
            "accel_bias_std_m_per_s2",
            "gyro_noise_std_rad_per_s",
            "gyro_bias_std_rad_per_s",
        ):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"imu.{name} must be >= 0, got {value}")
        tau = self.filter_time_constant_s
        if not math.isfinite(tau) or tau <= 0:
            raise ValueError(f"imu.filter_time_constant_s must be > 0, got {tau}")
        for name, high, unit in (
            ("accel_noise_std_m_per_s2", MAX_ACCELERATION_M_PER_S2, "m/s²"),
            ("accel_bias_std_m_per_s2", MAX_ACCELERATION_M_PER_S2, "m/s²"),
            ("gyro_noise_std_rad_per_s", MAX_ANGULAR_RATE_RAD_PER_S, "rad/s"),
            ("gyro_bias_std_rad_per_s", MAX_ANGULAR_RATE_RAD_PER_S, "rad/s"),
        ):
            bounded(f"imu.{name}", getattr(self, name), 0, high, unit)
        bounded("imu.filter_time_constant_s", tau, 0, MAX_FILTER_TIME_CONSTANT_S, "s", True)
        if math.isnan(self.accel_gate) or self.accel_gate <= 0:
            raise ValueError(f"imu.accel_gate must be > 0 (inf: no gate), got {self.accel_gate}")
        if not math.isfinite(self.pitch_range_deg) or not 0 < self.pitch_range_deg <= 180:
            raise ValueError(f"imu.pitch_range_deg must be in (0, 180], got {self.pitch_range_deg}")


def imu_generators(seeds: Sequence[int], episode: int = 0) -> list[np.random.Generator]:
    """One generator per world for its IMU noise: seed ``seed``'s stream ``IMU_STREAM``.

    Episode ``episode`` of a seed draws from ``SeedSequence(seed, spawn_key=(IMU_STREAM,
    episode))``: the noise of an episode depends on its seed and number only, so that a
    resumed run, a world alone and a world in a batch see the same noise.
    """
    return [
        np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(IMU_STREAM, episode)))
        for seed in seeds
    ]


def accelerometer_pitch_rad(accel_m_per_s2: np.ndarray) -> np.ndarray:
    """θ_a = atan2(a_x, a_z): the pitch that gravity gives a still accelerometer, (...,).

    A segment lying still with pitch θ (nose up) reads a = g (sin θ, 0, cos θ).
    """
    return np.arctan2(accel_m_per_s2[..., 0], accel_m_per_s2[..., 2])


def pitch_rate_rad_per_s(gyro_rad_per_s: np.ndarray) -> np.ndarray:
    """The nose-up pitch rate q = -ω_y (a rotation about +y turns the +x end down)."""
    return -gyro_rad_per_s[..., 1]


class ImuStep(NamedTuple):
    """What the IMU filter computed in one control step, for B worlds and I modules.

    Attributes:
        accel_m_per_s2: ã, the noisy accelerometers, (B, I, 3).
        gyro_rad_per_s: ω̃, the noisy gyros, (B, I, 3).
        accel_pitch_rad: θ_a of ã, (B, I).
        pitch_rad: θ, the complementary filter's pitch, (B, I).
        pitch_input: clip(θ / θ_max, -1, 1), the network's "pitch" input, (B, I).
        true_accel_m_per_s2: a, the readings before noise and bias, (B, I, 3).
        true_gyro_rad_per_s: ω, the readings before noise and bias, (B, I, 3).
    """

    accel_m_per_s2: np.ndarray
    gyro_rad_per_s: np.ndarray
    accel_pitch_rad: np.ndarray
    pitch_rad: np.ndarray
    pitch_input: np.ndarray
    true_accel_m_per_s2: np.ndarray
    true_gyro_rad_per_s: np.ndarray


class ImuFilter:
    """Noise, bias and the complementary filter for B robots with I IMUs (module docstring).

    Args:
        config: the ``[imu]`` section.
        n_modules: I.
        control_step_s: Δt, seconds between two readings.
        rngs: one generator per world (``imu_generators``); ``reseed`` replaces them.
    """

    def __init__(
        self,
        config: ImuConfig,
        n_modules: int,
        control_step_s: float,
        rngs: Sequence[np.random.Generator],
    ) -> None:
        if int(n_modules) < 1:
            raise ValueError(f"n_modules must be >= 1, got {n_modules}")
        if not math.isfinite(control_step_s) or control_step_s <= 0:
            raise ValueError(f"control_step_s must be > 0, got {control_step_s}")
        if not rngs:
            raise ValueError("rngs must hold one numpy.random.Generator per world")
        self.config = config
        self.n_modules = int(n_modules)
        self.control_step_s = float(control_step_s)
        tau = config.filter_time_constant_s
        self.alpha = tau / (tau + self.control_step_s)
        self.pitch_range_rad = math.radians(config.pitch_range_deg)
        self.rngs = list(rngs)
        self.batch_size = len(self.rngs)
        shape = (self.batch_size, self.n_modules, 3)
        self.accel_bias_m_per_s2 = np.zeros(shape)
        self.gyro_bias_rad_per_s = np.zeros(shape)
        self._pitch_rad = np.zeros((self.batch_size, self.n_modules))
        self._noise = np.zeros((self.batch_size, 2, self.n_modules, 3))
        self._started = False

    def reseed(self, rngs: Sequence[np.random.Generator]) -> None:
        """Draw from these generators (one per world) from the next ``reset`` on."""
        if len(rngs) != self.batch_size:
            raise ValueError(f"need {self.batch_size} generators, got {len(rngs)}")
        self.rngs = list(rngs)

    def reset(self) -> None:
        """A new episode: each world draws its biases; the filter restarts from θ_a."""
        config = self.config
        for b, rng in enumerate(self.rngs):
            bias = rng.standard_normal((2, self.n_modules, 3))
            self.accel_bias_m_per_s2[b] = config.accel_bias_std_m_per_s2 * bias[0]
            self.gyro_bias_rad_per_s[b] = config.gyro_bias_std_rad_per_s * bias[1]
        self._started = False

    def noisy(
        self, accel_m_per_s2: np.ndarray, gyro_rad_per_s: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """ã and ω̃ of one reading (each world draws one (2, I, 3) white noise), (B, I, 3)."""
        config = self.config
        noise = self._noise
        for b, rng in enumerate(self.rngs):
            rng.standard_normal(out=noise[b])  # the numbers of standard_normal((2, I, 3))
        accel = (
            accel_m_per_s2
            + self.accel_bias_m_per_s2
            + config.accel_noise_std_m_per_s2 * noise[:, 0]
        )
        gyro = (
            gyro_rad_per_s
            + self.gyro_bias_rad_per_s
            + config.gyro_noise_std_rad_per_s * noise[:, 1]
        )
        return accel, gyro

    def update(self, accel_m_per_s2: np.ndarray, gyro_rad_per_s: np.ndarray) -> ImuStep:
        """One control step: noise and bias, then the complementary filter.

        Args:
            accel_m_per_s2: a, the true accelerometers, (B, I, 3).
            gyro_rad_per_s: ω, the true gyros, (B, I, 3).

        Returns:
            The ``ImuStep``; θ starts at the first reading's θ_a after ``reset``.
        """
        expected = (self.batch_size, self.n_modules, 3)
        accel_in = np.asarray(accel_m_per_s2, dtype=np.float64)
        gyro_in = np.asarray(gyro_rad_per_s, dtype=np.float64)
        if accel_in.shape != expected or gyro_in.shape != expected:
            raise ValueError(
                f"IMU readings must have shape {expected}, got {accel_in.shape} and {gyro_in.shape}"
            )
        accel, gyro = self.noisy(accel_in, gyro_in)
        accel_pitch = accelerometer_pitch_rad(accel)
        if self._started:
            predicted = self._pitch_rad + pitch_rate_rad_per_s(gyro) * self.control_step_s
            g_ratio = np.sqrt(np.einsum("bik,bik->bi", accel, accel)) / STANDARD_GRAVITY_M_PER_S2
            weight = (1.0 - self.alpha) * (np.abs(g_ratio - 1.0) < self.config.accel_gate)
            self._pitch_rad = (1.0 - weight) * predicted + weight * accel_pitch
        else:
            self._pitch_rad = accel_pitch.copy()
            self._started = True
        pitch = self._pitch_rad.copy()
        scaled = np.minimum(np.maximum(pitch / self.pitch_range_rad, -1.0), 1.0)  # clip
        return ImuStep(accel, gyro, accel_pitch, pitch, scaled, accel_in, gyro_in)
