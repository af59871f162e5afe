"""Tests written to kill the mutants of ``proleg.learners`` that mutation testing left alive.

The registry's names and messages, the settings' bounds, the population learners' edge
cases (docs/testing.md, "Mutation testing"). No episode is run.
"""

import math

import numpy as np
import pytest

from proleg.learners.learner import LearnerConfig
from proleg.learners.names import KINDS, PRESETS, kind_choices, preset_listing, title
from proleg.learners.population import (
    AugmentedRandomSearch,
    CovarianceMatrixAdaptation,
    SymmetricPGPE,
    make_population_learner,
    shape_fitness,
)


def _rngs(*seeds):
    return [np.random.default_rng(s) for s in seeds]


# -- the registry -----------------------------------------------------------------------------
def test_the_kinds_and_presets_as_messages_and_listings_name_them():
    assert kind_choices() == "'reinforce', 'pgpe', 'ars' or 'cmaes'"
    assert kind_choices(["a", "b"]) == "'a' or 'b'"
    assert [title(kind) for kind in KINDS] == ["reinforce", "PGPE", "ARS", "CMA-ES"]
    assert title("sgd") == "sgd"
    assert [KINDS[k].population for k in KINDS] == [False, True, True, True]
    lines = preset_listing().splitlines()
    width = max(map(len, PRESETS))
    assert len(lines) == len(PRESETS)
    for line, (name, preset) in zip(lines, PRESETS.items(), strict=True):
        assert line == f"{name:<{width}}  learner.kind = {preset.kind!r:<11}  {preset.summary}"
    assert lines[1].startswith("adaptive   learner.kind = 'reinforce'  eq. 9")


# -- the settings -----------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"learning_rate": 0.0}, r"^learner\.learning_rate must be > 0"),
        ({"population": 1}, r"^learner\.population must be >= 2, got 1$"),
        ({"population": 4098}, r"^learner\.population must be <= 4096, got 4098$"),
        ({"kind": "pgpe", "population": 5}, r"^learner\.population must be even .*'pgpe'.*got 5$"),
        ({"fitness_shaping": "rank"}, r"^learner\.fitness_shaping must be 'none', 'std' or"),
        ({"top_directions": 5}, r"^learner\.top_directions must be <= 4, got 5$"),
        ({"top_directions": -1}, r"^learner\.top_directions must be >= 0, got -1$"),
        ({"baseline": "mean"}, r"^learner\.baseline must be 'zero' or 'moving_average'"),
        ({"baseline_decay": 1.0}, r"^learner\.baseline_decay must be in \[0, 1\), got 1.0$"),
        ({"baseline_decay": -0.1}, r"^learner\.baseline_decay must be in \[0, 1\)"),
        ({"eligibility": "max"}, r"^learner\.eligibility must be"),
        ({"std_learning_rate": -0.1}, r"^learner\.std_learning_rate must be >= 0"),
        ({"std_learning_rate": math.nan}, r"^learner\.std_learning_rate must be >= 0"),
    ],
)
def test_each_bad_setting_is_refused_naming_its_key(settings, message):
    with pytest.raises(ValueError, match=message):
        LearnerConfig(**settings)


def test_the_boundary_settings_are_accepted():
    for settings in (
        {"population": 2, "top_directions": 1},
        {"population": 4096},
        {"kind": "cmaes", "population": 3},
        {"kind": "cmaes", "top_directions": 99},  # ARS's option, unused by CMA-ES
        {"baseline_decay": 0.0},
        {"std_learning_rate": 0.0},
        {"top_directions": 0},
        {"top_directions": 4},
    ):
        LearnerConfig(**settings)
    defaults = LearnerConfig()
    assert (defaults.kind, defaults.learning_rate, defaults.population) == ("ars", 0.05, 8)
    assert (defaults.baseline, defaults.baseline_decay, defaults.eligibility) == (
        "moving_average",
        0.9,
        "sum",
    )
    assert (defaults.std_learning_rate, defaults.std_min, defaults.top_directions) == (0, 0.05, 2)
    assert defaults.fitness_shaping == "std"


# -- the population learners ------------------------------------------------------------------
def test_fitness_shaping_of_rows_ties_and_a_single_candidate():
    reward = np.array([[1.0, 1.0, 0.0], [5.0, 5.0, 5.0]])
    ranks = shape_fitness(reward, "centered_rank")  # ties by order
    np.testing.assert_array_equal(ranks, [[0, 0.5, -0.5], [-0.5, 0, 0.5]])
    std = shape_fitness(reward, "std")
    np.testing.assert_allclose(std[0], reward[0] / reward[0].std())
    np.testing.assert_array_equal(std[1], reward[1])  # equal rewards stay
    np.testing.assert_array_equal(shape_fitness(np.array([[3.0]]), "centered_rank"), [[-0.5]])
    assert shape_fitness([[1, 2]], "none").dtype == np.float64
    with pytest.raises(ValueError, match="unknown fitness shaping 'rank'"):
        shape_fitness(reward, "rank")


def test_the_learners_check_their_mean_their_generators_and_their_states():
    config = LearnerConfig(kind="pgpe", population=4)
    with pytest.raises(ValueError, match="one generator per seed"):
        SymmetricPGPE(config, np.zeros((2, 3)), 0.1, _rngs(0))
    with pytest.raises(ValueError, match="one generator per seed"):
        SymmetricPGPE(config, np.zeros(3), 0.1, _rngs(0))
    learner = SymmetricPGPE(config, np.zeros((2, 3)), 0.1, _rngs(0, 1))
    assert learner.seeds == 2 and learner.population == 4 and learner.updates == 0
    np.testing.assert_allclose(learner.exploration_std, [0.1, 0.1], rtol=1e-15)
    with pytest.raises(ValueError, match="1 states for 2 seeds"):
        learner.load_seed_states([learner.seed_state(0)])
    learner.ask()
    with pytest.raises(ValueError, match=r"reward must be 2 x 4 finite values, got shape \(2, 3\)"):
        learner.tell(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="must be even"):
        AugmentedRandomSearch(LearnerConfig(kind="cmaes", population=3), np.zeros((1, 2)), 0.1,
                              _rngs(0))  # fmt: skip
    with pytest.raises(ValueError, match=r"^learner.kind 'reinforce' is not a population"):
        make_population_learner(LearnerConfig(kind="reinforce"), np.zeros((1, 2)), 0.1, _rngs(0))


def test_a_state_round_trip_restores_mean_sigma_baseline_and_update_count():
    config = LearnerConfig(kind="pgpe", population=2, std_learning_rate=0.2, fitness_shaping="none")
    learner = SymmetricPGPE(config, np.ones((2, 3)), 0.3, _rngs(4, 5))
    for _ in range(2):
        candidates = learner.ask()
        learner.tell(-np.sum(candidates**2, axis=2))
    states = [learner.seed_state(0), learner.seed_state(1)]
    assert states[1]["updates"] == 2
    np.testing.assert_array_equal(states[1]["std"], learner.std[1])
    assert states[1]["baseline"] == learner.baseline[1]
    restored = SymmetricPGPE(config, np.zeros((2, 3)), 0.3, _rngs(0, 0))
    restored.load_seed_states(states)
    np.testing.assert_array_equal(restored.mean, learner.mean)
    np.testing.assert_array_equal(restored.std, learner.std)
    np.testing.assert_array_equal(restored.baseline, learner.baseline)
    assert restored.updates == 2
    states[0]["mean"][:] = 7.0  # a copy
    assert not (learner.mean == 7.0).any()


def test_ars_uses_every_direction_at_zero_and_refuses_more_than_it_has():
    config = LearnerConfig(kind="ars", population=4, learning_rate=0.1, top_directions=0)
    learner = AugmentedRandomSearch(config, np.zeros((1, 2)), 0.5, _rngs(6))
    np.testing.assert_array_equal(learner.exploration_std, [0.5])
    candidates = learner.ask()
    delta = candidates[0, :2] / 0.5
    plus, minus = np.array([1.0, 3.0]), np.array([2.0, 0.0])
    learner.tell(np.concatenate([plus, minus])[None])
    spread = np.concatenate([plus, minus]).std()
    step = (plus[0] - minus[0]) * delta[0] + (plus[1] - minus[1]) * delta[1]
    np.testing.assert_allclose(learner.mean[0], 0.1 / (2 * spread) * step, rtol=1e-14)
    assert learner.updates == 1
    # equal rewards: a spread of 0 is read as 1, and the step is 0
    learner.ask()
    learner.tell(np.ones((1, 4)))
    np.testing.assert_allclose(learner.mean[0], 0.1 / (2 * spread) * step, rtol=1e-14)
    learner.config = LearnerConfig(kind="ars", population=8, top_directions=3)
    learner.ask()
    with pytest.raises(ValueError, match=r"top_directions \(3\) must be <= .* \(2\)"):
        learner.tell(np.zeros((1, 4)))


def test_cmaes_starts_at_sigma0_and_checks_its_population_and_order():
    with pytest.raises(ValueError, match="population must be >= 2 for CMA-ES, got 1"):
        _cmaes_with_population(1)
    learner = CovarianceMatrixAdaptation(
        LearnerConfig(kind="cmaes", population=6), np.full((2, 3), 0.5), 0.2, _rngs(1, 2)
    )
    np.testing.assert_allclose(learner.exploration_std, [0.2, 0.2], rtol=1e-4)  # cma: C ≈ I
    np.testing.assert_array_equal(learner.mean, np.full((2, 3), 0.5))
    with pytest.raises(ValueError, match="before ask"):
        learner.tell(np.zeros((2, 6)))
    assert learner.ask().shape == (2, 6, 3)
    learner.tell(np.zeros((2, 6)))
    assert learner.updates == 1
    with pytest.raises(ValueError, match="1 states for 2 seeds"):
        learner.load_seed_states([learner.seed_state(0)])


def _cmaes_with_population(population: int) -> CovarianceMatrixAdaptation:
    config = LearnerConfig(kind="cmaes", population=2)
    object.__setattr__(config, "population", population)  # below the config's own check
    return CovarianceMatrixAdaptation(config, np.zeros((1, 2)), 0.1, _rngs(0))


# -- eq. 9 through the learner interface ------------------------------------------------------
def _reinforce(seeds: int = 1):
    from proleg.control import GaussianPolicy, PolicyConfig
    from proleg.learners.interface import ReinforceLearner

    config = LearnerConfig(kind="reinforce", learning_rate=0.5, baseline="zero")
    weights = np.random.default_rng(0).normal(size=(seeds, 3, 2))
    policy = GaussianPolicy(weights, PolicyConfig(), _rngs(*range(seeds)))
    return ReinforceLearner(config, policy, episodes_per_update=1)


def test_reinforce_through_the_interface_is_eq9_of_the_observed_steps():
    from proleg.control.controller import ControlStep

    learner = _reinforce(seeds=2)
    rng = np.random.default_rng(1)
    weights = learner.weights.copy()
    eligibility = np.zeros((2, 3, 2))
    for t in range(3):
        x, y, lam = (
            rng.uniform(size=(2, 3)),
            rng.uniform(-0.9, 0.9, (2, 2)),
            rng.normal(size=(2, 2)),
        )
        step = ControlStep(t, x, x, x, x, y, lam, y, y)
        active = np.array([True, t < 2])
        learner.observe_step(step, active)
        delta = (lam - y) * (1 - y**2)
        eligibility += x[:, :, None] * delta[:, None, :] * active[:, None, None]
    learner.tell(np.array([[2.0], [-1.0]]), final=False)
    assert learner.between_updates
    expected = weights + 0.5 * np.array([2.0, -1.0])[:, None, None] * eligibility
    np.testing.assert_allclose(learner.weights, expected, rtol=1e-13)
    np.testing.assert_allclose(learner.exploration_std, learner.policy.std.mean(axis=(1, 2)))


def test_a_single_seeds_state_round_trips():
    learner = _reinforce(seeds=1)
    state = learner.seed_state(0)
    assert state.weights.shape == (3, 2) and state.exploration_std.shape == (3, 2)
    other = _reinforce(seeds=1)
    other.policy.weights = np.zeros((1, 3, 2))
    other.load_seed_states([state])
    np.testing.assert_array_equal(other.weights, learner.weights)
    np.testing.assert_array_equal(other.policy.std, learner.policy.std)


def test_update_is_end_episode_then_apply():
    from proleg.learners.learner import EpisodicReinforce

    config = LearnerConfig(kind="reinforce", learning_rate=0.3, baseline="zero")
    one, two = EpisodicReinforce(config, (1, 2, 2)), EpisodicReinforce(config, (1, 2, 2))
    for learner in (one, two):
        learner.accumulate(np.ones((1, 2)), np.full((1, 2), 0.5), np.ones((1, 2)))
    weights = np.zeros((1, 2, 2))
    two.end_episode(np.array([4.0]))
    updated = one.update(weights, np.array([4.0]))
    np.testing.assert_array_equal(updated, two.apply(weights))
    np.testing.assert_allclose(updated, 0.3 * 4.0 * 0.5 * 0.75)  # α' r (λ - y)(1 - y²) x
    assert one.pending_episodes == 0 and one.episodes == 1


def test_centered_ranks_of_two_and_of_many_ties_keep_the_order():
    np.testing.assert_array_equal(shape_fitness(np.array([[0.0, 1.0]]), "centered_rank"),
                                  [[-0.5, 0.5]])  # fmt: skip
    ties = shape_fitness(np.zeros((1, 40)), "centered_rank")  # beyond insertion sort's 16
    np.testing.assert_allclose(ties[0], np.arange(40) / 39 - 0.5, atol=1e-15)


def test_symmetric_candidates_are_sigma_times_each_seeds_own_normals():
    config = LearnerConfig(kind="pgpe", population=6)
    mean = np.array([[1.0, -2.0], [0.5, 0.0]])
    learner = SymmetricPGPE(config, mean, 0.25, _rngs(7, 8))
    candidates = learner.ask()
    for b, seed in enumerate((7, 8)):
        epsilon = 0.25 * np.random.default_rng(seed).standard_normal((3, 2))
        np.testing.assert_allclose(candidates[b, :3], mean[b] + epsilon, rtol=1e-15)
        np.testing.assert_allclose(candidates[b, 3:], mean[b] - epsilon, rtol=1e-15)
    with pytest.raises(ValueError, match="one generator per seed"):
        SymmetricPGPE(config, np.zeros((1, 2, 3)), 0.1, _rngs(0))  # not (seeds, parameters)


@pytest.mark.parametrize("kind", ["pgpe", "ars"])
def test_a_single_seed_population_learner_round_trips(kind):
    config = LearnerConfig(kind=kind, population=4)
    learner = make_population_learner(config, np.ones((1, 3)), 0.2, _rngs(3))
    learner.tell(-np.sum(learner.ask() ** 2, axis=2))
    copy = make_population_learner(config, np.zeros((1, 3)), 0.2, _rngs(3))
    copy.load_seed_states([learner.seed_state(0)])
    assert copy.updates == 1
    np.testing.assert_array_equal(copy.mean, learner.mean)


# -- the survivors of the 2026-12-25 run ------------------------------------------------------
def _stable_ranks(row):
    order = sorted(range(len(row)), key=lambda k: row[k])  # Python's sort is stable
    ranks = [0] * len(row)
    for rank, k in enumerate(order):
        ranks[k] = rank
    return ranks


def test_centered_ranks_break_ties_by_order_in_a_large_population():
    reward = np.random.default_rng(0).integers(0, 3, size=(2, 64)).astype(float)
    shaped = shape_fitness(reward, "centered_rank")
    for row, out in zip(reward, shaped, strict=True):
        np.testing.assert_allclose(out, np.array(_stable_ranks(row)) / 63 - 0.5, atol=1e-15)


def test_ars_picks_tied_directions_in_their_order():
    pairs, top = 32, 4  # with these ties numpy's default sort picks another top 4
    config = LearnerConfig(kind="ars", population=2 * pairs, top_directions=top)
    mean = np.zeros((1, 3))
    learner = AugmentedRandomSearch(config, mean, 0.5, _rngs(5))
    candidates = learner.ask()
    epsilon = candidates[0, :pairs] - mean[0]
    rng = np.random.default_rng(0)
    plus, minus = rng.integers(0, 3, pairs).astype(float), rng.integers(0, 3, pairs).astype(float)
    learner.tell(np.concatenate([plus, minus])[None])
    best = sorted(range(pairs), key=lambda k: -max(plus[k], minus[k]))[:top]
    spread = np.concatenate([plus[best], minus[best]]).std() or 1.0
    step = sum((plus[k] - minus[k]) * epsilon[k] / 0.5 for k in best)
    np.testing.assert_allclose(learner.mean[0], config.learning_rate / (top * spread) * step)


@pytest.mark.parametrize("cls", [SymmetricPGPE, AugmentedRandomSearch, CovarianceMatrixAdaptation])
def test_the_learners_take_their_arguments_by_keyword(cls):
    kind = {SymmetricPGPE: "pgpe", AugmentedRandomSearch: "ars"}.get(cls, "cmaes")
    config = LearnerConfig(kind=kind, population=4)
    learner = cls(config=config, mean=np.zeros((1, 2)), std=0.1, rngs=_rngs(0))
    assert learner.population == 4 and learner.seeds == 1


@pytest.mark.parametrize("kind", ["pgpe", "ars", "cmaes"])
def test_tell_before_ask_and_a_second_tell_are_refused_and_updates_count(kind):
    config = LearnerConfig(kind=kind, population=4)
    learner = make_population_learner(config, np.zeros((1, 2)), 0.1, _rngs(0))
    with pytest.raises(ValueError, match=r"^tell\(\) before ask\(\)$"):
        learner.tell(np.zeros((1, 4)))
    for update in (1, 2, 3):
        learner.ask()
        learner.tell(np.arange(4.0)[None])
        assert learner.updates == update
    with pytest.raises(ValueError, match=r"^tell\(\) before ask\(\)$"):
        learner.tell(np.zeros((1, 4)))


@pytest.mark.parametrize("kind", ["pgpe", "ars", "cmaes"])
def test_integer_weights_become_float64_means_and_states(kind):
    config = LearnerConfig(kind=kind, population=4)
    learner = make_population_learner(config, np.array([[1, 2]]), 0.1, _rngs(0))
    assert learner.mean.dtype == np.float64
    state = {**learner.seed_state(0), "mean": np.array([3, 4])}
    if kind == "pgpe":
        state["std"] = np.array([1, 1])
    learner.load_seed_states([state])
    if kind != "cmaes":  # CMA-ES restores its strategy, whose mean it reads
        assert learner.mean.dtype == np.float64
        np.testing.assert_array_equal(learner.mean, [[3.0, 4.0]])
    if kind == "pgpe":
        assert learner.std.dtype == np.float64


def test_the_mean_and_generators_must_match_naming_both():
    with pytest.raises(
        ValueError, match=r"^mean must be \(seeds, parameters\) with one generator per seed$"
    ):
        SymmetricPGPE(LearnerConfig(kind="pgpe", population=4), np.zeros((2, 2)), 0.1, _rngs(0))


def test_pgpe_with_a_fixed_sigma_keeps_sigma_and_baseline_even_below_std_min():
    config = LearnerConfig(kind="pgpe", population=4, std_learning_rate=0.0, std_min=0.05)
    learner = SymmetricPGPE(config, np.zeros((1, 2)), 0.01, _rngs(0))
    learner.ask()
    learner.tell(np.array([[1.0, 2.0, 3.0, 5.0]]))
    np.testing.assert_array_equal(learner.std, np.full((1, 2), 0.01))
    np.testing.assert_array_equal(learner.baseline, [0.0])


def test_cmaes_is_silent_leaves_numpys_global_generator_alone_and_takes_two(capsys):
    before = np.random.get_state()[1].copy()
    learner = CovarianceMatrixAdaptation(
        LearnerConfig(kind="cmaes", population=2), np.zeros((1, 3)), 0.1, _rngs(0)
    )
    learner.ask()
    learner.tell(np.array([[1.0, 2.0]]))
    assert capsys.readouterr() == ("", "")
    np.testing.assert_array_equal(np.random.get_state()[1], before)
    with pytest.raises(ValueError, match=r"^learner\.population must be >= 2 for CMA-ES, got 1$"):
        _cmaes_of_population(1)


def _cmaes_of_population(population):
    config = LearnerConfig(kind="cmaes", population=2)
    object.__setattr__(config, "population", population)  # past LearnerConfig's own check
    return CovarianceMatrixAdaptation(config, np.zeros((1, 3)), 0.1, _rngs(0))


def test_a_cmaes_state_names_its_mean_and_restores_its_update_count():
    config = LearnerConfig(kind="cmaes", population=4)
    learner = make_population_learner(config, np.ones((1, 3)), 0.2, _rngs(3))
    for _ in range(2):
        learner.ask()
        learner.tell(np.arange(4.0)[None])
    state = learner.seed_state(0)
    np.testing.assert_array_equal(state["mean"], learner.mean[0])
    copy = make_population_learner(config, np.zeros((1, 3)), 0.2, _rngs(3))
    copy.load_seed_states([state])
    assert copy.updates == 2
    np.testing.assert_array_equal(copy.mean, learner.mean)


def test_cmas_normals_unpickled_without_a_generator_say_so():
    import pickle

    from proleg.learners.population import _GeneratorNormals

    normals = pickle.loads(pickle.dumps(_GeneratorNormals(np.random.default_rng(0))))
    with pytest.raises(RuntimeError, match=r"^no generator attached$"):
        normals(2)


def test_without_cma_the_message_says_how_to_install_it(monkeypatch):
    import sys

    from proleg.control._checks import MissingOptionalPackage
    from proleg.learners.population import import_cma

    monkeypatch.setitem(sys.modules, "cma", None)  # import cma raises ImportError
    expected = (
        "learner.kind = 'cmaes' needs the cma package: pip install \"proleg[cma]\" "
        "(or pip install cma)"
    )
    with pytest.raises(MissingOptionalPackage) as error:
        import_cma()
    assert str(error.value) == expected


def test_the_interface_gives_a_seeds_weights_in_their_shape_and_reinforce_one_round():
    from proleg.control.policy import PolicyConfig
    from proleg.learners.interface import make_learner

    weights = np.arange(24.0).reshape(2, 4, 3)
    config = LearnerConfig(kind="ars", population=4)
    search = make_learner(config, PolicyConfig(), weights, _rngs(0, 1))
    state = search.seed_state(1)
    np.testing.assert_array_equal(state.weights, weights[1])
    reinforce = make_learner(LearnerConfig(kind="reinforce"), PolicyConfig(), weights, _rngs(0, 1))
    assert reinforce.episodes_per_update == 1


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"kind": "ars", "population": 7}, r"^learner\.population must be even .*'ars'.*got 7$"),
        ({"std_decay": 0.0}, r"^learner\.std_decay must be in \(0, 1\], got 0.0$"),
        ({"std_decay": 1.5}, r"^learner\.std_decay must be in \(0, 1\], got 1.5$"),
    ],
)
def test_more_bad_settings_are_refused_naming_their_key(settings, message):
    with pytest.raises(ValueError, match=message):
        LearnerConfig(**settings)


def test_centered_rank_shaping_is_accepted():
    assert LearnerConfig(fitness_shaping="centered_rank").fitness_shaping == "centered_rank"
