"""Perturbed worlds for evaluation: crossing as a probability, not one knife-edge episode.

A crossing near the 4000-step limit can flip on a small physics detail (the timestep, 1e-3
kg·m² of servo inertia), so an evaluation runs N episodes: the first the nominal one, the
others each with its own start shift and robot drawn from ``PerturbationRanges`` by one
``numpy.random.Generator`` (the same seed, the same worlds).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from proleg.world.robot import RobotConfig

#: The widest relative spread of friction and masses (±90 %: both stay positive).
MAX_RELATIVE_SPREAD = 0.9
#: The largest servo armature drawn (kg·m²; a hobby servo's reflected rotor inertia is
#: of the order of 1e-4 to 1e-3).
MAX_ARMATURE_KGM2 = 0.1


@dataclass(frozen=True)
class PerturbationRanges:
    """How far each perturbed episode's world may differ from the nominal one.

    Attributes:
        start_shift_m: the start moves along x by up to ± this (on the flat lead-in).
        friction_spread: the robot's friction is scaled by a factor in 1 ± this.
        mass_spread: each of the segment and pad masses is scaled by a factor in 1 ± this.
        armature_max_kgm2: each servo's armature is drawn in [0, this] (one value per
            world, the same for its joints), added to the nominal armature.
    """

    start_shift_m: float = 0.1
    friction_spread: float = 0.0
    mass_spread: float = 0.0
    armature_max_kgm2: float = 0.0

    def __post_init__(self) -> None:
        for name in ("friction_spread", "mass_spread"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 <= value <= MAX_RELATIVE_SPREAD):
                raise ValueError(f"{name} must be in 0..{MAX_RELATIVE_SPREAD}, got {value}")
        if not (
            math.isfinite(self.armature_max_kgm2)
            and 0 <= self.armature_max_kgm2 <= MAX_ARMATURE_KGM2
        ):
            raise ValueError(
                f"armature_max_kgm2 must be in 0..{MAX_ARMATURE_KGM2}, got {self.armature_max_kgm2}"
            )
        if not (math.isfinite(self.start_shift_m) and self.start_shift_m >= 0):
            raise ValueError(f"start_shift_m must be >= 0, got {self.start_shift_m}")

    @property
    def changes_the_robot(self) -> bool:
        """Whether any robot parameter is perturbed (then every world needs its own model)."""
        return bool(self.friction_spread or self.mass_spread or self.armature_max_kgm2)


#: The standard perturbed worlds of the studies (``proleg evaluate --perturbed``,
#: ``scripts/perturbed_study.py``'s defaults): starts within ±0.1 m, friction and masses
#: within ±10 %, servo armature raised by up to 0.003 kg·m².
STANDARD_PERTURBATION = PerturbationRanges(
    start_shift_m=0.1, friction_spread=0.1, mass_spread=0.1, armature_max_kgm2=0.003
)
#: The standard number of worlds: the nominal one and 19 drawn (seed 0).
STANDARD_EPISODES = 20


@dataclass(frozen=True)
class PerturbedWorld:
    """One evaluation episode's world.

    Attributes:
        start_shift_m: the start's shift along x.
        robot: the robot of that episode.
    """

    start_shift_m: float
    robot: RobotConfig

    def as_dict(self) -> dict[str, float]:
        """The perturbed values, for reports."""
        return {
            "start_shift_m": self.start_shift_m,
            "friction": self.robot.friction,
            "segment_mass_kg": self.robot.segment_mass_kg,
            "pad_mass_kg": self.robot.pad_mass_kg,
            "joint_armature_kgm2": self.robot.joint_armature_kgm2,
        }


def perturbed_worlds(
    robot: RobotConfig, ranges: PerturbationRanges, n: int, rng: np.random.Generator
) -> list[PerturbedWorld]:
    """``n`` worlds: the nominal one first, then ``n - 1`` drawn from ``ranges`` by ``rng``.

    Every quantity is drawn for every world whether its range is 0 or not, so a world's
    start shift does not depend on which other ranges are set.
    """
    worlds = [PerturbedWorld(0.0, robot)]
    for _ in range(n - 1):
        shift, friction, segment, pad, armature = rng.uniform(-1.0, 1.0, 5)
        worlds.append(
            PerturbedWorld(
                float(shift * ranges.start_shift_m),
                dataclasses.replace(
                    robot,
                    friction=robot.friction * (1.0 + friction * ranges.friction_spread),
                    segment_mass_kg=robot.segment_mass_kg * (1.0 + segment * ranges.mass_spread),
                    pad_mass_kg=robot.pad_mass_kg * (1.0 + pad * ranges.mass_spread),
                    joint_armature_kgm2=robot.joint_armature_kgm2
                    + (armature + 1.0) / 2.0 * ranges.armature_max_kgm2,
                ),
            )
        )
    return worlds
