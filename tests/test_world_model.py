import math

import mujoco
import numpy as np
import pytest

from proleg.world.model import RobotIndex, build_model, build_spec, to_xml
from proleg.world.physics import PhysicsConfig
from proleg.world.robot import RobotConfig
from proleg.world.terrain import (
    TerrainConfig,
    height_m,
    obstacle_end_x_m,
    profile_points_m,
    total_length_m,
)

OBJ = mujoco.mjtObj


def _model(kind: str = "flat", head_x_m: float = 0.75, **terrain) -> mujoco.MjModel:
    return build_model(
        RobotConfig(), TerrainConfig(kind=kind, **terrain), PhysicsConfig(), head_x_m
    )


def _chain_slopes_deg(config: TerrainConfig) -> np.ndarray:
    x, z = profile_points_m(config)
    return np.degrees(np.arctan(np.diff(z) / np.diff(x)))


def _open_loop(model, n_steps, amplitude_deg=20.0, period=20, theta_deg=120.0):
    data = mujoco.MjData(model)
    index = RobotIndex.from_model(model)
    substeps = PhysicsConfig().substeps
    mujoco.mj_forward(model, data)
    com0 = index.com_m(data)
    i = np.arange(1, index.n_joints + 1)
    for t in range(n_steps):
        phase = 2 * np.pi * t / period + i * np.radians(theta_deg)
        data.ctrl[index.actuator_ids] = np.radians(amplitude_deg) * np.sin(phase)
        mujoco.mj_step(model, data, substeps)
    return data, index, com0


# --- names and structure -------------------------------------------------------------------


def test_names_exist_and_are_stable():
    model = _model()
    for i in range(1, 8):
        for obj, name in [
            (OBJ.mjOBJ_BODY, f"segment_{i}"),
            (OBJ.mjOBJ_GEOM, f"segment_geom_{i}"),
            (OBJ.mjOBJ_GEOM, f"pad_{i}"),
            (OBJ.mjOBJ_SITE, f"pad_site_{i}"),
            (OBJ.mjOBJ_SENSOR, f"touch_{i}"),
        ]:
            assert mujoco.mj_name2id(model, obj, name) >= 0, name
    for i in range(1, 7):
        assert mujoco.mj_name2id(model, OBJ.mjOBJ_JOINT, f"joint_{i}") >= 0
        assert mujoco.mj_name2id(model, OBJ.mjOBJ_ACTUATOR, f"servo_{i}") >= 0
    assert mujoco.mj_name2id(model, OBJ.mjOBJ_BODY, "segment_8") < 0
    assert mujoco.mj_name2id(model, OBJ.mjOBJ_JOINT, "joint_7") < 0
    root = mujoco.mj_name2id(model, OBJ.mjOBJ_JOINT, "root")
    assert model.jnt_type[root] == mujoco.mjtJoint.mjJNT_FREE
    assert model.jnt_bodyid[root] == mujoco.mj_name2id(model, OBJ.mjOBJ_BODY, "segment_1")
    assert mujoco.mj_name2id(model, OBJ.mjOBJ_CAMERA, "track") >= 0
    assert (model.nu, model.nsensor, model.njnt) == (6, 7, 7)


def test_chain_runs_from_head_at_plus_x_backwards_and_rests_on_ground():
    model = _model(head_x_m=0.75)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    index = RobotIndex.from_model(model)
    x = index.segment_x_m(data)
    assert x[0] == pytest.approx(0.75)
    np.testing.assert_allclose(np.diff(x), -0.074)
    pad_bottom = data.geom_xpos[index.pad_geom_ids, 2] - model.geom_size[index.pad_geom_ids, 2]
    np.testing.assert_allclose(pad_bottom, 0.0, atol=1e-12)
    # each joint sits in the middle of the gap between its two segments
    joint_x = data.xanchor[index.joint_ids, 0]
    np.testing.assert_allclose(joint_x, (x[:-1] + x[1:]) / 2)


def test_robot_index_addresses_match_names():
    model = _model()
    index = RobotIndex.from_model(model)
    assert index.touch_adr.shape == (7,)
    assert index.joint_qpos_adr.shape == (6,)
    for i in range(6):
        joint = mujoco.mj_name2id(model, OBJ.mjOBJ_JOINT, f"joint_{i + 1}")
        assert index.joint_qpos_adr[i] == model.jnt_qposadr[joint]
        assert model.actuator_trnid[index.actuator_ids[i], 0] == joint
    for i in range(7):
        sensor = mujoco.mj_name2id(model, OBJ.mjOBJ_SENSOR, f"touch_{i + 1}")
        assert index.touch_adr[i] == model.sensor_adr[sensor]


@pytest.mark.parametrize("joint", [1, 3, 6])
def test_positive_joint_angle_raises_tail_end_of_next_segment(joint):
    model = _model()
    data = mujoco.MjData(model)
    index = RobotIndex.from_model(model)
    child = index.segment_body_ids[joint]  # segment_{joint + 1}
    tail_end_local = np.array([-RobotConfig().segment_length_m / 2, 0.0, 0.0])

    def tail_end_z(angle):
        data.qpos[:] = model.qpos0
        data.qpos[index.joint_qpos_adr[joint - 1]] = angle
        mujoco.mj_kinematics(model, data)
        return (data.xpos[child] + data.xmat[child].reshape(3, 3) @ tail_end_local)[2]

    z0 = tail_end_z(0.0)
    head0 = data.xpos[index.root_body_id].copy()
    assert tail_end_z(0.3) > z0 + 0.01
    np.testing.assert_array_equal(data.xpos[index.root_body_id], head0)  # segment_1 stays
    assert tail_end_z(-0.3) < z0 - 0.01


def test_masses_add_up():
    model = _model()
    index = RobotIndex.from_model(model)
    np.testing.assert_allclose(model.body_mass[index.segment_body_ids], 0.16)
    assert model.body_subtreemass[index.root_body_id] == pytest.approx(7 * 0.16)
    assert RobotConfig().total_mass_kg == pytest.approx(1.12)
    assert RobotConfig().body_length_m == pytest.approx(7 * 0.072 + 6 * 0.002)


def test_servo_is_filtered_position_actuator_with_limits():
    model = _model()
    assert np.all(model.actuator_dyntype == mujoco.mjtDyn.mjDYN_FILTEREXACT)
    np.testing.assert_allclose(model.actuator_dynprm[:, 0], 0.05)
    np.testing.assert_allclose(model.actuator_gainprm[:, 0], 10.0)
    np.testing.assert_allclose(model.actuator_biasprm[:, :3], [[0.0, -10.0, -0.1]] * 6)
    np.testing.assert_allclose(model.actuator_forcerange, [[-1.5, 1.5]] * 6)
    np.testing.assert_allclose(model.actuator_ctrlrange, [[-np.pi / 2, np.pi / 2]] * 6)
    hinges = RobotIndex.from_model(model).joint_ids
    np.testing.assert_allclose(model.jnt_range[hinges], [[-np.pi / 2, np.pi / 2]] * 6)
    np.testing.assert_allclose(model.geom_friction[:, 0], 0.6)


# --- config validation ---------------------------------------------------------------------


@pytest.mark.parametrize(
    ("cls", "field", "value"),
    [
        (RobotConfig, "n_segments", 1),
        (RobotConfig, "n_segments", 2.5),
        (RobotConfig, "segment_mass_kg", 0.0),
        (RobotConfig, "friction", -0.1),
        (RobotConfig, "joint_range_deg", 200.0),
        (RobotConfig, "gap_m", -0.001),
        (RobotConfig, "servo_kp_nm_per_rad", float("nan")),
        (TerrainConfig, "kind", "hills"),
        (TerrainConfig, "periods", 0),
        (TerrainConfig, "wavelength_m", 0.0),
        (TerrainConfig, "height_m", -1.0),
        (TerrainConfig, "random_max_slope_deg", 95.0),
        (TerrainConfig, "piece_length_m", -0.05),
        (PhysicsConfig, "timestep_s", 0.0),
        (PhysicsConfig, "control_step_s", 0.051),
        (PhysicsConfig, "integrator", "verlet"),
        (PhysicsConfig, "solver", "lbfgs"),
        (PhysicsConfig, "contact_timeconst_s", 0.001),
    ],
)
def test_bad_config_raises_naming_field(cls, field, value):
    prefix = {RobotConfig: "robot", TerrainConfig: "terrain", PhysicsConfig: "physics"}[cls]
    with pytest.raises(ValueError, match=rf"{prefix}\.{field}"):
        cls(**{field: value})


def test_physics_substeps():
    assert PhysicsConfig().substeps == 25
    assert PhysicsConfig(timestep_s=0.001, control_step_s=0.02).substeps == 20


# --- terrain -------------------------------------------------------------------------------


def test_sine_profile():
    config = TerrainConfig()
    assert obstacle_end_x_m(config) == pytest.approx(4.0)
    assert total_length_m(config) == pytest.approx(5.5)
    x = np.linspace(-0.5, 5.5, 60001)
    z = height_m(config, x)
    assert z.max() == pytest.approx(0.25, abs=1e-9)
    assert z.min() == 0.0
    np.testing.assert_allclose(
        height_m(config, np.array([-0.5, 0.0, 1.0, 4.0, 5.5])), 0.0, atol=1e-12
    )
    assert height_m(config, np.array([1.75]))[0] == pytest.approx(0.25)
    max_slope = np.degrees(np.arctan(np.pi * 0.25 / 1.5))
    assert np.abs(_chain_slopes_deg(config)).max() == pytest.approx(max_slope, abs=0.1)


@pytest.mark.parametrize("kind", ["sine", "slope", "steps", "random"])
def test_box_tops_lie_on_profile(kind):
    config = TerrainConfig(kind=kind)
    model = _model(kind)
    x, z = profile_points_m(config)
    n_boxes = len(x) - 1
    assert mujoco.mj_name2id(model, OBJ.mjOBJ_GEOM, f"ground_{n_boxes - 1}") >= 0
    assert mujoco.mj_name2id(model, OBJ.mjOBJ_GEOM, f"ground_{n_boxes}") < 0
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    for k in range(n_boxes):
        g = mujoco.mj_name2id(model, OBJ.mjOBJ_GEOM, f"ground_{k}")
        rot = data.geom_xmat[g].reshape(3, 3)
        top_centre = data.geom_xpos[g] + rot[:, 2] * model.geom_size[g, 2]
        assert top_centre[0] == pytest.approx((x[k] + x[k + 1]) / 2, abs=1e-9)
        assert top_centre[2] == pytest.approx((z[k] + z[k + 1]) / 2, abs=1e-9)
        assert model.geom_size[g, 0] * 2 > math.hypot(x[k + 1] - x[k], z[k + 1] - z[k])
    # the profile's vertices are on the exact height profile
    np.testing.assert_allclose(z, height_m(config, x), atol=1e-12)


def test_slope_and_steps_heights():
    slope = TerrainConfig(kind="slope", slope_deg=20.0, ramp_length_m=2.0)
    assert obstacle_end_x_m(slope) == pytest.approx(3.0)
    top = 2.0 * math.tan(math.radians(20.0))
    np.testing.assert_allclose(
        height_m(slope, np.array([0.5, 2.0, 3.0, 4.0])), [0.0, top / 2, top, top]
    )
    assert _chain_slopes_deg(slope).max() == pytest.approx(20.0)
    steps = TerrainConfig(kind="steps", step_height_m=0.02, step_length_m=0.3, n_steps=5)
    assert obstacle_end_x_m(steps) == pytest.approx(2.5)
    np.testing.assert_allclose(
        height_m(steps, np.array([0.9, 1.15, 1.45, 2.45, 3.5])), [0.0, 0.02, 0.04, 0.1, 0.1]
    )


def test_random_terrain_is_deterministic_and_within_slope_bound():
    x = np.linspace(-0.5, 5.5, 2001)
    a = height_m(TerrainConfig(kind="random", random_seed=3), x)
    b = height_m(TerrainConfig(kind="random", random_seed=3), x)
    c = height_m(TerrainConfig(kind="random", random_seed=4), x)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    for seed in range(5):
        for bound in (10.0, 20.0):
            config = TerrainConfig(kind="random", random_seed=seed, random_max_slope_deg=bound)
            slopes = np.abs(_chain_slopes_deg(config))
            assert slopes.max() <= bound + 1e-6
            assert slopes.max() >= 0.8 * bound
            ends = height_m(config, np.array([0.0, 1.0, 4.0, 5.0]))
            np.testing.assert_allclose(ends, 0.0, atol=1e-12)


# --- whole model ---------------------------------------------------------------------------


def test_xml_export_compiles_back():
    args = (RobotConfig(), TerrainConfig(), PhysicsConfig(), 0.75)
    original = build_model(*args)
    loaded = mujoco.MjModel.from_xml_string(to_xml(*args))
    for attr in ("nbody", "ngeom", "njnt", "nu", "nsensor", "nq", "na"):
        assert getattr(loaded, attr) == getattr(original, attr), attr
    np.testing.assert_allclose(loaded.body_mass, original.body_mass)
    # MuJoCo writes 6 significant digits
    np.testing.assert_allclose(loaded.geom_pos, original.geom_pos, rtol=1e-5, atol=1e-6)
    assert loaded.opt.timestep == original.opt.timestep
    assert build_spec(*args).compile().ngeom == original.ngeom


def test_resting_pad_forces_carry_the_weight():
    model = _model()
    data = mujoco.MjData(model)
    index = RobotIndex.from_model(model)
    mujoco.mj_step(model, data, 250)
    forces = index.pad_forces_n(data)
    assert forces.sum() == pytest.approx(1.12 * 9.81, rel=1e-3)
    assert np.all(forces > 1.0)
    assert index.com_m(data)[2] == pytest.approx((0.15 * 0.036 + 0.01 * 0.005) / 0.16, abs=5e-4)


def test_open_loop_gait_on_flat_moves_forward_without_warnings():
    model = _model("flat")
    data, index, com0 = _open_loop(model, 200)
    dx = index.com_m(data)[0] - com0[0]
    assert dx > 0.02
    assert abs(index.com_m(data)[1] - com0[1]) < 0.005
    assert all(w.number == 0 for w in data.warning)
    forces = index.pad_forces_n(data)
    assert forces.shape == (7,) and np.all(np.isfinite(forces)) and np.all(forces >= 0)
