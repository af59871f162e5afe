"""The network's "gait_phase" input: where the gait is in its period (``policy.inputs``).

x_m = sin(2π (t mod T)/T + m θ), m = 1..I: eq. 1's phase of joint m for the J joints and
one more, from the controller's clock. A lever for the literal hills (a policy that knows
where it is in the gait can shape the offsets through the period); it leaves every other
policy as it was (the golden runs).
"""

import re

import numpy as np
import pytest

from helpers import ADAPTIVE, metrics_without_wall_time
from proleg.config import ConfigError, load_config
from proleg.control import Controller, GaussianPolicy, NeuralFeedback, PolicyConfig
from proleg.formats.policy_file import PolicyFile, PolicyFileError, load_policy, save_policy
from proleg.robot.drive_loop import DriveLog, deterministic_controller, drive
from proleg.shell.cli import main
from proleg.world.episode import EpisodeRunner, make_feedback
from proleg.world.simulated_robot import SimulatedRobot

PHASE = ["--set", 'policy.inputs=["module_state", "gait_phase"]']


def _controller(weights: np.ndarray, batch_size: int = 1, **controller: object) -> Controller:
    overrides = [f"controller.{k}={v}" for k, v in controller.items()]
    config = load_config(
        "climb", overrides=['policy.inputs=["module_state", "gait_phase"]', *overrides]
    )
    policy = GaussianPolicy(weights, config.policy, deterministic=True)
    return Controller(config.controller, 6, 7, NeuralFeedback(policy), batch_size)


@pytest.mark.parametrize(("period", "lag_deg"), [(20, 120.0), (7, -45.0)])
def test_the_input_is_the_gait_clock_and_eq_1s_phase_for_the_sine(period, lag_deg):
    controller = _controller(
        np.zeros((2, 14, 6)), 2, period_steps=period, phase_difference_deg=lag_deg
    )
    amplitude = np.deg2rad(20.0)
    for t in range(3 * period + 2):
        target = controller.step(np.ones((2, 7)))
        phase = controller.last.network_input[:, 7:]
        m = np.arange(1, 8)
        expected = np.sin(2 * np.pi * (t % period) / period + m * np.deg2rad(lag_deg))
        np.testing.assert_allclose(phase, np.broadcast_to(expected, (2, 7)), atol=1e-12)
        # with λ = 0 the targets are eq. 1's sines: the input's first J, times A, bit for bit
        assert np.array_equal(target, amplitude * phase[:, :6])


def test_the_network_reads_the_phase_beside_the_module_states():
    rng = np.random.default_rng(3)
    weights = np.zeros((1, 14, 6))
    weights[0, 7:] = rng.normal(0.0, 0.5, (7, 6))  # the phase rows only
    controller = _controller(weights)
    seen = set()
    for _ in range(20):
        controller.step(np.ones((1, 7)))
        x = controller.last.network_input
        assert x.shape == (1, 14) and np.array_equal(x[:, :7], controller.last.module_state)
        np.testing.assert_allclose(
            controller.last.sensory_input, np.tanh(x[:, 7:] @ weights[0, 7:]), atol=1e-12
        )
        seen.add(tuple(np.round(controller.last.sensory_input[0], 9)))
    assert len(seen) == 20  # λ moves with the gait although S stays 1


def test_a_gait_phase_policy_needs_its_phase():
    config = PolicyConfig(inputs=["module_state", "gait_phase"])
    feedback = NeuralFeedback(GaussianPolicy(np.zeros((1, 14, 6)), config, deterministic=True))
    assert feedback.clock_inputs == ("gait_phase",) and feedback.sensor_inputs == ()
    with pytest.raises(ValueError, match="lists 'gait_phase' but no phase was given"):
        feedback.respond(np.ones((1, 7)), np.ones((1, 7)))


def test_the_name_is_checked_like_the_others():
    assert load_config("climb", overrides=PHASE[1:]).policy.n_network_inputs(7) == 14
    with pytest.raises(ConfigError, match=re.escape("'gait_phase', 'pitch', got 'gait'")):
        load_config("climb", overrides=['policy.inputs=["module_state", "gait"]'])
    with pytest.raises(ConfigError, match="policy.inputs"):
        load_config("climb", overrides=["policy.inputs=gait_phase"])  # a list, not a string


def test_run_drives_a_gait_phase_policy_and_the_export_refuses_it(tmp_path, capsys):
    policy = tmp_path / "phase.json"
    weights = np.zeros((14, 6))
    weights[7:] = 0.3
    save_policy(policy, PolicyFile(weights, PolicyConfig(inputs=["module_state", "gait_phase"])))
    assert main(["run", "--controller", str(policy), "--steps", "5", "--json"]) == 0
    capsys.readouterr()
    assert main(["export", str(policy), "--target", "c", "-o", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "'gait_phase') is not covered" in err[0]


def test_the_drive_loop_runs_it_as_the_episode_does(tmp_path):
    """On a robot (here the simulated one) the controller keeps the clock: I pads, not 2I."""
    config = load_config(None, None, ["reward.flat_steps=20"])
    policy = tmp_path / "phase.json"
    rng = np.random.default_rng(5)
    names = PolicyConfig(inputs=["module_state", "gait_phase"])
    save_policy(policy, PolicyFile(rng.normal(0.0, 1.0, (14, 6)), names))
    assert load_policy(policy).n_modules == 7 and load_policy(policy).n_inputs == 14
    steps = 40
    robot = SimulatedRobot(config)
    log = DriveLog(tmp_path / "log.csv", 7, 6)
    outcome = drive(robot, deterministic_controller(load_policy(policy)), 0.05, steps, log)
    log.close()
    assert outcome.steps == steps and outcome.safe_posture == "acknowledged"
    runner = EpisodeRunner(config)
    feedback, trained_with = make_feedback(str(policy), 6, 1)
    _, recording = runner.run(runner.controller(feedback, trained_with), steps=steps, record=True)
    np.testing.assert_array_equal(robot.targets_rad[:steps], recording.target_rad[0])
    assert np.ptp(recording.offset_rad) > 0.01


def test_a_policy_file_whose_inputs_are_not_i_per_name_is_refused(tmp_path):
    path = tmp_path / "odd.json"
    save_policy(path, PolicyFile(np.zeros((13, 6)), PolicyConfig(inputs=["contact", "gait_phase"])))
    with pytest.raises(PolicyFileError, match="13 inputs are not I per name of policy.inputs"):
        load_policy(path)


SHORT = ["--set", "episode.steps=50", "--set", "reward.flat_steps=40", *PHASE]


def test_training_on_the_phase_resumes_bit_for_bit(tmp_path):
    full, cut = tmp_path / "full", tmp_path / "cut"
    args = ["train", *ADAPTIVE, "--quiet", "--seed", "1", "--set", "training.checkpoint_every=2"]
    assert main([*args, *SHORT, "--episodes", "4", "--out", str(full)]) == 0
    rows = metrics_without_wall_time(full)
    assert len(rows) == 4 and len({r["reward"] for r in rows}) == 4
    assert main([*args, *SHORT, "--episodes", "2", "--out", str(cut)]) == 0
    assert main(["train", "--quiet", "--resume", str(cut), "--episodes", "4"]) == 0
    assert metrics_without_wall_time(cut) == rows
    assert (cut / "policy.json").read_text() == (full / "policy.json").read_text()
    assert '"gait_phase"' in (full / "policy.json").read_text()
