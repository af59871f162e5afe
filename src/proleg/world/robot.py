"""The caterpillar robot: a chain of rigid segments with pitch servos and touch pads.

The robot of the paper (Table I, Fig. 5) read as in ``NOTES.md``: ``n_segments`` rigid boxes
joined by ``n_segments - 1`` actuated pitch joints, one touch pad under each segment.

Frame and names (1-based, as in the paper):

* The robot's forward direction is +x. ``segment_1`` is the head, at the +x end;
  ``segment_{i+1}`` lies behind ``segment_i`` (toward -x).
* ``joint_i`` connects ``segment_i`` and ``segment_{i+1}`` and sits in the middle of the gap
  between them; its axis is +y. A positive angle bends the body concave-up ("upside bending",
  Fig. 2): with ``segment_i`` held fixed, a positive ``joint_i`` raises the tail-side end of
  ``segment_{i+1}``.
* Bodies ``segment_i``, box geoms ``segment_geom_i``, pad geoms ``pad_i``, sites
  ``pad_site_i``, touch sensors ``touch_i``, position actuators ``servo_i``; the head carries
  the free joint ``root`` and the tracking camera ``track``.
* With ``robot.imu = true``, each segment also carries an inertial sensor at its centre:
  site ``imu_site_i`` (axes those of the segment: x forward, y the joint axis, z up out of
  the segment's top), MuJoCo's accelerometer ``accel_i`` and gyro ``gyro_i`` on it (3
  values each, in the site's frame; the accelerometer reads the specific force, +9.81 m/s²
  along z for a segment lying still on flat ground). One per segment, not one on the
  head: each module of the modular robot carries its own board (the paper's modules are
  identical), so every module has its own pitch, an input as wide as the module states
  S; the head's IMU alone could not tell a bent body from a tilted one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from proleg.control._checks import (
    MAX_DAMPING_NMS_PER_RAD,
    MAX_FORCE_N,
    MAX_FRICTION,
    MAX_GAIN_NM_PER_RAD,
    MAX_INERTIA_KGM2,
    MAX_LENGTH_M,
    MAX_MASS_KG,
    MAX_TIME_CONSTANT_S,
    MAX_TORQUE_NM,
    bounded,
)

#: The most segments of a robot (the model, the network and the filters grow with them).
MAX_SEGMENTS = 100

#: How far each pad's touch site reaches beyond the pad's sides and bottom (m).
TOUCH_SITE_MARGIN_M = 0.002

#: Camera ``track``: offset from the robot's centre of mass (m), side view from -y, above.
CAMERA_OFFSET_M = (0.0, -0.8, 0.25)

_SEGMENT_RGBA = (0.85, 0.55, 0.15, 1.0)
_PAD_RGBA = (0.15, 0.15, 0.15, 1.0)
_SITE_RGBA = (0.2, 0.8, 0.2, 0.3)
_IMU_RGBA = (0.2, 0.3, 0.9, 0.6)

#: Radius of the (invisible by default, group 4) sphere that marks an IMU site (m).
IMU_SITE_RADIUS_M = 0.005


#: Each float key of ``RobotConfig`` but the joint range: its upper bound and unit.
_BOUNDS: dict[str, tuple[float, str]] = {
    **dict.fromkeys(
        (
            "segment_length_m",
            "segment_width_m",
            "segment_height_m",
            "pad_length_m",
            "pad_width_m",
            "pad_height_m",
            "gap_m",
        ),
        (MAX_LENGTH_M, "m"),
    ),
    "segment_mass_kg": (MAX_MASS_KG, "kg"),
    "pad_mass_kg": (MAX_MASS_KG, "kg"),
    "servo_kp_nm_per_rad": (MAX_GAIN_NM_PER_RAD, "N·m/rad"),
    "servo_kv_nms_per_rad": (MAX_DAMPING_NMS_PER_RAD, "N·m·s/rad"),
    "servo_timeconst_s": (MAX_TIME_CONSTANT_S, "s"),
    "servo_force_limit_nm": (MAX_TORQUE_NM, "N·m"),
    "friction": (MAX_FRICTION, ""),
    "pad_adhesion_per_contact_n": (MAX_FORCE_N, "N"),
    "joint_armature_kgm2": (MAX_INERTIA_KGM2, "kg·m²"),
    "joint_damping_nms_per_rad": (MAX_DAMPING_NMS_PER_RAD, "N·m·s/rad"),
    "joint_frictionloss_nm": (MAX_TORQUE_NM, "N·m"),
}


@dataclass(frozen=True)
class RobotConfig:
    """Geometry, masses, servo and contact parameters of the robot.

    Attributes:
        n_segments: Number of rigid segments (modules); the robot has one joint fewer.
            2 to ``MAX_SEGMENTS`` (100; the paper's has 7).
        segment_length_m: Segment box length along the body (x).
        segment_width_m: Segment box width across the body (y).
        segment_height_m: Segment box height (z).
        segment_mass_kg: Mass of one segment box, pad excluded.
        pad_length_m: Touch pad box length (x).
        pad_width_m: Touch pad box width (y).
        pad_height_m: Touch pad box height (z); the pad hangs below its segment.
        pad_mass_kg: Mass of one pad.
        gap_m: Gap between neighbouring segment boxes; the joint sits in its middle.
        joint_range_deg: Each joint is limited to +-this angle, and so is its servo command.
        servo_kp_nm_per_rad: Servo position gain.
        servo_kv_nms_per_rad: Servo velocity (damping) gain.
        servo_timeconst_s: Time constant of the first-order filter on the servo command.
        servo_force_limit_nm: Servo torque limit (+-).
        friction: Sliding friction coefficient of every robot geom (condim 3).
        pad_adhesion_per_contact_n: Passive adhesion of the touch pads, MuJoCo's geom
            ``adhesion``: the pull each *contact point* of a pad can hold before it breaks
            (the friction budget becomes μ(f_N + adhesion)). A pad face on flat ground
            makes about four contact points, so a pad's pull-off force is about four times
            this (measured in ``docs/physics.md``). 0 (the default) is the friction-only
            robot; the segment boxes never stick. A deviation from the paper's ODE world,
            after its robot's passive suction cups (BICCA).
        joint_armature_kgm2: Reflected rotor inertia of each servo, MuJoCo's joint
            ``armature``. Default 3e-3 kg·m²: a hobby RC servo's rotor (~1e-7 kg·m²)
            behind a 100-300:1 gear train reflects 1e-3 to 1e-2 kg·m² (docs/physics.md);
            a deviation from the paper's ODE world, which had none (0: the world before
            the servo inertia, ``examples/world_v1.toml``).
        joint_damping_nms_per_rad: Passive viscous damping of each joint (0: none).
        joint_frictionloss_nm: Dry friction of each joint's gear train (0: none).
        imu: An accelerometer and a gyro on every segment (MuJoCo's own sensors on the
            sites ``imu_site_i``; see the module docstring). Off by default: the model
            then has no such site or sensor and is the model without this key. Their
            noise, bias and filter are the configuration's ``[imu]`` section
            (``proleg.control.imu``), added in numpy: MuJoCo's sensor ``noise``
            attribute adds nothing in simulation.

    Every length is at most ``MAX_LENGTH_M`` (100 m), every mass ``MAX_MASS_KG`` (1000 kg),
    torque ``MAX_TORQUE_NM`` and force ``MAX_FORCE_N`` (1e5), the friction ``MAX_FRICTION``
    (10), and so on (``_BOUNDS``; the limits are in ``proleg.control._checks``).
    """

    n_segments: int = 7
    segment_length_m: float = 0.072
    segment_width_m: float = 0.052
    segment_height_m: float = 0.052
    segment_mass_kg: float = 0.150
    pad_length_m: float = 0.010
    pad_width_m: float = 0.052
    pad_height_m: float = 0.010
    pad_mass_kg: float = 0.010
    gap_m: float = 0.002
    joint_range_deg: float = 90.0
    servo_kp_nm_per_rad: float = 10.0
    servo_kv_nms_per_rad: float = 0.1
    servo_timeconst_s: float = 0.05
    servo_force_limit_nm: float = 1.5
    friction: float = 0.6
    pad_adhesion_per_contact_n: float = 0.0
    joint_armature_kgm2: float = 0.003
    joint_damping_nms_per_rad: float = 0.0
    joint_frictionloss_nm: float = 0.0
    imu: bool = False

    def __post_init__(self) -> None:
        if isinstance(self.n_segments, bool) or not isinstance(self.n_segments, int):
            raise ValueError(f"robot.n_segments must be an int, got {self.n_segments!r}")
        if not 2 <= self.n_segments <= MAX_SEGMENTS:
            raise ValueError(
                f"robot.n_segments must be in 2..{MAX_SEGMENTS}, got {self.n_segments}"
            )
        positive = (
            "segment_length_m",
            "segment_width_m",
            "segment_height_m",
            "segment_mass_kg",
            "pad_length_m",
            "pad_width_m",
            "pad_height_m",
            "pad_mass_kg",
            "servo_kp_nm_per_rad",
            "servo_force_limit_nm",
            "friction",
        )
        for name in positive:
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0:
                raise ValueError(f"robot.{name} must be > 0, got {value}")
        non_negative = (
            "gap_m",
            "servo_kv_nms_per_rad",
            "servo_timeconst_s",
            "pad_adhesion_per_contact_n",
            "joint_armature_kgm2",
            "joint_damping_nms_per_rad",
            "joint_frictionloss_nm",
        )
        for name in non_negative:
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"robot.{name} must be >= 0, got {value}")
        for name, (high, unit) in _BOUNDS.items():  # the physical upper bounds
            bounded(f"robot.{name}", getattr(self, name), 0, high, unit, name in positive)
        if not 0 < self.joint_range_deg <= 180:
            raise ValueError(
                f"robot.joint_range_deg must be in (0, 180], got {self.joint_range_deg}"
            )
        if not isinstance(self.imu, bool):
            raise ValueError(f"robot.imu must be true or false, got {self.imu!r}")
        if self.pad_length_m > self.segment_length_m:
            raise ValueError(
                f"robot.pad_length_m must be <= segment_length_m ({self.segment_length_m}), "
                f"got {self.pad_length_m}"
            )

    @property
    def n_joints(self) -> int:
        """Number of actuated joints (``n_segments - 1``)."""
        return self.n_segments - 1

    @property
    def n_pads(self) -> int:
        """Number of touch pads, one per segment."""
        return self.n_segments

    @property
    def total_mass_kg(self) -> float:
        """Mass of the whole robot: segments plus pads."""
        return self.n_segments * (self.segment_mass_kg + self.pad_mass_kg)

    @property
    def body_length_m(self) -> float:
        """Length of the straight robot, head front face to tail back face."""
        return self.n_segments * self.segment_length_m + self.n_joints * self.gap_m

    @property
    def pitch_m(self) -> float:
        """Distance between the centres of neighbouring segments."""
        return self.segment_length_m + self.gap_m

    @property
    def joint_range_rad(self) -> float:
        """Joint and servo command limit in radians."""
        return math.radians(self.joint_range_deg)

    def segment_x_m(self, head_x_m: float) -> np.ndarray:
        """Return the x of each segment centre when the robot lies straight.

        Args:
            head_x_m: x of the head segment's centre.

        Returns:
            Array of shape ``(n_segments,)``, head first (decreasing x).
        """
        return head_x_m - self.pitch_m * np.arange(self.n_segments)


def _camera_quat(offset_m: tuple[float, float, float]) -> np.ndarray:
    """Return the orientation of a camera at ``offset_m`` that looks at the origin.

    The camera's image x axis is world +x, so the robot's head is on the right.
    """
    look = -np.asarray(offset_m, dtype=float)
    look /= np.linalg.norm(look)
    x_axis = np.array([1.0, 0.0, 0.0])
    z_axis = -look  # MuJoCo cameras look along their -z.
    x_axis = x_axis - z_axis * (x_axis @ z_axis)
    x_axis /= np.linalg.norm(x_axis)
    y_axis = np.cross(z_axis, x_axis)
    mat = np.column_stack([x_axis, y_axis, z_axis])
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, mat.flatten())
    return quat


def add_robot(spec: mujoco.MjSpec, config: RobotConfig, head_x_m: float, ground_z_m: float) -> None:
    """Add the robot, its touch sensors and its servos to ``spec``.

    The robot starts lying straight along x with the bottom of every pad at ``ground_z_m``
    (resting on a ground of that height) and the centre of the head segment at ``head_x_m``;
    its centre line is y = 0.

    Args:
        spec: Model under construction; its ``compiler.degree`` setting is respected for the
            joint range. Actuator control ranges are always in radians.
        config: Robot parameters.
        head_x_m: x of the head segment's centre.
        ground_z_m: Height of the bottom face of the pads.
    """
    range_rad = config.joint_range_rad
    joint_range = math.degrees(range_rad) if spec.compiler.degree else range_rad
    centre_z = ground_z_m + config.pad_height_m + config.segment_height_m / 2
    parent = spec.worldbody
    for i in range(1, config.n_segments + 1):
        pos = [head_x_m, 0.0, centre_z] if i == 1 else [-config.pitch_m, 0.0, 0.0]
        body = parent.add_body(name=f"segment_{i}", pos=pos)
        if i == 1:
            _add_head_joint_and_camera(body, config)
        else:
            joint = body.add_joint(
                name=f"joint_{i - 1}",
                type=mujoco.mjtJoint.mjJNT_HINGE,
                pos=[config.segment_length_m / 2 + config.gap_m / 2, 0.0, 0.0],
                axis=[0.0, 1.0, 0.0],
                limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                range=[-joint_range, joint_range],
            )
            _add_servo_inertia(joint, config)
        _add_segment_geoms(body, i, config)
        if config.imu:
            _add_imu_site(body, i)
        parent = body
    _add_touch_sensors(spec, config)
    if config.imu:
        _add_imu_sensors(spec, config)
    _add_servos(spec, config)


def _add_head_joint_and_camera(body: mujoco.MjsBody, config: RobotConfig) -> None:
    """The free joint of the head, and the camera that tracks the robot's centre of mass."""
    body.add_freejoint(name="root")
    com_offset = -config.pitch_m * (config.n_segments - 1) / 2
    cam_pos = np.asarray(CAMERA_OFFSET_M) + [com_offset, 0.0, 0.0]
    body.add_camera(
        name="track",
        mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM,
        pos=cam_pos,
        quat=_camera_quat(CAMERA_OFFSET_M),
    )


def _add_servo_inertia(joint: mujoco.MjsJoint, config: RobotConfig) -> None:
    """The servo's reflected rotor inertia, damping and gear friction on its joint."""
    if config.joint_armature_kgm2 > 0:
        joint.armature = config.joint_armature_kgm2
    if config.joint_damping_nms_per_rad > 0:
        joint.damping = [config.joint_damping_nms_per_rad, 0.0, 0.0]  # linear term only
    if config.joint_frictionloss_nm > 0:
        joint.frictionloss = config.joint_frictionloss_nm


def _add_segment_geoms(body: mujoco.MjsBody, i: int, config: RobotConfig) -> None:
    """Segment i's box, its pad below, and the touch site around the pad."""
    seg_size = [
        config.segment_length_m / 2,
        config.segment_width_m / 2,
        config.segment_height_m / 2,
    ]
    pad_size = [config.pad_length_m / 2, config.pad_width_m / 2, config.pad_height_m / 2]
    margin = TOUCH_SITE_MARGIN_M
    # The site covers the pad's sides and bottom with a margin; its top is flush with the pad's.
    site_size = [pad_size[0] + margin, pad_size[1] + margin, pad_size[2] + margin / 2]
    pad_z = -(config.segment_height_m + config.pad_height_m) / 2
    friction = [config.friction, 0.005, 0.0001]
    body.add_geom(
        name=f"segment_geom_{i}",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=seg_size,
        mass=config.segment_mass_kg,
        friction=friction,
        condim=3,
        rgba=_SEGMENT_RGBA,
    )
    pad = body.add_geom(
        name=f"pad_{i}",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=pad_size,
        pos=[0.0, 0.0, pad_z],
        mass=config.pad_mass_kg,
        friction=friction,
        condim=3,
        rgba=_PAD_RGBA,
    )
    if config.pad_adhesion_per_contact_n > 0:  # only then: the friction-only model is unchanged
        pad.adhesion = config.pad_adhesion_per_contact_n
    body.add_site(
        name=f"pad_site_{i}",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=site_size,
        pos=[0.0, 0.0, pad_z - margin / 2],
        rgba=_SITE_RGBA,
        group=4,
    )


def _add_touch_sensors(spec: mujoco.MjSpec, config: RobotConfig) -> None:
    """One touch sensor per pad site, head first."""
    for i in range(1, config.n_pads + 1):
        spec.add_sensor(
            name=f"touch_{i}",
            type=mujoco.mjtSensor.mjSENS_TOUCH,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=f"pad_site_{i}",
        )


def _add_imu_site(body: mujoco.MjsBody, i: int) -> None:
    """Segment i's inertial sensor site, at its centre, with the segment's axes."""
    body.add_site(
        name=f"imu_site_{i}",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[IMU_SITE_RADIUS_M, 0.0, 0.0],
        pos=[0.0, 0.0, 0.0],
        rgba=_IMU_RGBA,
        group=4,
    )


def _add_imu_sensors(spec: mujoco.MjSpec, config: RobotConfig) -> None:
    """An accelerometer and a gyro on each segment's IMU site, head first."""
    for kind, prefix in (
        (mujoco.mjtSensor.mjSENS_ACCELEROMETER, "accel_"),
        (mujoco.mjtSensor.mjSENS_GYRO, "gyro_"),
    ):
        for i in range(1, config.n_segments + 1):
            spec.add_sensor(
                name=f"{prefix}{i}",
                type=kind,
                objtype=mujoco.mjtObj.mjOBJ_SITE,
                objname=f"imu_site_{i}",
            )


def _add_servos(spec: mujoco.MjSpec, config: RobotConfig) -> None:
    """One position servo per joint: kp, kv, time constant, control and force limits."""
    range_rad = config.joint_range_rad
    for i in range(1, config.n_joints + 1):
        servo = spec.add_actuator(
            name=f"servo_{i}",
            target=f"joint_{i}",
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
        )
        servo.set_to_position(
            kp=config.servo_kp_nm_per_rad,
            kv=config.servo_kv_nms_per_rad,
            timeconst=config.servo_timeconst_s if config.servo_timeconst_s > 0 else -1,
        )
        servo.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        servo.ctrlrange = [-range_rad, range_rad]
        servo.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        servo.forcerange = [-config.servo_force_limit_nm, config.servo_force_limit_nm]
