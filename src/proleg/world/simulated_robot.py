"""The simulated robot: ``proleg.robot.interface.Robot`` on one MuJoCo world.

The same world as an episode's (``Simulation`` of the scenario's robot, terrain and
physics, the robot at its start pose), driven from outside: ``read_forces_n`` reads the
touch pads, each ``write_targets_rad`` (and ``command_safe_posture``) sends the servo
targets and advances one control step of physics (``physics.substeps`` MuJoCo steps, 0.05 s
of simulated time). It never waits: its ``clock`` is a ``SimulatedClock`` that jumps to each
deadline, so the loop of ``StepKernel.step`` (pads → controller → physics) runs through it
bit for bit as in an episode, as fast as the physics goes. ``proleg robot-sim`` serves it on
a pseudo-terminal with ``proleg.robot.wire_server.RobotServer``, its frames' ``time_ms``
the world's simulated time (``world_clock``).
"""

from __future__ import annotations

import numpy as np

from proleg.robot.interface import SimulatedClock, as_targets
from proleg.world.simulation import Simulation
from proleg.world.task import WorldConfig


class SimulationClock:
    """The simulated time of a ``Simulation``: control steps taken × the control step.

    ``sleep_until`` returns at once (the world only moves when it is commanded).
    """

    def __init__(self, simulation: Simulation) -> None:
        self._simulation = simulation

    def now_s(self) -> float:
        """Seconds of simulated time since the world's reset."""
        return self._simulation.step_count * self._simulation.control_step_s

    def sleep_until(self, time_s: float) -> None:
        """Nothing to wait for."""


class SimulatedRobot:
    """A robot of the scenario in its MuJoCo world, one control step per command.

    Args:
        config: the scenario (robot, terrain, physics and the start ``episode.head_x_m``).

    Attributes:
        simulation: the world (one of them).
        n_joints, n_pads: J and I of the scenario's robot.
        clock: paces a drive of this robot (jumps, never waits).
        world_clock: the simulated time of the world (control steps × 0.05 s).
        targets_rad: every target received since the reset, (steps, J), the safe
            posture's zeros included; ``forces_n``: every force read, (reads, I).
    """

    def __init__(self, config: WorldConfig) -> None:
        robot = config.robot
        self.simulation = Simulation(
            robot, config.terrain, config.physics, config.episode.head_x_m, batch_size=1
        )
        self.n_joints = robot.n_joints
        self.n_pads = robot.n_segments
        self.clock = SimulatedClock()
        self.world_clock = SimulationClock(self.simulation)
        self._targets: list[np.ndarray] = []
        self._forces: list[np.ndarray] = []

    def reset(self) -> None:
        """The robot back at its start pose, the records emptied (a new episode)."""
        self.simulation.reset()
        self._targets.clear()
        self._forces.clear()

    @property
    def targets_rad(self) -> np.ndarray:
        """Every target commanded since the reset, (steps, J)."""
        return np.array(self._targets).reshape(-1, self.n_joints)

    @property
    def forces_n(self) -> np.ndarray:
        """Every pad force read since the reset, (reads, I)."""
        return np.array(self._forces).reshape(-1, self.n_pads)

    def read_forces_n(self) -> np.ndarray:
        """The touch sensors now, (1, I) newtons."""
        force = self.simulation.pad_forces_n().copy()
        self._forces.append(force[0])
        return force

    def write_targets_rad(self, target_rad: np.ndarray) -> None:
        """Servo targets φ, (1, J) or (J,), then one control step of physics.

        Raises:
            SimulationDiverged: MuJoCo warned or raised.
        """
        target = as_targets(target_rad, self.n_joints)
        self._targets.append(target.copy())
        self.simulation.step(target[None, :])

    def command_safe_posture(self) -> None:
        """Every servo to 0 rad, then one control step of physics."""
        self.write_targets_rad(np.zeros(self.n_joints))

    def close(self) -> None:
        """Nothing to release."""
