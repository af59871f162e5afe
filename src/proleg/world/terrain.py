"""Terrain profiles z(x) and their MuJoCo model as a chain of static tilted boxes.

Every terrain is a height profile z(x) that does not vary across the track (y). The track
starts flat: it reaches from ``x = -lead_back_m`` to the start of the obstacles at
``x = lead_in_m``, then the obstacles of ``kind`` follow up to ``obstacle_end_x_m``, then a
flat run-out of ``run_out_m`` at the obstacles' final height.

Kinds:

* ``flat``: z = 0 everywhere, modelled as a plane (``ground_0``); the "obstacles" are empty
  and end at ``lead_in_m``.
* ``sine``: ``periods`` whole periods of z = h/2 (1 - cos(2 pi (x - lead_in) / wavelength)),
  the paper's Fig. 7 with ``h = height_m``. Max slope atan(pi h / wavelength).
* ``slope``: an incline of ``slope_deg`` over a horizontal length ``ramp_length_m``, then a
  plateau.
* ``steps``: ``n_steps`` up-steps of ``step_height_m``, one every ``step_length_m``, the first
  at ``lead_in_m``. Each riser is a steep ramp of ``STEP_RISER_DEG`` (not vertical), so the
  profile stays a function of x.
* ``random``: a smooth random profile over ``random_length_m``, seeded by ``random_seed``: a
  sum of a few sinusoids under a Hann window (so it starts and ends at height 0 with zero
  slope), scaled so that its steepest slope is ``random_max_slope_deg``.

Except for ``flat``, the model samples the profile every ``piece_length_m`` (plus every corner
of a piecewise-linear profile) and places one box per piece whose top face is the chord
between consecutive samples. Collinear neighbouring pieces are merged into one box.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import mujoco
import numpy as np

from proleg.control._checks import MAX_LENGTH_M, bounded

KINDS = ("flat", "sine", "slope", "steps", "random")

#: Slope of each step riser of the ``steps`` terrain (degrees).
STEP_RISER_DEG = 80.0

#: Thickness of each terrain box below its top face (m).
BOX_THICKNESS_M = 0.05

#: Each box is this much longer at both ends than its chord, so neighbours overlap (m).
BOX_OVERLAP_M = 0.0005

#: Number of sinusoids summed in the ``random`` profile.
RANDOM_COMPONENTS = 4

#: Range of wavelengths of the ``random`` profile's sinusoids (m).
RANDOM_WAVELENGTH_RANGE_M = (0.75, 3.0)

#: The longest track (x = 0 to its far end): a longer one is a typo, and the random
#: profile is sampled every millimetre of it.
MAX_TRACK_LENGTH_M = 200.0

#: The most terrain boxes (track length / ``piece_length_m``) of a model.
MAX_PIECES = 20_000

#: The most sine periods or steps of a track.
MAX_REPEATS = 1000

_GROUND_RGBA = (0.45, 0.5, 0.45, 1.0)


@dataclass(frozen=True)
class TerrainConfig:
    """Shape of the terrain; fields that ``kind`` does not use are ignored.

    Attributes:
        kind: One of ``"flat"``, ``"sine"``, ``"slope"``, ``"steps"``, ``"random"``.
        width_m: Track width (y), centred on y = 0.
        lead_in_m: Length of flat ground from x = 0 to the first obstacle.
        run_out_m: Length of flat ground after the last obstacle.
        periods: ``sine``: number of whole periods.
        wavelength_m: ``sine``: length of one period.
        height_m: ``sine``: peak height above the flat ground.
        slope_deg: ``slope``: incline angle.
        ramp_length_m: ``slope``: horizontal length of the incline.
        step_height_m: ``steps``: rise of each step.
        step_length_m: ``steps``: distance between risers (tread length).
        n_steps: ``steps``: number of steps.
        random_length_m: ``random``: length of the random section.
        random_max_slope_deg: ``random``: steepest slope of the random section.
        random_seed: ``random``: seed of ``np.random.default_rng``.
        piece_length_m: Length of the profile covered by one terrain box.
        lead_back_m: Flat ground also reaches this far behind x = 0.

    The whole track (``lead_in_m``, the obstacles and ``run_out_m``), and each length, is at
    most ``MAX_TRACK_LENGTH_M`` (200 m; the default is 5.5 m), the width and each height at
    most ``MAX_LENGTH_M`` (100 m, ``proleg.control._checks``), ``periods`` and ``n_steps``
    at most ``MAX_REPEATS`` (1000), and the track at most ``MAX_PIECES`` (20 000) boxes:
    longer tracks or finer pieces build models that take minutes (or all the memory).
    """

    kind: str = "sine"
    width_m: float = 0.8
    lead_in_m: float = 1.0
    run_out_m: float = 1.5
    periods: int = 2
    wavelength_m: float = 1.5
    height_m: float = 0.25
    slope_deg: float = 20.0
    ramp_length_m: float = 2.0
    step_height_m: float = 0.02
    step_length_m: float = 0.3
    n_steps: int = 5
    random_length_m: float = 3.0
    random_max_slope_deg: float = 20.0
    random_seed: int = 0
    piece_length_m: float = 0.05
    lead_back_m: float = 0.5

    def __post_init__(self) -> None:
        self._check_values()
        self._check_size()

    def _check_values(self) -> None:
        """Each value on its own: kinds, signs, integers, angles, the riser."""
        if self.kind not in KINDS:
            raise ValueError(f"terrain.kind must be one of {KINDS}, got {self.kind!r}")
        positive = (
            "width_m",
            "wavelength_m",
            "ramp_length_m",
            "step_length_m",
            "random_length_m",
            "piece_length_m",
        )
        for name in positive:
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0:
                raise ValueError(f"terrain.{name} must be > 0, got {value}")
        for name in ("lead_in_m", "run_out_m", "height_m", "step_height_m", "lead_back_m"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"terrain.{name} must be >= 0, got {value}")
        for name in ("periods", "n_steps", "random_seed"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"terrain.{name} must be an int, got {value!r}")
        if self.periods < 1:
            raise ValueError(f"terrain.periods must be >= 1, got {self.periods}")
        if self.n_steps < 1:
            raise ValueError(f"terrain.n_steps must be >= 1, got {self.n_steps}")
        if self.random_seed < 0:
            raise ValueError(f"terrain.random_seed must be >= 0, got {self.random_seed}")
        if not 0 <= self.slope_deg < 90:
            raise ValueError(f"terrain.slope_deg must be in [0, 90), got {self.slope_deg}")
        if not 0 < self.random_max_slope_deg < 90:
            raise ValueError(
                f"terrain.random_max_slope_deg must be in (0, 90), got {self.random_max_slope_deg}"
            )
        riser_m = self.step_height_m / math.tan(math.radians(STEP_RISER_DEG))
        if self.kind == "steps" and riser_m >= self.step_length_m:
            raise ValueError(
                f"terrain.step_length_m must exceed the riser's run {riser_m:.4f} m, "
                f"got {self.step_length_m}"
            )

    def _check_size(self) -> None:
        """The track's size: one that could never be built (or stepped) is refused."""
        lengths = (
            "lead_in_m",
            "run_out_m",
            "lead_back_m",
            "wavelength_m",
            "ramp_length_m",
            "step_length_m",
            "random_length_m",
            "piece_length_m",
        )
        for name in lengths:
            if getattr(self, name) > MAX_TRACK_LENGTH_M:
                raise ValueError(
                    f"terrain.{name} must be <= {MAX_TRACK_LENGTH_M:g} m (the longest track), "
                    f"got {getattr(self, name)}"
                )
        for name in ("width_m", "height_m", "step_height_m"):  # across and up: 100 m
            bounded(f"terrain.{name}", getattr(self, name), 0, MAX_LENGTH_M, "m", name == "width_m")
        for name in ("periods", "n_steps"):
            if getattr(self, name) > MAX_REPEATS:
                raise ValueError(
                    f"terrain.{name} must be <= {MAX_REPEATS}, got {getattr(self, name)}"
                )
        length = total_length_m(self)
        if length > MAX_TRACK_LENGTH_M:
            raise ValueError(
                f"terrain: the track (terrain.lead_in_m, the {self.kind} obstacles, "
                f"terrain.run_out_m) must be at most {MAX_TRACK_LENGTH_M:g} m long, "
                f"got {length:g} m"
            )
        if length / self.piece_length_m > MAX_PIECES:
            raise ValueError(
                f"terrain.piece_length_m must leave at most {MAX_PIECES} boxes on the "
                f"{length:g} m track (>= {length / MAX_PIECES:.3g} m), got {self.piece_length_m}"
            )


def obstacle_end_x_m(config: TerrainConfig) -> float:
    """Return the x where the obstacles end and the flat run-out begins.

    For ``flat`` this is ``lead_in_m``. For the default sine terrain it is 4.0 m.
    """
    length = {
        "flat": 0.0,
        "sine": config.periods * config.wavelength_m,
        "slope": config.ramp_length_m,
        "steps": config.n_steps * config.step_length_m,
        "random": config.random_length_m,
    }[config.kind]
    return config.lead_in_m + length


def total_length_m(config: TerrainConfig) -> float:
    """Return the x of the terrain's far end (obstacles end plus run-out)."""
    return obstacle_end_x_m(config) + config.run_out_m


@functools.lru_cache(maxsize=64)
def _random_components(config: TerrainConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Return amplitudes, wave numbers, phases and the slope scale of a ``random`` profile."""
    rng = np.random.default_rng(config.random_seed)
    lo, hi = RANDOM_WAVELENGTH_RANGE_M
    wavelengths = rng.uniform(lo, hi, RANDOM_COMPONENTS)
    amplitudes = rng.normal(0.0, 1.0, RANDOM_COMPONENTS)
    phases = rng.uniform(0.0, 2 * np.pi, RANDOM_COMPONENTS)
    k = 2 * np.pi / wavelengths
    u = np.linspace(0.0, config.random_length_m, int(config.random_length_m / 1e-3) + 1)
    slope = np.abs(_random_unscaled(u, config.random_length_m, amplitudes, k, phases)[1])
    scale = math.tan(math.radians(config.random_max_slope_deg)) / float(slope.max())
    return amplitudes, k, phases, scale


def _random_unscaled(
    u: np.ndarray, length: float, amplitudes: np.ndarray, k: np.ndarray, phases: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Return the unscaled random profile and its derivative at ``u`` in ``[0, length]``."""
    arg = np.outer(u, k) + phases
    s = np.sin(arg) @ amplitudes
    ds = (np.cos(arg) * k) @ amplitudes
    w = np.sin(np.pi * u / length) ** 2
    dw = (np.pi / length) * np.sin(2 * np.pi * u / length)
    return w * s, dw * s + w * ds


def height_m(config: TerrainConfig, x_m: np.ndarray) -> np.ndarray:
    """Return the terrain height at ``x_m``.

    Args:
        config: Terrain shape.
        x_m: Positions along the track, any shape.

    Returns:
        Heights, same shape as ``x_m``. Outside the obstacles the ground is flat: 0 before,
        the obstacles' final height after.
    """
    x = np.asarray(x_m, dtype=float)
    u = x - config.lead_in_m
    length = obstacle_end_x_m(config) - config.lead_in_m
    inside = (u >= 0) & (u <= length)
    if config.kind == "flat":
        return np.zeros_like(x)
    if config.kind == "sine":
        z = 0.5 * config.height_m * (1 - np.cos(2 * np.pi * u / config.wavelength_m))
        return np.where(inside, z, 0.0)
    if config.kind == "slope":
        return np.tan(np.radians(config.slope_deg)) * np.clip(u, 0.0, length)
    if config.kind == "steps":
        riser = config.step_height_m / math.tan(math.radians(STEP_RISER_DEG))
        u_steps = np.clip(u, 0.0, config.n_steps * config.step_length_m)
        n_done = np.minimum(np.floor(u_steps / config.step_length_m), config.n_steps - 1)
        rem = u_steps - n_done * config.step_length_m
        return config.step_height_m * (n_done + np.clip(rem / riser, 0.0, 1.0))
    amplitudes, k, phases, scale = _random_components(config)
    z, _ = _random_unscaled(np.clip(u, 0.0, length), length, amplitudes, k, phases)
    return scale * z


def _corners_m(config: TerrainConfig) -> np.ndarray:
    """Return the x of the corners of a piecewise-linear profile (empty if smooth)."""
    x0 = config.lead_in_m
    if config.kind == "slope":
        return np.array([x0, x0 + config.ramp_length_m])
    if config.kind == "steps":
        riser = config.step_height_m / math.tan(math.radians(STEP_RISER_DEG))
        starts = x0 + config.step_length_m * np.arange(config.n_steps)
        return np.concatenate([starts, starts + riser])
    return np.array([x0, obstacle_end_x_m(config)])


def profile_points_m(config: TerrainConfig) -> tuple[np.ndarray, np.ndarray]:
    """Return the vertices of the box chain's top surface.

    Collinear neighbouring pieces are merged, so flat stretches are a single piece.

    Returns:
        ``(x, z)``, each of shape ``(n_pieces + 1,)``, x increasing from ``-lead_back_m`` to
        ``total_length_m``.
    """
    x_start, x_end = -config.lead_back_m, total_length_m(config)
    if config.kind in ("sine", "random"):
        # A grid through the obstacles' start, so flat and curved parts meet at a vertex.
        step = config.piece_length_m
        k_lo = math.floor((x_start - config.lead_in_m) / step)
        k_hi = math.ceil((x_end - config.lead_in_m) / step)
        grid = np.clip(config.lead_in_m + step * np.arange(k_lo, k_hi + 1), x_start, x_end)
    else:
        grid = np.array([x_start, x_end])
    x = np.unique(np.concatenate([grid, _corners_m(config)]))
    x = x[(x >= x_start) & (x <= x_end)]
    x = x[np.concatenate([[True], np.diff(x) > 1e-9])]
    z = height_m(config, x)
    keep = np.ones(len(x), dtype=bool)
    slopes = np.diff(z) / np.diff(x)
    keep[1:-1] = ~np.isclose(slopes[1:], slopes[:-1], rtol=0.0, atol=1e-12)
    return x[keep], z[keep]


def add_terrain(spec: mujoco.MjSpec, config: TerrainConfig, friction: float) -> None:
    """Add the terrain to ``spec``'s world body as static geoms ``ground_0``, ``ground_1``...

    Args:
        spec: Model under construction.
        config: Terrain shape.
        friction: Sliding friction coefficient of the terrain (condim 3).
    """
    friction3 = [friction, 0.005, 0.0001]
    half_w = config.width_m / 2
    if config.kind == "flat":
        half_len = (total_length_m(config) + config.lead_back_m) / 2
        spec.worldbody.add_geom(
            name="ground_0",
            type=mujoco.mjtGeom.mjGEOM_PLANE,
            size=[half_len, half_w, 0.05],
            pos=[total_length_m(config) - half_len, 0.0, 0.0],
            friction=friction3,
            condim=3,
            rgba=_GROUND_RGBA,
        )
        return
    x, z = profile_points_m(config)
    for k in range(len(x) - 1):
        dx, dz = x[k + 1] - x[k], z[k + 1] - z[k]
        chord = math.hypot(dx, dz)
        phi = math.atan2(dz, dx)
        normal = np.array([-math.sin(phi), 0.0, math.cos(phi)])
        mid = np.array([(x[k] + x[k + 1]) / 2, 0.0, (z[k] + z[k + 1]) / 2])
        # A rotation by -phi about +y turns the box's x axis onto the chord's direction.
        quat = [math.cos(-phi / 2), 0.0, math.sin(-phi / 2), 0.0]
        spec.worldbody.add_geom(
            name=f"ground_{k}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[chord / 2 + BOX_OVERLAP_M, half_w, BOX_THICKNESS_M / 2],
            pos=mid - normal * (BOX_THICKNESS_M / 2),
            quat=quat,
            friction=friction3,
            condim=3,
            rgba=_GROUND_RGBA,
        )
