"""Episodes in the MuJoCo world: the measured facts of the world issue, determinism, eq. 10."""

import json
import subprocess
import sys

import numpy as np
import pytest

from helpers import PAPER_POLICY
from proleg.config import load_config
from proleg.control import GaussianPolicy, NeuralFeedback
from proleg.world.episode import EpisodeRunner, flat_speed, make_feedback, off_track
from proleg.world.simulation import Simulation, SimulationDiverged


def _run(config, controller, steps=None, batch=1, record=False, threads=None):
    runner = EpisodeRunner(config, batch, threads)
    feedback, _ = make_feedback(controller, config.robot.n_joints, batch)
    return runner.run(runner.controller(feedback), steps=steps, record=record)


def test_open_loop_walks_head_first_on_flat():
    config = load_config("flat")
    steps = 400
    (result,), rec = _run(config, "open-loop", steps=steps, record=True)
    per_period_mm = 1000 * result.distance_m / (steps / config.controller.period_steps)
    assert 30 <= per_period_mm <= 45
    head_x = rec.segment_pos_m[0, :, 0, 0]
    assert head_x[-1] > head_x[0] + 0.3  # the head leads the +x motion
    assert result.touch_ratio == 1.0  # every pad touches periodically on flat ground


def test_open_loop_gets_stuck_and_reflex_crosses_climb():
    config = load_config("climb")
    (stuck,), _ = _run(config, "open-loop")
    (reflex,), _ = _run(config, "reflex")
    assert not stuck.crossed and stuck.steps_to_cross is None
    assert stuck.distance_m < 1.0
    assert reflex.crossed and reflex.steps_to_cross <= config.episode.steps
    assert reflex.reward > stuck.reward


def test_reward_terms_add_up_exactly():
    config = load_config("climb", overrides=["episode.steps=200"])
    (result,), _ = _run(config, "reflex")
    eta = config.reward.eta
    assert result.reward == eta * result.speed_ratio + (1 - eta) * result.touch_ratio
    assert result.reward == result.speed_term + result.touch_term
    v0 = flat_speed(config.robot, config.physics, config.controller, config.reward.flat_steps)
    assert result.speed_ratio == result.speed_m_per_s / v0
    assert result.speed_m_per_s == result.distance_m / (200 * config.physics.control_step_s)
    assert set(result.as_dict()) == {
        "reward",
        "speed_ratio",
        "touch_ratio",
        "distance_m",
        "speed_m_per_s",
        "crossed",
        "steps_to_cross",
    }


def _stochastic(config, seeds, threads):
    runner = EpisodeRunner(config, len(seeds), threads)
    weights = np.stack([np.random.default_rng(s).normal(0, 0.5, (7, 6)) for s in seeds])
    rngs = [np.random.default_rng(100 + s) for s in seeds]
    policy = GaussianPolicy(weights, PAPER_POLICY, rngs)  # output noise: draws every step
    _, rec = runner.run(runner.controller(NeuralFeedback(policy)), steps=150, record=True)
    return rec


def test_same_seed_bit_identical_twice_and_inside_a_batch():
    config = load_config("climb")
    alone = _stochastic(config, [2], threads=1)
    again = _stochastic(config, [2], threads=1)
    batch = _stochastic(config, [0, 1, 2, 3], threads=2)
    for name in ("com_m", "joint_angle_rad", "force_n", "sensory_input", "offset_rad"):
        np.testing.assert_array_equal(getattr(alone, name), getattr(again, name))
        np.testing.assert_array_equal(getattr(alone, name)[0], getattr(batch, name)[2])


def test_bit_identical_across_processes():
    command = [
        sys.executable,
        "-m",
        "proleg",
        "run",
        "--controller",
        "reflex",
        "--steps",
        "150",
        "--json",
    ]
    outputs = [
        subprocess.run(command, capture_output=True, text=True, check=True).stdout for _ in range(2)
    ]
    assert outputs[0] == outputs[1]
    config = load_config("climb")
    (here,), _ = _run(config, "reflex", steps=150)
    assert json.loads(outputs[0]) == here.as_dict()


def test_divergence_is_an_error_naming_warning_step_and_seed(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes MUJOCO_LOG.TXT where it runs
    config = load_config("climb")
    sim = Simulation(config.robot, config.terrain, config.physics, 0.75, 2, seeds=[7, 8])
    sim.step(np.zeros((2, 6)))
    sim.batch.bind("qvel")[1, 0] = 1e11  # far beyond MuJoCo's limit: it would auto-reset
    with pytest.raises(SimulationDiverged, match=r"mjWARN_BADQVEL.*world 1 \(seed 8\).*step 1"):
        sim.step(np.zeros((2, 6)))


def test_recording_holds_every_quantity():
    config = load_config("climb", overrides=["episode.steps=50"])
    _, rec = _run(config, "reflex", record=True)
    assert rec.com_m.shape == (1, 50, 3)
    assert rec.force_n.shape == rec.module_state.shape == (1, 50, 7)
    assert rec.sensory_input.shape == rec.target_rad.shape == (1, 50, 6)
    assert rec.time_s[-1] == pytest.approx(2.5)
    assert np.all(np.isfinite(rec.body_pitch_rad))


def test_a_robot_that_leaves_the_track_is_frozen_and_counted_out():
    config = load_config("climb", overrides=["episode.steps=30"])
    runner = EpisodeRunner(config, 2, 1)
    sim = runner.simulation
    feedback, _ = make_feedback("open-loop", 6, 2)
    masks, com = [], []

    def push_world_1_off(step, active):
        if step.step == 0:  # carry world 1 beyond the track's side (y = 1 m > 0.4 m)
            sim.batch.bind("qpos")[1, sim.index.root_qpos_adr + 1] = 1.0
        masks.append(active.copy())
        com.append(sim.com_m())

    results, _ = runner.run(runner.controller(feedback), on_step=push_world_1_off)
    assert not results[0].fell and results[1].fell and results[1].steps_to_fall == 2
    assert masks[0].all() and masks[-1].tolist() == [True, False]
    np.testing.assert_array_equal(com[2][1], com[-1][1])  # frozen where it left
    assert results[1].touch_ratio < 3 / 30 + 1e-12  # its S count as 0 from then on
    np.testing.assert_array_equal(
        off_track(config.terrain, np.array([[1.0, 0.0, 0.1], [1.0, 0.5, 0.1], [1.0, 0.0, -0.3]])),
        [False, True, True],
    )
