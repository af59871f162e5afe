import subprocess
import sys
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from proleg.config import ConfigError, load_config
from proleg.control import TouchReflex
from proleg.envs import flat_speed_cache
from proleg.envs.caterpillar_climb import ENV_ID, CaterpillarClimbEnv, make_env, register_envs
from proleg.world import task
from proleg.world.episode import EpisodeRunner, make_feedback

SHORT = ["episode.steps=100"]


@pytest.fixture(scope="module")
def env() -> CaterpillarClimbEnv:
    env = CaterpillarClimbEnv(overrides=SHORT, render_mode="rgb_array", width=64, height=48)
    yield env
    env.close()


def _runner_result(controller: str):
    config = load_config("climb", None, SHORT)
    runner = EpisodeRunner(config)
    feedback, _ = make_feedback(controller, config.robot.n_joints, 1)
    results, _ = runner.run(runner.controller(feedback))
    return results[0]


def test_check_env_passes_without_warnings():
    env = make_env(overrides=SHORT, render_mode="rgb_array", width=64, height=48)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    env.close()
    assert [str(w.message) for w in caught] == []


def test_gymnasium_make_by_id():
    register_envs()  # importing the module registered it already; this must be a no-op
    register_envs()
    env = gymnasium.make(ENV_ID)
    assert env.unwrapped.episode_steps == 4000
    obs, _ = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape
    env.close()
    other = gymnasium.make(f"proleg.envs.caterpillar_climb:{ENV_ID}", overrides=SHORT)
    assert other.unwrapped.episode_steps == 100
    other.close()


def test_import_proleg_envs_registers_the_id_and_the_env_truncates_at_its_own_length():
    code = (
        "import gymnasium, proleg.envs; spec = gymnasium.spec('proleg/CaterpillarClimb-v0'); "
        "print(spec.max_episode_steps)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "None"  # no time limit of the registry's: the env's n rules
    code = (
        "import gymnasium; env = gymnasium.make('proleg.envs:proleg/CaterpillarClimb-v0', "
        "episode_steps=3); print(env.unwrapped.episode_steps)"
    )  # gymnasium imports proleg.envs, which registers the id
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "3"
    env = gymnasium.make(f"proleg.envs:{ENV_ID}", overrides=SHORT)
    assert env.unwrapped.episode_steps == 100
    env.close()
    env = gymnasium.make(ENV_ID, episode_steps=7)
    env.reset()
    assert [env.step(np.zeros(6))[3] for _ in range(7)] == [False] * 6 + [True]
    env.close()
    assert CaterpillarClimbEnv().episode_steps == task.DEFAULT_EPISODE_STEPS


def test_make_env_truncates_at_the_configured_episode_length():
    env = make_env(overrides=["episode.steps=30"])
    env.reset()
    truncated = [env.step(np.zeros(env.action_space.shape))[3] for _ in range(30)]
    assert truncated == [False] * 29 + [True]
    env.close()


def test_reward_sum_is_eq10_of_the_episode_runner(env):
    expected = _runner_result("open-loop")
    env.reset(seed=0)
    total = 0.0
    ends = []
    for _ in range(env.episode_steps):
        _, reward, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
        assert reward == pytest.approx(info["reward_speed"] + info["reward_touch"], abs=1e-15)
        ends.append((terminated, truncated))
        total += reward
    assert ends == [(False, False)] * (env.episode_steps - 1) + [(False, True)]
    assert total == pytest.approx(expected.reward, abs=1e-12)
    assert info["distance_m"] == pytest.approx(expected.distance_m, abs=1e-12)
    assert info["crossed"] == expected.crossed


def test_observed_contacts_drive_the_reflex_as_in_the_runner(env):
    expected = _runner_result("reflex")
    reflex = TouchReflex(env.action_space.shape[0])
    parts = env.observation_slices
    obs, _ = env.reset()
    total = 0.0
    for _ in range(env.episode_steps):
        contact, state = obs[None, parts["contact"]], obs[None, parts["module_state"]]
        _, _, lam = reflex.respond(contact, state)
        obs, reward, *_ = env.step(lam[0])
        total += reward
    assert total == pytest.approx(expected.reward, abs=1e-12)


def test_seeded_reset_gives_identical_trajectories(env):
    actions = np.random.default_rng(7).uniform(-1, 1, (40, env.action_space.shape[0]))
    runs = []
    for _ in range(2):
        obs, _ = env.reset(seed=3)
        trajectory = [obs]
        for action in actions:
            obs, reward, *_ = env.step(action)
            trajectory.append(np.append(obs, reward))
        runs.append(np.concatenate(trajectory))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_observations_are_finite_and_in_the_space(env):
    env.action_space.seed(1)
    obs, _ = env.reset()
    parts = env.observation_slices
    np.testing.assert_array_equal(obs[parts["module_state"]], 1.0)  # S_0: "periodic touch"
    np.testing.assert_allclose(obs[parts["phase"]], [0.0, 1.0])
    for _ in range(60):
        assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs)
        obs, *_ = env.step(env.action_space.sample())
    assert np.all(np.isin(obs[: 2 * len(obs[parts["contact"]])], [0.0, 1.0]))


def test_rgb_array_frame(env):
    env.reset()
    for _ in range(5):
        env.step(np.zeros(env.action_space.shape))
    frame = env.render()
    assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8
    assert frame.std() > 0


def test_crossing_and_leaving_the_track_are_reported_as_in_the_runner(monkeypatch):
    start = CaterpillarClimbEnv(overrides=SHORT)
    _, info = start.reset()
    line = info["tail_x_m"] + 0.02  # a line the open-loop gait passes within 100 steps
    start.close()
    overrides = [*SHORT, f"episode.success_x_m={line}"]
    config = load_config("climb", None, overrides)
    runner = EpisodeRunner(config)
    expected = runner.run(runner.controller(make_feedback("open-loop", 6, 1)[0]))[0][0]
    assert expected.crossed and 1 < expected.steps_to_cross < 100
    env = CaterpillarClimbEnv(overrides=overrides)
    env.reset()
    seen = []
    for _ in range(100):
        *_, info = env.step(np.zeros(env.action_space.shape))
        seen.append(info["crossed"])
    assert seen.index(True) + 1 == expected.steps_to_cross == info["steps_to_cross"]
    assert all(seen[expected.steps_to_cross - 1 :])
    assert not any(env.step(np.zeros(env.action_space.shape))[2] for _ in range(5))
    # "fallen" as soon as the centre of mass is below z = 0.05 m: at once, and for good
    monkeypatch.setattr(task, "FALL_DEPTH_M", -0.05)
    env.reset()
    ends = [env.step(np.zeros(env.action_space.shape))[2] for _ in range(5)]
    assert ends == [True] * 5
    env.close()


def test_typed_keywords_and_a_config_object():
    register_envs()
    env = gymnasium.make(ENV_ID, episode_steps=50, terrain_height_m=0.1, friction=0.7, eta=0.5)
    config = env.unwrapped.config
    assert (config.episode.steps, config.terrain.height_m) == (50, 0.1)
    assert (config.robot.friction, config.reward.eta) == (0.7, 0.5)
    assert env.action_space.dtype == np.float32
    env.close()
    flat = CaterpillarClimbEnv(config=load_config("flat"), episode_steps=30)
    assert flat.config.terrain.kind == "flat" and flat.episode_steps == 30
    given = CaterpillarClimbEnv(episode_steps=30, flat_speed_m_per_s=0.5)
    assert given.flat_speed_m_per_s == 0.5
    with pytest.raises(ConfigError, match="reward.eta must be in"):
        CaterpillarClimbEnv(eta=2.0)
    assert make_env(episode_steps=20).spec.max_episode_steps == 20


def test_v0_is_cached_on_disk_for_new_processes(monkeypatch, tmp_path):
    monkeypatch.setenv("PROLEG_CACHE_DIR", str(tmp_path))
    config = load_config("climb")
    args = (config.robot, config.physics, config.controller, 100)
    measured = flat_speed_cache.cached_flat_speed(*args)
    assert len(list((tmp_path / "flat_speed").iterdir())) == 1

    def measure(*_):
        raise AssertionError("measured again instead of read from the cache")

    monkeypatch.setattr(flat_speed_cache, "flat_speed", measure)
    assert flat_speed_cache.cached_flat_speed(*args) == measured  # bit for bit
    with pytest.raises(AssertionError, match="measured again"):  # another configuration
        flat_speed_cache.cached_flat_speed(config.robot, config.physics, config.controller, 99)


def test_a_start_shift_option_starts_the_episode_where_the_runner_would():
    config = load_config("climb", None, SHORT)
    runner = EpisodeRunner(config)
    feedback, _ = make_feedback("reflex", config.robot.n_joints, 1)
    expected = runner.run(runner.controller(feedback), start_shift_m=np.array([0.07]))[0][0]
    env = CaterpillarClimbEnv(overrides=SHORT)
    nominal_x = float(env.simulation.com_view[0, 0])
    observation, _ = env.reset(options={"start_shift_m": 0.07})
    assert float(env.simulation.com_view[0, 0]) == pytest.approx(nominal_x + 0.07, abs=1e-12)
    reflex = TouchReflex(config.robot.n_joints)
    total = 0.0
    for _ in range(env.episode_steps):
        contact = observation[None, env.observation_slices["contact"]]
        state = observation[None, env.observation_slices["module_state"]]
        _, _, lam = reflex.respond(contact, state)
        action = lam[0]
        observation, reward, _, _, info = env.step(action)
        total += reward
    assert total == pytest.approx(expected.reward, abs=1e-12)
    assert info["distance_m"] == pytest.approx(expected.distance_m, abs=1e-12)
    env.reset()  # no option: the nominal start again
    assert float(env.simulation.com_view[0, 0]) == pytest.approx(nominal_x, abs=1e-12)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"shift": 0.1}, r"only 'start_shift_m' is known, got \['shift'\]"),
        ({"start_shift_m": float("nan")}, "must be a finite number, got nan"),
        ({"start_shift_m": "0.1"}, "must be a finite number, got '0.1'"),
    ],
)
def test_bad_reset_options_are_refused_naming_them(env, options, message):
    with pytest.raises(ValueError, match=message):
        env.reset(options=options)
