"""Assemble robot, terrain and physics into a MuJoCo model; find things in it by name."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from proleg.world.physics import PhysicsConfig, apply_physics
from proleg.world.robot import RobotConfig, add_robot
from proleg.world.terrain import TerrainConfig, add_terrain, height_m

#: Shadow map size for rendering; MuJoCo's default 4096 renders 4-6x slower on a CPU.
SHADOW_SIZE = 1024


def build_spec(
    robot: RobotConfig, terrain: TerrainConfig, physics: PhysicsConfig, head_x_m: float
) -> mujoco.MjSpec:
    """Build the model specification of the robot on the terrain.

    The robot starts lying straight with the centre of its head segment at ``head_x_m`` and
    its pads' bottoms at the highest ground height under its length, so it never starts
    inside the terrain (on flat ground: resting on it). Angles in the spec are in radians.

    Args:
        robot: Robot parameters; ``robot.friction`` is used for the terrain as well.
        terrain: Terrain shape.
        physics: Simulation options.
        head_x_m: x of the head segment's centre.

    Returns:
        A new, uncompiled ``MjSpec``.
    """
    spec = mujoco.MjSpec()
    spec.modelname = "proleg"
    spec.compiler.degree = False
    apply_physics(spec, physics)
    spec.visual.quality.shadowsize = SHADOW_SIZE
    spec.worldbody.add_light(
        name="sun",
        type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
        pos=[0.0, 0.0, 3.0],
        dir=[0.3, 0.4, -1.0],
        diffuse=[0.8, 0.8, 0.8],
        castshadow=True,
    )
    add_terrain(spec, terrain, robot.friction)
    tail_x_m = head_x_m - robot.body_length_m + robot.segment_length_m / 2
    x_under = np.linspace(tail_x_m - robot.segment_length_m, head_x_m + robot.segment_length_m, 200)
    ground_z_m = float(np.max(height_m(terrain, x_under)))
    add_robot(spec, robot, head_x_m, ground_z_m)
    return spec


def build_model(
    robot: RobotConfig, terrain: TerrainConfig, physics: PhysicsConfig, head_x_m: float
) -> mujoco.MjModel:
    """Build and compile the model; see :func:`build_spec`."""
    return build_spec(robot, terrain, physics, head_x_m).compile()


def to_xml(
    robot: RobotConfig, terrain: TerrainConfig, physics: PhysicsConfig, head_x_m: float
) -> str:
    """Return the model as MJCF text, loadable with ``mujoco.MjModel.from_xml_string``.

    MuJoCo writes numbers with 6 significant digits, so positions in the reloaded model
    differ from :func:`build_model`'s by up to ~1e-5 relative; use the XML for inspection
    and rendering, :func:`build_model` for experiments.
    """
    spec = build_spec(robot, terrain, physics, head_x_m)
    spec.compile()
    return spec.to_xml()


def _count(model: mujoco.MjModel, obj: mujoco.mjtObj, prefix: str) -> int:
    """Return how many consecutive names ``{prefix}1, {prefix}2, ...`` exist in ``model``."""
    n = 0
    while mujoco.mj_name2id(model, obj, f"{prefix}{n + 1}") >= 0:
        n += 1
    return n


def _ids(model: mujoco.MjModel, obj: mujoco.mjtObj, prefix: str, n: int) -> np.ndarray:
    """Return the ids of ``{prefix}1 .. {prefix}n``, raising ``KeyError`` for a missing one."""
    ids = np.array([mujoco.mj_name2id(model, obj, f"{prefix}{i}") for i in range(1, n + 1)])
    if np.any(ids < 0):
        missing = [f"{prefix}{i + 1}" for i in np.flatnonzero(ids < 0)]
        raise KeyError(f"model lacks {missing}")
    return ids.astype(np.intp)


def _vector_adr(model: mujoco.MjModel, prefix: str, n: int) -> np.ndarray:
    """The sensordata addresses of the 3-vector sensors ``{prefix}1..n``, ``(n, 3)``."""
    ids = _ids(model, mujoco.mjtObj.mjOBJ_SENSOR, prefix, n)
    if np.any(model.sensor_dim[ids] != 3):
        raise KeyError(f"sensors {prefix}1..{n} must have 3 values each")
    return (model.sensor_adr[ids][:, None] + np.arange(3)).astype(np.intp)


@dataclass(frozen=True, eq=False)
class RobotIndex:
    """Where the robot's quantities live in ``MjModel``/``MjData`` arrays, found by name.

    Read pad forces as ``data.sensordata[index.touch_adr]`` (shape ``(n_pads,)``, N), joint
    angles as ``data.qpos[index.joint_qpos_adr]`` (shape ``(n_joints,)``, rad), and set servo
    commands with ``data.ctrl[index.actuator_ids] = angles``.

    Attributes:
        n_segments: Number of segments found (``segment_1 .. segment_n``).
        segment_body_ids: Body ids of ``segment_1..n``, head first; ``(n_segments,)``.
        root_body_id: Body id of the head, root of the robot's kinematic tree.
        root_qpos_adr: qpos address of the free joint ``root`` (3 position + 4 quaternion).
        joint_ids: Joint ids of ``joint_1..n-1``; ``(n_joints,)``.
        joint_qpos_adr: qpos addresses of the hinges; ``(n_joints,)``.
        joint_dof_adr: qvel / dof addresses of the hinges; ``(n_joints,)``.
        actuator_ids: Actuator ids of ``servo_1..n-1``; ``(n_joints,)``.
        touch_adr: sensordata addresses of ``touch_1..n``; ``(n_pads,)``.
        pad_geom_ids: Geom ids of ``pad_1..n``; ``(n_pads,)``.
        segment_geom_ids: Geom ids of ``segment_geom_1..n``; ``(n_segments,)``.
        accel_adr: sensordata addresses of the accelerometers ``accel_1..n`` (x, y, z of
            each), ``(n_segments, 3)``; None for a robot without IMU (``robot.imu``).
        gyro_adr: sensordata addresses of the gyros ``gyro_1..n``, ``(n_segments, 3)``, or
            None.
    """

    n_segments: int
    segment_body_ids: np.ndarray
    root_body_id: int
    root_qpos_adr: int
    joint_ids: np.ndarray
    joint_qpos_adr: np.ndarray
    joint_dof_adr: np.ndarray
    actuator_ids: np.ndarray
    touch_adr: np.ndarray
    pad_geom_ids: np.ndarray
    segment_geom_ids: np.ndarray
    accel_adr: np.ndarray | None = None
    gyro_adr: np.ndarray | None = None

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> RobotIndex:
        """Look up every named element of the robot in ``model``.

        Raises:
            KeyError: If an element of the robot is missing.
        """
        obj = mujoco.mjtObj
        n = _count(model, obj.mjOBJ_BODY, "segment_")
        if n < 2:
            raise KeyError(f"model has {n} bodies named segment_1, segment_2, ...; need >= 2")
        joint_ids = _ids(model, obj.mjOBJ_JOINT, "joint_", n - 1)
        touch_ids = _ids(model, obj.mjOBJ_SENSOR, "touch_", n)
        root_joint = mujoco.mj_name2id(model, obj.mjOBJ_JOINT, "root")
        if root_joint < 0:
            raise KeyError("model lacks the free joint 'root'")
        segment_body_ids = _ids(model, obj.mjOBJ_BODY, "segment_", n)
        imu = mujoco.mj_name2id(model, obj.mjOBJ_SENSOR, "accel_1") >= 0
        return cls(
            n_segments=n,
            segment_body_ids=segment_body_ids,
            root_body_id=int(segment_body_ids[0]),
            root_qpos_adr=int(model.jnt_qposadr[root_joint]),
            joint_ids=joint_ids,
            joint_qpos_adr=model.jnt_qposadr[joint_ids].astype(np.intp),
            joint_dof_adr=model.jnt_dofadr[joint_ids].astype(np.intp),
            actuator_ids=_ids(model, obj.mjOBJ_ACTUATOR, "servo_", n - 1),
            touch_adr=model.sensor_adr[touch_ids].astype(np.intp),
            pad_geom_ids=_ids(model, obj.mjOBJ_GEOM, "pad_", n),
            segment_geom_ids=_ids(model, obj.mjOBJ_GEOM, "segment_geom_", n),
            accel_adr=_vector_adr(model, "accel_", n) if imu else None,
            gyro_adr=_vector_adr(model, "gyro_", n) if imu else None,
        )

    @property
    def n_joints(self) -> int:
        """Number of hinges."""
        return self.n_segments - 1

    def pad_forces_n(self, data: mujoco.MjData) -> np.ndarray:
        """Return each pad's normal contact force, head first; shape ``(n_pads,)``."""
        return data.sensordata[self.touch_adr]

    def joint_angles_rad(self, data: mujoco.MjData) -> np.ndarray:
        """Return the hinge angles, ``joint_1`` first; shape ``(n_joints,)``."""
        return data.qpos[self.joint_qpos_adr]

    def com_m(self, data: mujoco.MjData) -> np.ndarray:
        """Return the robot's centre of mass (after ``mj_forward``/``mj_step``); ``(3,)``."""
        return data.subtree_com[self.root_body_id].copy()

    def segment_x_m(self, data: mujoco.MjData) -> np.ndarray:
        """Return the x of each segment's centre, head first; shape ``(n_segments,)``."""
        return data.xpos[self.segment_body_ids, 0]
