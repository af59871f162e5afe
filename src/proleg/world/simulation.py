"""B copies of a scenario's MuJoCo model, stepped in lockstep on ``mujoco.batch.Batch``.

One world or many go through the same code: ``Batch`` runs the B simulations on a thread
pool in one native call per control step, bit-identical to a loop over single ``MjData``
at any thread count (MuJoCo's documented guarantee, checked in the tests).
"""

from __future__ import annotations

import os

import mujoco
import numpy as np
from mujoco.batch import Batch, SimulationError

from proleg.world.model import RobotIndex, build_model
from proleg.world.physics import PhysicsConfig
from proleg.world.robot import RobotConfig
from proleg.world.terrain import TerrainConfig

WARNING_NAMES = [name for name in mujoco.mjtWarning.__members__ if name != "mjNWARNING"]


class SimulationDiverged(RuntimeError):
    """MuJoCo warned (unstable or diverged simulation) or raised during a control step."""


def default_threads(batch_size: int) -> int:
    """One thread per core, but no more threads than worlds."""
    return max(1, min(batch_size, os.cpu_count() or 1))


class Simulation:
    """B worlds of one scenario.

    Args:
        robot: Table I and the servo.
        terrain: the ground.
        physics: timestep, control step, solver.
        head_x_m: where the head starts.
        batch_size: B.
        nthread: threads of the batch (default: one per core, at most B).
        seeds: the seed of each world, only to name it in error messages.
    """

    def __init__(
        self,
        robot: RobotConfig,
        terrain: TerrainConfig,
        physics: PhysicsConfig,
        head_x_m: float,
        batch_size: int = 1,
        nthread: int | None = None,
        seeds: list[int] | None = None,
    ) -> None:
        if batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        self.model = build_model(robot, terrain, physics, head_x_m)
        self.index = RobotIndex.from_model(self.model)
        self.substeps = physics.substeps
        self.control_step_s = physics.control_step_s
        self.batch_size = int(batch_size)
        self.seeds = list(seeds) if seeds is not None else list(range(batch_size))
        nthread = default_threads(batch_size) if nthread is None else nthread
        self.batch = Batch(self.model, self.batch_size, nthread)
        self._ctrl = self.batch.bind("ctrl")
        self._sensordata = self.batch.bind("sensordata")
        self._xpos = self.batch.bind("xpos")
        self._subtree_com = self.batch.bind("subtree_com")
        self._qpos = self.batch.bind("qpos")
        # views (basic indexing, no copies) of what is read or written every control step
        actuators = self.index.actuator_ids
        contiguous = np.array_equal(
            actuators, np.arange(actuators[0], actuators[0] + len(actuators))
        )
        self._servo_ctrl = (
            self._ctrl[:, int(actuators[0]) : int(actuators[0]) + len(actuators)]
            if contiguous
            else None
        )
        touch = self.index.touch_adr
        self._touch = (
            slice(int(touch[0]), int(touch[0]) + len(touch))
            if np.array_equal(touch, np.arange(touch[0], touch[0] + len(touch)))
            else touch
        )  # a slice reads the pads ~3x faster than a gather at B = 1
        self._com_view = self._subtree_com[:, self.index.root_body_id]
        self._tail_x_view = self._xpos[:, self.index.segment_body_ids[-1], 0]
        self._warning_counts = self.batch.warning[:, :, 1]  # mjWarningStat: (lastinfo, number)
        self.step_count = 0
        self.reset()

    def reset(self, start_shift_m: np.ndarray | None = None) -> None:
        """Every world back to the initial pose, derived quantities computed.

        Args:
            start_shift_m: optional shift of each world's start along x, (B,); the robot
                must still start on flat ground.
        """
        self.batch.reset()
        if start_shift_m is not None:
            shift = np.asarray(start_shift_m, dtype=np.float64).reshape(self.batch_size)
            self._qpos[:, self.index.root_qpos_adr] += shift
            self.batch.forward()
        self.step_count = 0
        self._check()

    @property
    def com_view(self) -> np.ndarray:
        """A live, read-only view of the centres of mass, (B, 3) (``com_m`` copies)."""
        return self._com_view

    @property
    def tail_x_view(self) -> np.ndarray:
        """A live, read-only view of the tail segments' x, (B,) (``tail_x_m`` copies)."""
        return self._tail_x_view

    def pad_forces_n(self) -> np.ndarray:
        """Raw pad forces R, head first, (B, n_pads), newtons."""
        touch = self._touch
        if isinstance(touch, slice):
            return self._sensordata[:, touch].copy()
        return self._sensordata[:, touch]

    def com_m(self) -> np.ndarray:
        """The robot's centre of mass, (B, 3)."""
        return self._com_view.copy()

    def segment_pos_m(self) -> np.ndarray:
        """Each segment's centre, head first, (B, n_segments, 3)."""
        return self._xpos[:, self.index.segment_body_ids].copy()

    def tail_x_m(self) -> np.ndarray:
        """X of the tail segment's centre, (B,)."""
        return self._tail_x_view.copy()

    @property
    def has_imu(self) -> bool:
        """Whether the robot carries the inertial sensors (``robot.imu``)."""
        return self.index.accel_adr is not None

    def imu(self) -> tuple[np.ndarray, np.ndarray]:
        """The accelerometers and gyros of every segment, head first, each (B, n_segments, 3).

        Read after the control step's physics substeps, as the pads are: MuJoCo computed
        them in the last substep (before its integration), in each segment's site frame.
        The accelerometer gives the specific force in m/s² (gravity included: +9.81 along
        z lying still on flat ground), the gyro the angular velocity in rad/s.

        Raises:
            ValueError: the robot has no IMU (``robot.imu = false``).
        """
        index = self.index
        if index.accel_adr is None or index.gyro_adr is None:
            raise ValueError("the robot has no inertial sensors (set robot.imu = true)")
        return self._sensordata[:, index.accel_adr], self._sensordata[:, index.gyro_adr]

    def segment_pitch_rad(self) -> np.ndarray:
        """Each segment's true pitch, nose (+x end) up positive, head first, (B, n_segments).

        The elevation of the segment's x axis: atan2(x_z, sqrt(x_x² + x_y²)) from its
        orientation matrix (the reference that the IMU's filtered pitch estimates).
        """
        xmat = self.batch.bind("xmat")[:, self.index.segment_body_ids]
        return np.arctan2(xmat[..., 6], np.hypot(xmat[..., 0], xmat[..., 3]))

    def joint_angles_rad(self) -> np.ndarray:
        """Hinge angles, joint 1 first, (B, n_joints)."""
        return self._qpos[:, self.index.joint_qpos_adr].copy()

    def step(self, target_rad: np.ndarray, active: np.ndarray | None = None) -> None:
        """Send the servo targets and advance one control step (``substeps`` mj_steps).

        Args:
            target_rad: servo targets, (B, n_joints).
            active: which worlds to advance, (B,) bool; the others stay frozen (None: all).

        Raises:
            SimulationDiverged: a world raised or MuJoCo warned; names warning, step, seed.
        """
        if self._servo_ctrl is not None:
            self._servo_ctrl[...] = target_rad
        else:
            self._ctrl[:, self.index.actuator_ids] = target_rad
        all_active = active is None or all(active.tolist())
        ids = None if all_active else np.flatnonzero(active)
        try:
            self.batch.step(ids=ids, nstep=self.substeps)
        except SimulationError as error:
            world = int(error.ids[0])
            raise SimulationDiverged(
                f"MuJoCo raised in world {world} (seed {self.seeds[world]}) at control step "
                f"{self.step_count}: {error}"
            ) from None
        self._check()
        self.step_count += 1

    def _check(self) -> None:
        counts = self._warning_counts
        if np.count_nonzero(counts):
            world, warning = (int(v) for v in np.argwhere(counts)[0])
            raise SimulationDiverged(
                f"MuJoCo warning {WARNING_NAMES[warning]} in world {world} "
                f"(seed {self.seeds[world]}) at control step {self.step_count} (0-based): the "
                "simulation is unstable or diverged"
            )

    def get_data(self, world: int = 0) -> mujoco.MjData:
        """World ``world``'s state in a fresh MjData with derived quantities, for rendering."""
        data = self.batch.get_data(world)
        mujoco.mj_forward(self.model, data)
        return data
