"""The inertial sensor (issue 13, item 3): MuJoCo's accelerometers and gyros, the numpy
noise and pitch filter, ``policy.inputs = ["module_state", "pitch"]``."""

import math
import re

import mujoco
import numpy as np
import pytest

from helpers import ADAPTIVE, metrics_without_wall_time
from proleg.config import ConfigError, load_config
from proleg.control import GaussianPolicy, NeuralFeedback, PolicyConfig
from proleg.control.imu import (
    ImuConfig,
    ImuFilter,
    accelerometer_pitch_rad,
    imu_generators,
    pitch_rate_rad_per_s,
)
from proleg.formats.policy_file import PolicyFile, save_policy
from proleg.shell.cli import main
from proleg.world.episode import EpisodeRunner, make_feedback
from proleg.world.model import RobotIndex, build_spec, to_xml
from proleg.world.physics import PhysicsConfig
from proleg.world.robot import RobotConfig
from proleg.world.terrain import TerrainConfig

G = 9.81
PITCH = ["--set", "robot.imu=true", "--set", 'policy.inputs=["module_state", "pitch"]']


def _one_line_error(capsys, pattern: str) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert re.search(pattern, err), err
    return err


# -- the world ---------------------------------------------------------------------------------
def test_imu_off_adds_nothing_to_the_model_and_on_adds_only_its_sites_and_sensors():
    flat, physics = TerrainConfig(kind="flat"), PhysicsConfig()
    off = build_spec(RobotConfig(), flat, physics, 0.75).compile()
    assert off.nsensor == 7 and RobotIndex.from_model(off).accel_adr is None
    assert "imu" not in to_xml(RobotConfig(), flat, physics, 0.75)
    on_xml = to_xml(RobotConfig(imu=True), flat, physics, 0.75)
    kept = [line for line in on_xml.splitlines() if not re.search(r"imu_site_|accel_|gyro_", line)]
    assert "\n".join(kept) + "\n" == to_xml(RobotConfig(), flat, physics, 0.75)
    on = build_spec(RobotConfig(imu=True), flat, physics, 0.75).compile()
    index = RobotIndex.from_model(on)
    assert on.nsensor == 7 + 14 and index.accel_adr.shape == (7, 3)
    names = [mujoco.mj_id2name(on, mujoco.mjtObj.mjOBJ_SENSOR, i) for i in range(on.nsensor)]
    assert names[7:9] == ["accel_1", "accel_2"] and names[-1] == "gyro_7"


def test_imu_on_leaves_the_trajectory_bit_for_bit():
    """The sensors only read: an episode with them equals the episode without."""
    outcomes = []
    for imu in ("false", "true"):
        config = load_config("climb", None, [f"robot.imu={imu}", "episode.steps=120"])
        runner = EpisodeRunner(config, 1)
        results, recording = runner.run(
            runner.controller(make_feedback("reflex", 6, 1)[0]), record=True
        )
        outcomes.append((results[0], recording.segment_pos_m, recording.has_imu))
    assert outcomes[0][0] == outcomes[1][0]
    np.testing.assert_array_equal(outcomes[0][1], outcomes[1][1])
    assert (outcomes[0][2], outcomes[1][2]) == (False, True)


def _still_on_an_incline(slope_rad: float, seconds: float = 1.0) -> tuple[np.ndarray, ...]:
    """A straight robot at rest on a plane tilted nose up by ``slope_rad``: accel, gyro."""
    robot = RobotConfig(imu=True)
    spec = build_spec(robot, TerrainConfig(kind="flat"), PhysicsConfig(), 0.0)
    rotation = np.zeros(4)
    mujoco.mju_axisAngle2Quat(rotation, [0.0, 1.0, 0.0], -slope_rad)  # +x end up
    ground = spec.geom("ground_0")
    ground.quat = rotation
    head = spec.body("segment_1")
    moved = np.zeros(3)
    mujoco.mju_rotVecQuat(moved, np.asarray(head.pos), rotation)
    head.pos, head.quat = moved, rotation
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    mujoco.mj_step(model, data, round(seconds / model.opt.timestep))
    index = RobotIndex.from_model(model)
    return data.sensordata[index.accel_adr], data.sensordata[index.gyro_adr]


def test_a_still_robot_on_an_incline_reads_gravitys_components_and_its_pitch():
    slope = math.radians(15.0)  # below the friction angle atan(0.6) = 31°: it stays
    accel, gyro = _still_on_an_incline(slope)
    expected = G * np.array([math.sin(slope), 0.0, math.cos(slope)])  # a = g (sin, 0, cos)
    np.testing.assert_allclose(accel, np.broadcast_to(expected, (7, 3)), atol=2e-3)
    np.testing.assert_allclose(gyro, 0.0, atol=1e-3)
    np.testing.assert_allclose(accelerometer_pitch_rad(accel), slope, atol=2e-4)
    # noiseless filter: exactly the incline; with the default noise: within its bias
    quiet = ImuConfig(0.0, 0.0, 0.0, 0.0)
    for config, tolerance in ((quiet, 2e-4), (ImuConfig(), math.radians(4.0))):
        imu = ImuFilter(config, 7, 0.05, imu_generators([3]))
        imu.reset()
        for _ in range(40):
            step = imu.update(accel[None], gyro[None])
        np.testing.assert_allclose(step.pitch_rad, slope, atol=tolerance)
        np.testing.assert_allclose(step.pitch_input, slope / math.radians(45.0), atol=tolerance)


def test_the_gyro_rate_is_the_nose_up_pitch_rate():
    """Pitching the head up (rotation about -y) reads q = -ω_y > 0."""
    assert pitch_rate_rad_per_s(np.array([0.0, -0.3, 0.0])) == pytest.approx(0.3)
    config = ImuConfig(0.0, 0.0, 0.0, 0.0, filter_time_constant_s=1e9)  # gyro only
    imu = ImuFilter(config, 1, 0.05, imu_generators([0]))
    imu.reset()
    level = np.array([[[0.0, 0.0, G]]])
    imu.update(level, np.zeros((1, 1, 3)))
    turning = np.array([[[0.0, -0.4, 0.0]]])
    for _ in range(10):
        step = imu.update(level, turning)
    assert step.pitch_rad[0, 0] == pytest.approx(10 * 0.4 * 0.05, rel=1e-6)


def test_the_gate_ignores_an_accelerometer_far_from_one_g():
    imu = ImuFilter(ImuConfig(0.0, 0.0, 0.0, 0.0), 1, 0.05, imu_generators([0]))
    imu.reset()
    still = np.zeros((1, 1, 3))
    imu.update(np.array([[[0.0, 0.0, G]]]), still)  # θ_0 = 0
    jolt = imu.update(np.array([[[3 * G, 0.0, 3 * G]]]), still)  # |a| = 4.2 g: ignored
    assert jolt.pitch_rad[0, 0] == 0.0 and jolt.accel_pitch_rad[0, 0] == pytest.approx(math.pi / 4)
    tilted = np.array([[[G * math.sin(0.2), 0.0, G * math.cos(0.2)]]])
    alpha = 1.0 / (1.0 + 0.05)
    assert imu.update(tilted, still).pitch_rad[0, 0] == pytest.approx((1 - alpha) * 0.2)


# -- the noise ---------------------------------------------------------------------------------
def test_noise_is_deterministic_per_seed_and_has_the_configured_std():
    config = ImuConfig(accel_noise_std_m_per_s2=0.05, gyro_noise_std_rad_per_s=0.01)
    reading = np.zeros((1, 7, 3)), np.zeros((1, 7, 3))

    def draws(seed, episode=0, steps=400):
        imu = ImuFilter(config, 7, 0.05, imu_generators([seed], episode))
        imu.reset()
        noisy = [imu.noisy(*reading) for _ in range(steps)]
        return (
            np.stack([a for a, _ in noisy]),
            np.stack([g for _, g in noisy]),
            imu.accel_bias_m_per_s2.copy(),
        )

    accel, gyro, bias = draws(7)
    again = draws(7)
    for a, b in zip((accel, gyro, bias), again, strict=True):
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(draws(8)[0], accel) and not np.array_equal(draws(7, 1)[0], accel)
    # the white noise around each axis's constant bias: σ within 5 % (8400 draws each)
    assert np.std(accel - accel.mean(axis=0)) == pytest.approx(0.05, rel=0.05)
    assert np.std(gyro - gyro.mean(axis=0)) == pytest.approx(0.01, rel=0.05)
    np.testing.assert_allclose(accel.mean(axis=0), bias, atol=4 * 0.05 / math.sqrt(400))
    # the bias: one draw per axis and episode, σ_b over many episodes (600 x 21 draws)
    biases = np.concatenate([draws(7, e, steps=1)[2].ravel() for e in range(600)])
    assert np.std(biases) == pytest.approx(config.accel_bias_std_m_per_s2, rel=0.05)


def test_bad_imu_values_are_refused_naming_the_key():
    for key, value in (
        ("accel_noise_std_m_per_s2", -1.0),
        ("filter_time_constant_s", 0.0),
        ("accel_gate", 0.0),
        ("pitch_range_deg", 200.0),
    ):
        with pytest.raises(ValueError, match=rf"^imu\.{key} must be"):
            ImuConfig(**{key: value})
    with pytest.raises(ConfigError, match=r"robot\.imu must be true or false"):
        load_config("climb", None, ["robot.imu=1"])


# -- the network's inputs ----------------------------------------------------------------------
def test_inputs_as_a_list_and_as_the_plain_string():
    assert PolicyConfig(inputs=["module_state"]) == PolicyConfig()
    assert PolicyConfig(inputs=("contact",)).inputs == "contact"
    both = PolicyConfig(inputs=["module_state", "pitch"])
    assert both.inputs == ("module_state", "pitch") and both.sensor_inputs == ("pitch",)
    assert both.n_network_inputs(7) == 14 and PolicyConfig().n_network_inputs(7) == 7
    for bad in ([], ["pitch", "pitch"], ["module_state", "yaw"]):
        with pytest.raises(ValueError, match=r"^policy\.inputs must list distinct names"):
            PolicyConfig(inputs=bad)
    config = load_config("climb", None, PITCH[1::2])
    assert config.policy.inputs == ("module_state", "pitch")


def test_the_network_reads_s_then_the_pitch():
    weights = np.random.default_rng(0).normal(size=(1, 14, 6))
    policy = GaussianPolicy(weights, PolicyConfig(inputs=["module_state", "pitch"]), None, True)
    state, pitch = np.ones((1, 7)), np.linspace(-1, 1, 7)[None]
    x, y, lam = NeuralFeedback(policy).respond(np.zeros((1, 7)), state, pitch)
    np.testing.assert_array_equal(x, np.concatenate([state, pitch], axis=1))
    np.testing.assert_allclose(y, np.tanh(x @ weights[0]), rtol=1e-15)
    with pytest.raises(ValueError, match="no IMU pitch"):
        NeuralFeedback(policy).respond(np.zeros((1, 7)), state)


def test_a_batch_of_three_equals_three_singles():
    config = load_config("climb", None, [*PITCH[1::2], "episode.steps=80"])
    weights = np.random.default_rng(1).normal(0.0, 0.5, size=(3, 14, 6))

    def run(rows, seeds):
        runner = EpisodeRunner(config, len(seeds), seeds=seeds)
        policy = GaussianPolicy(weights[rows], config.policy, None, deterministic=True)
        return runner.run(runner.controller(NeuralFeedback(policy)), record=True)

    results, batch = run([0, 1, 2], [4, 5, 6])
    assert batch.pitch_rad.shape == (3, 80, 7)
    assert not np.array_equal(batch.accel_noisy_m_per_s2[0], batch.accel_noisy_m_per_s2[1])
    for b in range(3):
        single_results, single = run([b], [4 + b])
        assert single_results[0] == results[b]
        for name in ("pitch_rad", "accel_noisy_m_per_s2", "gyro_noisy_rad_per_s", "com_m"):
            np.testing.assert_array_equal(getattr(single, name)[0], getattr(batch, name)[b])


def test_a_sensor_input_the_robot_lacks_is_one_line_exit_2(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["train", *ADAPTIVE, "--quiet", "--episodes", "1", "--out", str(out)]
    assert main([*args, "--set", 'policy.inputs=["module_state", "pitch"]']) == 2
    _one_line_error(capsys, r"policy\.inputs lists 'pitch'.*set robot\.imu = true")
    assert main([*args, *PITCH, "--set", 'policy.inputs=["module_state", "yaw"]']) == 2
    _one_line_error(capsys, r"policy\.inputs\[1\] must be one of .*'pitch', got 'yaw'")
    # a policy file that reads the pitch, run on a robot without IMU
    policy = tmp_path / "pitch.json"
    save_policy(
        policy, PolicyFile(np.zeros((14, 6)), PolicyConfig(inputs=["module_state", "pitch"]))
    )
    assert main(["run", "--controller", str(policy), "--steps", "3"]) == 2
    _one_line_error(capsys, r"pitch\.json: policy\.inputs lists 'pitch'.*robot\.imu = true")
    assert (
        main(["run", "--controller", str(policy), "--steps", "3", "--set", "robot.imu=true"]) == 0
    )
    capsys.readouterr()
    # the export does not know the IMU yet: refused, one line naming the option
    assert main(["export", str(policy), "--target", "c", "-o", str(tmp_path / "c")]) == 2
    _one_line_error(capsys, r"policy\.inputs = \('module_state', 'pitch'\) is not covered")
    # nor does the robot link (pad forces only)
    log = tmp_path / "drive.csv"
    assert main(["drive", str(policy), "--port", "/dev/ttyUSB0", "--log", str(log)]) == 2
    _one_line_error(capsys, r"reads the inertial sensor, which the robot link does not carry")


# -- training ----------------------------------------------------------------------------------
SHORT = ["--set", "episode.steps=50", "--set", "reward.flat_steps=40", *PITCH]


def test_training_on_the_pitch_checkpoints_and_resumes_bit_for_bit(tmp_path):
    full, cut = tmp_path / "full", tmp_path / "cut"
    args = [
        "train",
        *ADAPTIVE,
        "--quiet",
        "--seed",
        "2",
        "--set",
        "training.checkpoint_every=2",
        *SHORT,
    ]
    assert main([*args, "--episodes", "4", "--out", str(full)]) == 0
    rows = metrics_without_wall_time(full)
    assert len(rows) == 4 and len({r["reward"] for r in rows}) == 4
    assert sorted(p.name for p in (full / "checkpoints").iterdir()) == [
        "episode_000002.npz",
        "episode_000004.npz",
    ]
    assert main([*args, "--episodes", "2", "--out", str(cut)]) == 0
    assert main(["train", "--quiet", "--resume", str(cut), "--episodes", "4"]) == 0
    assert metrics_without_wall_time(cut) == rows
    assert (cut / "policy.json").read_text() == (full / "policy.json").read_text()
    assert '"pitch"' in (full / "policy.json").read_text()


def test_the_gym_observation_appends_the_pitch_with_the_imu():
    from proleg.envs.caterpillar_climb import CaterpillarClimbEnv

    plain = CaterpillarClimbEnv("climb", episode_steps=20, flat_speed_m_per_s=0.03)
    env = CaterpillarClimbEnv(
        "climb", ["robot.imu=true"], episode_steps=20, flat_speed_m_per_s=0.03
    )
    observation, _ = env.reset(seed=3)
    assert observation.shape == (29,) and plain.reset()[0].shape == (22,)
    assert env.observation_slices["pitch"] == slice(22, 29)
    np.testing.assert_array_equal(observation[:22], plain.reset()[0])
    assert env.observation_space.contains(observation)
    first = [env.step(np.zeros(6))[0] for _ in range(5)]
    env.reset(seed=3)
    np.testing.assert_array_equal([env.step(np.zeros(6))[0] for _ in range(5)], first)
    env.reset(seed=4)
    assert not np.array_equal(env.step(np.zeros(6))[0], first[0])


def test_plot_draws_the_imu_figure_for_a_run_with_the_imu(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["train", *ADAPTIVE, "--quiet", "--episodes", "1", "--out", str(run), *SHORT]) == 0
    assert main(["plot", str(run), "--steps", "40", "-o", str(tmp_path / "fig")]) == 0
    written = capsys.readouterr().out.split()
    assert str(tmp_path / "fig" / "imu.png") in written
    assert (tmp_path / "fig" / "imu.png").stat().st_size > 10_000
    plain = tmp_path / "plain"
    assert (
        main(["train", *ADAPTIVE, "--quiet", "--episodes", "1", "--out", str(plain), *SHORT[:4]])
        == 0
    )
    assert main(["plot", str(plain), "--steps", "40", "-o", str(tmp_path / "f2")]) == 0
    assert not (tmp_path / "f2" / "imu.png").exists()


def test_the_example_is_the_adaptive_learner_on_s_and_the_pitch():
    from pathlib import Path

    examples = Path(__file__).resolve().parents[1] / "examples"
    imu = load_config(None, examples / "imu_pitch.toml")
    adaptive = load_config(None, examples / "adaptive_exploration.toml")
    assert imu.robot.imu and imu.policy.inputs == ("module_state", "pitch")
    assert imu.learner == adaptive.learner
    assert imu.replace(robot=adaptive.robot, policy=adaptive.policy) == adaptive
    assert imu.policy == PolicyConfig(**{**adaptive.policy.__dict__, "inputs": imu.policy.inputs})
