"""Tests written to kill the mutants of ``proleg.world.task`` that mutation testing left alive.

Eq. 10's accounting step by step and at the end, the episode's and the reward's bounds,
the Task of a configuration, and ``StepKernel``'s IMU path, on a stand-in simulation (no
MuJoCo needed; docs/testing.md, "Mutation testing").
"""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from proleg.control import Controller, ControllerConfig, OpenLoop
from proleg.control.imu import ImuConfig, ImuFilter, imu_generators
from proleg.world.task import (
    IMU_OBSERVATION,
    MAX_STEPS,
    OBSERVATION,
    EpisodeConfig,
    RewardConfig,
    StepKernel,
    StepTerms,
    Task,
    off_track,
)
from proleg.world.terrain import TerrainConfig, obstacle_end_x_m

G = 9.81


class _Sim:
    """What Task and StepKernel read of a Simulation, set by hand (with IMUs)."""

    def __init__(self, batch: int, modules: int = 7) -> None:
        self.batch_size = batch
        self.tail_x_view = np.zeros(batch)
        self.com_view = np.zeros((batch, 3))
        self.modules = modules
        self.imu_reads = 0

    def reset(self, shift):
        self.com_view[:, 0] = 0.0 if shift is None else shift

    def pad_forces_n(self):
        return np.full((self.batch_size, self.modules), 2.0)

    def imu(self):
        self.imu_reads += 1
        accel = np.zeros((self.batch_size, self.modules, 3))
        accel[..., 0] = G * math.sin(0.1)  # still, pitched 0.1 rad nose up
        accel[..., 2] = G * math.cos(0.1)
        return accel, np.zeros((self.batch_size, self.modules, 3))

    def step(self, target, active):
        self.com_view[:, 0] += 0.01 * active  # 1 cm a step while on the track


def test_the_episode_bounds_name_the_key():
    assert EpisodeConfig(steps=1).steps == 1 and EpisodeConfig(steps=MAX_STEPS).steps == MAX_STEPS
    for steps, rule in ((0, ">= 1"), (MAX_STEPS + 1, f"<= {MAX_STEPS}")):
        with pytest.raises(ValueError, match=rf"^episode\.steps must be {rule}, got {steps}$"):
            EpisodeConfig(steps=steps)
    for name in ("head_x_m", "success_x_m"):
        assert getattr(EpisodeConfig(**{name: -200.0}), name) == -200.0
        assert getattr(EpisodeConfig(**{name: 200.0}), name) == 200.0
        for bad in (math.nan, math.inf):
            with pytest.raises(ValueError, match=rf"^episode\.{name} must be finite"):
                EpisodeConfig(**{name: bad})
        with pytest.raises(
            ValueError, match=rf"^episode\.{name} must be in \[-200, 200\] m, got 200.5$"
        ):
            EpisodeConfig(**{name: 200.5})


def test_the_reward_bounds_name_the_key():
    assert RewardConfig(eta=0.0).eta == 0.0 and RewardConfig(eta=1.0).eta == 1.0
    for eta in (-0.01, 1.01, math.nan):
        with pytest.raises(ValueError, match=r"^reward\.eta must be in \[0, 1\]"):
            RewardConfig(eta=eta)
    assert RewardConfig(flat_steps=20).flat_steps == 20
    assert RewardConfig(flat_steps=MAX_STEPS).flat_steps == MAX_STEPS
    with pytest.raises(ValueError, match=r"^reward\.flat_steps must be >= 20, got 19$"):
        RewardConfig(flat_steps=19)
    with pytest.raises(ValueError, match=rf"^reward\.flat_steps must be <= {MAX_STEPS}"):
        RewardConfig(flat_steps=MAX_STEPS + 1)


def test_the_step_terms_add_up_to_eq10_of_the_results():
    """Σ_t speed_t + touch_t = η v/v0 + (1 - η) mean S, world by world, as ``results`` says."""
    eta, v0, n, dt, modules = 0.7, 0.04, 8, 0.05, 5
    task = Task(TerrainConfig(), eta, v0, 100.0, n, modules, dt, batch_size=2)
    assert task.success_x_m == 100.0 and task.episode_steps == n and task.n_modules == modules
    sim = _Sim(2, modules)
    sim.com_view[:] = [[0.3, 0.0, 0.1], [0.5, 0.0, 0.1]]
    task.reset(sim.com_view)
    rng = np.random.default_rng(5)
    total = np.zeros(2)
    states = []
    for _ in range(n):
        sim.com_view[:, 0] += rng.uniform(0.0, 0.01, 2)
        state = rng.integers(0, 2, size=(2, modules)).astype(float)
        states.append(state)
        terms = task.after_step(sim, state, terms=True)
        assert isinstance(terms, StepTerms)
        np.testing.assert_array_equal(terms.reward, terms.speed + terms.touch)
        total += terms.reward
    results = task.results(sim.com_view)
    distance = sim.com_view[:, 0] - [0.3, 0.5]
    touch = np.mean(states, axis=(0, 2))
    for b, result in enumerate(results):
        speed = distance[b] / (n * dt)
        assert result.distance_m == pytest.approx(distance[b], rel=1e-15)
        assert result.speed_m_per_s == pytest.approx(speed, rel=1e-14)
        assert result.speed_ratio == pytest.approx(speed / v0, rel=1e-14)
        assert result.touch_ratio == pytest.approx(touch[b], rel=1e-14)
        assert result.reward == pytest.approx(eta * speed / v0 + (1 - eta) * touch[b])
        assert total[b] == pytest.approx(result.reward, rel=1e-12)
        assert result.eta == eta and not result.crossed and result.steps_to_fall is None


def test_a_world_off_the_track_stops_counting_its_touch():
    task = Task(TerrainConfig(), 0.8, 0.1, 100.0, 4, 7, 0.05, batch_size=2)
    sim = _Sim(2)
    task.reset(sim.com_view)
    task.after_step(sim, np.ones((2, 7)))
    sim.com_view[1, 1] = 10.0  # beside the track
    task.after_step(sim, np.ones((2, 7)))
    task.after_step(sim, np.ones((2, 7)))
    assert task.state_sum.tolist() == [21.0, 14.0] and task.fell_at.tolist() == [-1, 2]
    touch = [r.touch_ratio for r in task.results(sim.com_view)]
    assert touch == [pytest.approx(1.0), pytest.approx(14 / 21)]


def test_the_task_of_a_configuration_reads_its_sections():
    config = SimpleNamespace(
        terrain=TerrainConfig(),
        reward=RewardConfig(eta=0.6),
        episode=EpisodeConfig(steps=300, success_x_m=-1.0),
        robot=SimpleNamespace(n_segments=5),
        physics=SimpleNamespace(control_step_s=0.02),
    )
    task = Task.for_config(config, 0.2, batch_size=3)
    assert (task.eta, task.flat_speed_m_per_s, task.episode_steps) == (0.6, 0.2, 300)
    assert (task.n_modules, task.control_step_s, task.batch_size) == (5, 0.02, 3)
    assert task.success_x_m == obstacle_end_x_m(config.terrain)
    assert task.terrain is config.terrain and task.active.shape == (3,)
    assert Task.for_config(config, 0.2, steps=40).episode_steps == 40
    shorter = Task.for_config(config, 0.2, steps=40)
    sim = _Sim(1, 5)
    shorter.reset(sim.com_view)
    sim.com_view[0, 0] = 0.2 * 40 * 0.02  # v0 over the 40 steps: speed ratio 1
    terms = shorter.after_step(sim, np.zeros((1, 5)), terms=True)
    assert terms.speed[0] == pytest.approx(0.6)  # η Δx / (n dt v0)


def test_the_observation_appends_the_pitch_and_names_its_parts():
    controller = Controller(ControllerConfig(), 6, 7, OpenLoop(6), 2)
    task = Task(TerrainConfig(), 0.8, 0.1, 1.0, 10, 7, 0.05, batch_size=2)
    contact, state, pitch = np.zeros((2, 7)), np.ones((2, 7)), np.full((2, 7), 0.25)
    plain = task.observation(controller, contact, state)
    with_pitch = task.observation(controller, contact, state, pitch)
    assert plain.shape == (2, 7 + 7 + 6 + 2) and with_pitch.shape == (2, 3 * 7 + 6 + 2)
    np.testing.assert_array_equal(with_pitch[:, :-7], plain)
    np.testing.assert_array_equal(with_pitch[:, -7:], pitch)
    np.testing.assert_array_equal(plain[:, -2:], [[0.0, 1.0]] * 2)  # t = 0: (sin, cos) = (0, 1)
    assert [name for name, _ in OBSERVATION] == ["module_state", "contact", "offset", "phase"]
    assert [name for name, _ in IMU_OBSERVATION] == ["pitch"]


def test_the_kernel_reads_the_imu_once_a_step_and_the_agent_path_senses_it():
    batch = 2
    imu = ImuFilter(ImuConfig(0.0, 0.0, 0.0, 0.0), 7, 0.05, imu_generators([0, 1]))
    controller = Controller(ControllerConfig(), 6, 7, OpenLoop(6), batch, imu=imu)
    sim = _Sim(batch)
    task = Task(TerrainConfig(), 0.8, 0.1, 100.0, 10, 7, 0.05, batch)
    kernel = StepKernel(sim, controller, task)
    kernel.reset(np.array([0.5, 1.0]))
    np.testing.assert_array_equal(task.start_x_m, [0.5, 1.0])
    assert kernel.step() is None and sim.imu_reads == 1
    np.testing.assert_allclose(controller.last.imu.pitch_rad, 0.1, rtol=1e-12)
    terms = kernel.step(terms=True)
    assert sim.imu_reads == 2 and terms.fell_now.tolist() == [False, False]
    contact, state = kernel.sense()
    assert contact.shape == state.shape == (batch, 7)
    pitch = kernel.sense_imu()
    np.testing.assert_allclose(pitch, 0.1 / math.radians(45.0), rtol=1e-12)
    terms = kernel.act(np.zeros((batch, 6)), state)
    assert terms.touch == pytest.approx((1 - 0.8) * state.mean(axis=1) / 10)
    assert terms.speed == pytest.approx(0.8 * 0.01 / (10 * 0.05 * 0.1))  # 1 cm in this step
    assert [r.distance_m for r in kernel.results()] == [pytest.approx(0.03)] * 2
    # without IMU: no pitch, and the IMU is never read
    plain = StepKernel(_Sim(1), Controller(ControllerConfig(), 6, 7, OpenLoop(6), 1), _task1())
    plain.reset()
    plain.step()
    assert plain.sense_imu() is None and plain.simulation.imu_reads == 0


def _task1() -> Task:
    return Task(TerrainConfig(), 0.8, 0.1, 100.0, 10, 7, 0.05, 1)


def _on_track_after_one_step(terrain: TerrainConfig, y_m: float, z_m: float = 0.1) -> bool:
    task = Task(terrain, 0.8, 0.1, 100.0, 10, 7, 0.05, batch_size=1)
    sim = _Sim(1)
    task.reset(sim.com_view)
    sim.com_view[0, 1:] = [y_m, z_m]
    task.after_step(sim, np.ones((1, 7)))
    return bool(task.active[0])


def test_the_track_s_edges_are_off_track_s_on_every_terrain():
    """after_step's per-world test agrees with ``off_track`` at its boundaries."""
    sine, flat = TerrainConfig(), TerrainConfig(kind="flat")
    half = sine.width_m / 2
    assert _on_track_after_one_step(sine, half)  # on the edge: still on (strict >)
    assert _on_track_after_one_step(sine, -0.9 * half)  # past a third of the width
    assert not _on_track_after_one_step(sine, half + 1e-9)
    assert _on_track_after_one_step(flat, 10 * half)  # a flat plane has no sides
    assert not _on_track_after_one_step(flat, 0.0, z_m=-0.2 - 1e-9)
    assert _on_track_after_one_step(sine, 0.0, z_m=-0.2)  # at the fall depth: still on
    for y, z in ((half, 0.1), (half + 1e-9, 0.1), (0.0, -0.2), (0.0, -0.2 - 1e-9)):
        for terrain in (sine, flat):
            expected = not off_track(terrain, np.array([[0.0, y, z]]))[0]
            assert _on_track_after_one_step(terrain, y, z) == expected


def test_the_task_s_records_keep_their_types():
    task = Task(TerrainConfig(), 0.8, 0.1, 100.0, 10, 7, 0.05, batch_size=2)
    task.reset(np.zeros((2, 3), dtype=np.int64))  # whole-metre positions are fine
    assert task.start_x_m.dtype == np.float64 and task.active.dtype == bool
    assert task.crossed_at.dtype == task.fell_at.dtype == np.int64
    terms = task.after_step(_Sim(2), np.ones((2, 7)), terms=True)
    assert terms.crossed_now.dtype == terms.fell_now.dtype == bool


def test_a_world_that_fell_adds_no_touch_and_the_others_still_cross():
    task = Task(TerrainConfig(), 0.8, 0.1, 1.0, 10, 7, 0.05, batch_size=3)
    sim = _Sim(3)
    task.reset(sim.com_view)
    sim.com_view[0, 1] = 5.0  # world 0 leaves the track in step 1
    task.after_step(sim, np.ones((3, 7)), terms=True)
    sim.tail_x_view[:] = [2.0, 2.0, 0.0]  # step 2: worlds 0 (off) and 1 past the line
    with np.errstate(all="raise"):
        terms = task.after_step(sim, np.ones((3, 7)), terms=True)
    assert terms.touch.tolist() == [0.0, pytest.approx(0.2 / 10), pytest.approx(0.2 / 10)]
    assert terms.crossed_now.tolist() == [False, True, False]
    assert task.crossed_at.tolist() == [-1, 2, -1] and task.fell_at.tolist() == [1, -1, -1]


def _stand_in_controller(amplitude_rad, offset_rad):
    return SimpleNamespace(
        generator=SimpleNamespace(amplitude_rad=np.asarray(amplitude_rad, dtype=float)),
        adapter=SimpleNamespace(offset_rad=np.asarray(offset_rad, dtype=float)),
        t=0,
        config=SimpleNamespace(period_steps=20),
        batch_size=1,
    )


def test_the_observed_offset_is_omega_over_a_of_the_controller_it_is_given():
    task = Task(TerrainConfig(), 0.8, 0.1, 1.0, 10, 2, 0.05, batch_size=1)
    zeros = np.zeros((1, 2))
    first = _stand_in_controller([0.5, 0.0], [[0.25, 0.3]])  # joint 2 never moves: reads 0
    np.testing.assert_array_equal(task.observation(first, zeros, zeros)[0, 4:6], [0.5, 0.0])
    second = _stand_in_controller([0.25, 1.0], [[0.25, 0.3]])  # another generator, another A
    np.testing.assert_array_equal(task.observation(second, zeros, zeros)[0, 4:6], [1.0, 0.3])


def test_the_kernel_s_agent_step_sends_the_controller_s_target():
    class _Recording(_Sim):
        def step(self, target, active):
            self.sent = target
            super().step(target, active)

    controller = Controller(ControllerConfig(), 6, 7, OpenLoop(6), 1)
    kernel = StepKernel(_Recording(1), controller, _task1())
    kernel.reset()
    _, state = kernel.sense()
    kernel.act(np.full((1, 6), 0.5), state)
    twin = Controller(ControllerConfig(), 6, 7, OpenLoop(6), 1)
    twin.reset()
    _, target = twin.act(np.full((1, 6), 0.5))  # the same λ from the same start
    np.testing.assert_array_equal(kernel.simulation.sent, target)
