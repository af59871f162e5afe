"""Passive pad adhesion and servo inertia (issue 11, part 1): keys, physics, refusals."""

import math

import mujoco
import pytest

from proleg.config import load_config
from proleg.shell.cli import main
from proleg.world.episode import flat_speed
from proleg.world.model import RobotIndex, build_model, to_xml


def _slide_on_incline_m(delta: float, degrees: float = 46.0, seconds: float = 1.5) -> float:
    """How far the robot slides down a 46° incline (gravity tilted over flat ground)."""
    config = load_config("flat", overrides=[f"robot.pad_adhesion_per_contact_n={delta}"])
    model = build_model(config.robot, config.terrain, config.physics, config.episode.head_x_m)
    a = math.radians(degrees)
    model.opt.gravity[:] = [-9.81 * math.sin(a), 0.0, -9.81 * math.cos(a)]
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    root = RobotIndex.from_model(model).root_body_id
    x0 = float(data.subtree_com[root][0])
    for _ in range(int(seconds / model.opt.timestep)):
        mujoco.mj_step(model, data)
    return x0 - float(data.subtree_com[root][0])


def test_on_a_46_degree_incline_adhesion_holds_and_friction_alone_slides():
    assert _slide_on_incline_m(0.0) > 1.0  # μ = 0.6 < tan 46° = 1.04: it slides away
    assert _slide_on_incline_m(1.0) < 0.005  # the pads hold it


def test_adhesion_sits_on_the_pads_only_and_zero_leaves_the_model_unchanged():
    config = load_config("climb", overrides=["robot.pad_adhesion_per_contact_n=1.0"])
    model = build_model(config.robot, config.terrain, config.physics, config.episode.head_x_m)
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, i) for i in range(model.ngeom)]
    sticky = {name for name, value in zip(names, model.geom_adhesion, strict=True) if value}
    assert sticky == {f"pad_{i}" for i in range(1, 8)}
    zero = load_config(
        "climb", overrides=["robot.pad_adhesion_per_contact_n=0", "robot.joint_armature_kgm2=0"]
    )
    xml = to_xml(zero.robot, zero.terrain, zero.physics, 0.75)
    assert "adhesion" not in xml and "armature" not in xml  # the MJCF from before issue 11
    default = load_config("climb")
    assert 'armature="0.003"' in to_xml(default.robot, default.terrain, default.physics, 0.75)


def test_the_flat_gait_with_adhesion_is_within_10_percent():
    plain = load_config("flat")
    sticky = load_config("flat", overrides=["robot.pad_adhesion_per_contact_n=1.0"])
    v0 = flat_speed(plain.robot, plain.physics, plain.controller, 400)
    v1 = flat_speed(sticky.robot, sticky.physics, sticky.controller, 400)
    assert abs(v1 / v0 - 1.0) < 0.10


def test_servo_inertia_keys_reach_the_joints():
    config = load_config(
        "climb",
        overrides=[
            "robot.joint_armature_kgm2=0.001",
            "robot.joint_damping_nms_per_rad=0.02",
            "robot.joint_frictionloss_nm=0.01",
        ],
    )
    model = build_model(config.robot, config.terrain, config.physics, config.episode.head_x_m)
    hinges = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    assert len(hinges) == 6
    for j in hinges:
        dof = model.jnt_dofadr[j]
        assert model.dof_armature[dof] == 0.001
        assert model.dof_damping[dof] == 0.02
        assert model.dof_frictionloss[dof] == 0.01


@pytest.mark.parametrize(
    "key",
    [
        "robot.pad_adhesion_per_contact_n",
        "robot.joint_armature_kgm2",
        "robot.joint_damping_nms_per_rad",
        "robot.joint_frictionloss_nm",
    ],
)
@pytest.mark.parametrize("value", ["-0.1", "nan", "inf"])
def test_negative_or_non_finite_values_are_refused_in_one_line(key, value, capsys):
    assert main(["config", "--show", "--set", f"{key}={value}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{key} must be >= 0" in err[0]
