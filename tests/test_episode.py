"""Episodes in the MuJoCo world: the measured facts of the world issue, determinism, eq. 10."""

import json
import subprocess
import sys

import numpy as np
import pytest

from helpers import PAPER_POLICY
from proleg.config import load_config
from proleg.control import GaussianPolicy, NeuralFeedback
from proleg.world.episode import (
    EpisodeRunner,
    evaluate_weights,
    flat_speed,
    lane_slices,
    make_feedback,
    off_track,
)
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


def _weights(config, batch):
    rng = np.random.default_rng(5)
    n_inputs = config.policy.n_network_inputs(config.robot.n_segments)
    return rng.normal(0.0, 0.8, (batch, n_inputs, config.robot.n_joints))


def test_lanes_give_the_bits_of_one_batch():
    config = load_config("climb")
    weights = _weights(config, 5)
    shift = np.linspace(-0.05, 0.05, 5)
    whole = EpisodeRunner(config, 5, 1)
    policy = GaussianPolicy(weights, config.policy, deterministic=True)
    one_batch, _ = whole.run(
        whole.controller(NeuralFeedback(policy)), steps=300, start_shift_m=shift
    )
    for threads in (2, 3):
        runner = EpisodeRunner(config, 5, threads)
        assert [rows for rows, _ in runner.lanes] == lane_slices(5, threads)

        def build(lane, rows):
            lane_policy = GaussianPolicy(weights[rows], config.policy, deterministic=True)
            return lane.controller(NeuralFeedback(lane_policy))

        lanes = runner.run_lanes(build, steps=300, start_shift_m=shift)
        assert [r.as_dict() for r in lanes] == [r.as_dict() for r in one_batch]
    assert [
        r.as_dict()
        for r in evaluate_weights(config, weights, config.policy, config.controller, 300)
    ] == [r.as_dict() for r in whole.run(whole.controller(NeuralFeedback(policy)), steps=300)[0]]


def test_lane_slices_cut_the_batch_evenly_in_order():
    assert lane_slices(5, 2) == [slice(0, 3), slice(3, 5)]
    assert lane_slices(8, 3) == [slice(0, 3), slice(3, 6), slice(6, 8)]
    assert lane_slices(2, 4) == [slice(0, 1), slice(1, 2)]
    with pytest.raises(ValueError):
        lane_slices(0, 2)


def test_a_diverged_lane_stops_the_others_and_is_raised():
    config = load_config("climb")
    runner = EpisodeRunner(config, 4, 2, seeds=[10, 11, 12, 13])
    (_, first), (_, second) = runner.lanes
    real_step = second.simulation.step

    def diverge_at_5(target, active=None):
        if second.simulation.step_count == 5:
            raise SimulationDiverged("world 0 (seed 12) diverged")
        real_step(target, active)

    second.simulation.step = diverge_at_5
    weights = _weights(config, 4)

    def build(lane, rows):
        return lane.controller(
            NeuralFeedback(GaussianPolicy(weights[rows], config.policy, deterministic=True))
        )

    with pytest.raises(SimulationDiverged, match="seed 12"):
        runner.run_lanes(build, steps=1000)
    assert first.simulation.step_count < 1000  # the other lane stopped early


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
