"""Simulation options: timestep, control step, integrator, solver, gravity."""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco

from proleg.control._checks import (
    MAX_ACCELERATION_M_PER_S2,
    MAX_TIME_CONSTANT_S,
    MAX_TIMESTEP_S,
    bounded,
)

#: The most physics steps per control step (``control_step_s / timestep_s``).
MAX_SUBSTEPS = 1000

INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
}

SOLVERS = {
    "cg": mujoco.mjtSolver.mjSOL_CG,
    "newton": mujoco.mjtSolver.mjSOL_NEWTON,
    "pgs": mujoco.mjtSolver.mjSOL_PGS,
}


@dataclass(frozen=True)
class PhysicsConfig:
    """How the world is stepped.

    Attributes:
        timestep_s: Physics timestep.
        control_step_s: Duration of one control step (one CPG time step t of the paper);
            a positive integer multiple of ``timestep_s``, at most ``MAX_SUBSTEPS`` (1000)
            times it (the default is 25: finer physics makes an episode take hours).
        integrator: One of ``"euler"``, ``"implicit"``, ``"implicitfast"``, ``"rk4"``.
        solver: Constraint solver, one of ``"cg"``, ``"newton"``, ``"pgs"``.
        gravity_m_per_s2: Vertical gravity (negative pulls down).
        contact_timeconst_s: Time constant of every geom's contact (``solref[0]``, damping
            ratio 1); at least ``2 * timestep_s`` (MuJoCo would raise it silently). Stiffer
            than MuJoCo's default 0.02 s, because soft contacts let the stance pads creep
            downhill: the open-loop gait climbs 20 / 25 / 28 degree inclines at 25 / 20 / 9
            mm per period with 0.005 s, but 14 / 3 / -11 with 0.02 s (flat: 34 vs 33).

    The steps are at most ``MAX_TIMESTEP_S`` (1 s), the contact's time constant
    ``MAX_TIME_CONSTANT_S`` (100 s) and gravity ``MAX_ACCELERATION_M_PER_S2`` (1000 m/s²)
    either way (``proleg.control._checks``).
    """

    timestep_s: float = 0.002
    control_step_s: float = 0.05
    integrator: str = "implicitfast"
    solver: str = "newton"
    gravity_m_per_s2: float = -9.81
    contact_timeconst_s: float = 0.005

    def __post_init__(self) -> None:
        for name in ("timestep_s", "control_step_s", "contact_timeconst_s"):
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0:
                raise ValueError(f"physics.{name} must be > 0, got {value}")
        for name in ("timestep_s", "control_step_s"):
            bounded(f"physics.{name}", getattr(self, name), 0, MAX_TIMESTEP_S, "s", True)
        bounded(
            "physics.contact_timeconst_s",
            self.contact_timeconst_s,
            0,
            MAX_TIME_CONSTANT_S,
            "s",
            True,
        )
        ratio = self.control_step_s / self.timestep_s
        if round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-6:
            raise ValueError(
                f"physics.control_step_s must be a positive integer multiple of timestep_s "
                f"({self.timestep_s}), got {self.control_step_s}"
            )
        if round(ratio) > MAX_SUBSTEPS:
            raise ValueError(
                f"physics.timestep_s must be >= control_step_s / {MAX_SUBSTEPS} "
                f"({self.control_step_s / MAX_SUBSTEPS:g}): at most {MAX_SUBSTEPS} physics steps "
                f"per control step, got {self.timestep_s} ({round(ratio)} steps)"
            )
        if self.contact_timeconst_s < 2 * self.timestep_s:
            raise ValueError(
                f"physics.contact_timeconst_s must be >= 2 * timestep_s "
                f"({2 * self.timestep_s}), got {self.contact_timeconst_s}"
            )
        if self.integrator not in INTEGRATORS:
            raise ValueError(
                f"physics.integrator must be one of {tuple(INTEGRATORS)}, got {self.integrator!r}"
            )
        if self.solver not in SOLVERS:
            raise ValueError(f"physics.solver must be one of {tuple(SOLVERS)}, got {self.solver!r}")
        if not math.isfinite(self.gravity_m_per_s2):
            raise ValueError(
                f"physics.gravity_m_per_s2 must be finite, got {self.gravity_m_per_s2}"
            )
        g_max = MAX_ACCELERATION_M_PER_S2
        bounded("physics.gravity_m_per_s2", self.gravity_m_per_s2, -g_max, g_max, "m/s²")

    @property
    def substeps(self) -> int:
        """Physics steps per control step: ``mj_step(model, data, substeps)``."""
        return round(self.control_step_s / self.timestep_s)


def apply_physics(spec: mujoco.MjSpec, config: PhysicsConfig) -> None:
    """Set ``spec``'s timestep, integrator, solver, gravity and default contact stiffness.

    Call it before adding geoms: the contact time constant goes into the spec's default
    class, which MuJoCo applies to geoms when they are created.
    """
    spec.option.timestep = config.timestep_s
    spec.option.integrator = INTEGRATORS[config.integrator]
    spec.option.solver = SOLVERS[config.solver]
    spec.option.gravity = [0.0, 0.0, config.gravity_m_per_s2]
    spec.default.geom.solref = [config.contact_timeconst_s, 1.0]
