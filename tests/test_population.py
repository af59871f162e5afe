"""The population learners (PGPE, ARS, CMA-ES): their updates, their state, their runs."""

import pickle
import shutil
import sys
import types
from pathlib import Path

import numpy as np
import pytest

from helpers import ADAPTIVE, metrics_without_wall_time
from proleg.config import ConfigError, dumps, load_config, read_config
from proleg.learners.learner import LearnerConfig
from proleg.learners.population import (
    AugmentedRandomSearch,
    CovarianceMatrixAdaptation,
    SymmetricPGPE,
    make_population_learner,
    shape_fitness,
)
from proleg.learning.checkpoint import list_checkpoints, load_checkpoint
from proleg.learning.run_folder import read_metrics
from proleg.shell.cli import main

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _rngs(*seeds):
    return [np.random.default_rng(s) for s in seeds]


def test_fitness_shaping():
    reward = np.array([[3.0, 1.0, 2.0, 2.0]])
    np.testing.assert_array_equal(shape_fitness(reward, "none"), reward)
    np.testing.assert_allclose(shape_fitness(reward, "std"), reward / reward.std())
    ranks = shape_fitness(reward, "centered_rank")
    np.testing.assert_allclose(ranks, [[0.5, -0.5, -1 / 6, 1 / 6]])
    np.testing.assert_array_equal(shape_fitness(np.ones((1, 4)), "std"), np.ones((1, 4)))


def test_pgpe_step_is_the_pairs_reward_difference_along_their_perturbation():
    config = LearnerConfig(
        kind="pgpe", population=4, learning_rate=0.5, fitness_shaping="none", std_learning_rate=0
    )
    learner = SymmetricPGPE(config, np.zeros((1, 3)), 0.2, _rngs(0))
    candidates = learner.ask()
    epsilon = candidates[0, :2]
    np.testing.assert_allclose(candidates[0, 2:], -epsilon)  # symmetric: μ ± ε
    reward = np.array([[1.0, 0.0, 0.5, 0.0]])  # pair 1: r+ 1, r- 0.5; pair 2: 0, 0
    learner.tell(reward)
    expected = 0.5 * np.mean([epsilon[0] * 0.25, epsilon[1] * 0.0], axis=0)
    np.testing.assert_allclose(learner.mean[0], expected)
    np.testing.assert_array_equal(learner.std, np.full((1, 3), 0.2))  # α_σ = 0: fixed


def test_pgpe_sigma_grows_where_wider_draws_paid():
    config = LearnerConfig(
        kind="pgpe", population=2, std_learning_rate=0.1, fitness_shaping="none", std_min=0.01
    )
    learner = SymmetricPGPE(config, np.zeros((1, 2)), 0.1, _rngs(1))
    learner.ask()
    learner.tell(np.array([[1.0, 1.0]]))  # the first update sets b to the mean: no σ step
    candidates = learner.ask()
    epsilon = candidates[0, 0]
    std_before = learner.std.copy()
    learner.tell(np.array([[2.0, 2.0]]))  # better than b = 1
    b = 0.9 * 1.0 + 0.1 * 2.0
    expected = std_before + 0.1 * (2.0 - b) * (epsilon**2 - std_before**2) / std_before
    np.testing.assert_allclose(learner.std, np.maximum(expected, 0.01))


def test_ars_uses_the_best_directions_over_their_reward_spread():
    config = LearnerConfig(kind="ars", population=6, learning_rate=0.3, top_directions=2)
    learner = AugmentedRandomSearch(config, np.ones((1, 2)), 0.05, _rngs(2))
    candidates = learner.ask()
    delta = (candidates[0, :3] - 1.0) / 0.05
    plus, minus = np.array([0.9, 0.1, 0.5]), np.array([0.2, 0.3, 0.6])
    learner.tell(np.concatenate([plus, minus])[None])
    best = [0, 2]  # max(r+, r-): 0.9, 0.3, 0.6
    spread = np.concatenate([plus[best], minus[best]]).std()
    step = sum((plus[k] - minus[k]) * delta[k] for k in best)
    np.testing.assert_allclose(learner.mean[0], 1.0 + 0.3 / (2 * spread) * step)


def test_cmaes_maximises_a_quadratic_and_leaves_numpy_global_state_alone():
    before = np.random.get_state()[1].copy()
    config = LearnerConfig(kind="cmaes", population=8)
    learner = CovarianceMatrixAdaptation(config, np.zeros((1, 4)), 0.5, _rngs(3))
    target = np.array([1.0, -2.0, 0.5, 3.0])
    for _ in range(60):
        candidates = learner.ask()
        learner.tell(-np.sum((candidates - target) ** 2, axis=2))
    np.testing.assert_allclose(learner.mean[0], target, atol=0.05)
    np.testing.assert_array_equal(np.random.get_state()[1], before)


@pytest.mark.parametrize("kind", ["pgpe", "ars", "cmaes"])
def test_a_seed_alone_equals_the_seed_in_a_batch_and_a_restored_state_goes_on_alike(kind):
    config = LearnerConfig(kind=kind, population=4, std_learning_rate=0.1 * (kind == "pgpe"))
    start = np.random.default_rng(9).normal(size=(2, 5))

    def drive(learner, updates):
        asked = []
        for _ in range(updates):
            candidates = learner.ask()
            asked.append(candidates)
            learner.tell(-np.sum(candidates**2, axis=2))
        return asked

    pair = make_population_learner(config, start, 0.3, _rngs(10, 11))
    alone = make_population_learner(config, start[1:], 0.3, _rngs(11))
    both, single = drive(pair, 3), drive(alone, 3)
    for b, s in zip(both, single, strict=True):
        np.testing.assert_array_equal(b[1], s[0])
    # a restored learner (state and generators) asks exactly what the original asks next
    rngs = _rngs(0, 0)
    copy = make_population_learner(config, start, 0.3, rngs)
    for rng, original in zip(rngs, pair.rngs, strict=True):
        rng.bit_generator.state = original.bit_generator.state
    copy.load_seed_states([pair.seed_state(0), pair.seed_state(1)])
    np.testing.assert_array_equal(copy.ask(), pair.ask())


def test_a_cmaes_checkpoint_of_the_learners_old_module_restores_and_goes_on_alike(monkeypatch):
    # Until the learners left proleg.control, a CMA-ES checkpoint pickled its randn option
    # as proleg.control.population._GeneratorNormals: such a state must still restore.
    import proleg.learners.population as population

    config = LearnerConfig(kind="cmaes", population=4)
    start = np.random.default_rng(9).normal(size=(1, 5))
    learner = make_population_learner(config, start, 0.3, _rngs(10))
    for _ in range(3):
        learner.tell(-np.sum(learner.ask() ** 2, axis=2))
    state = learner.seed_state(0)
    old = types.ModuleType("proleg.control.population")
    old._GeneratorNormals = population._GeneratorNormals
    with monkeypatch.context() as patch:  # pickle the strategy as the old code did
        patch.setitem(sys.modules, "proleg.control.population", old)
        patch.setattr(population._GeneratorNormals, "__module__", "proleg.control.population")
        blob = pickle.dumps(population.load_strategy(state["cma_strategy"].tobytes()), 5)
    assert b"proleg.control.population" in blob and b"proleg.learners" not in blob
    rng = np.random.default_rng(0)
    rng.bit_generator.state = learner.rngs[0].bit_generator.state
    restored = make_population_learner(config, start, 0.3, [rng])
    restored.load_seed_states([{**state, "cma_strategy": np.frombuffer(blob, np.uint8)}])
    assert "proleg.control.population" not in sys.modules
    np.testing.assert_array_equal(restored.ask(), learner.ask())


def test_wrong_reward_shapes_and_order_are_refused():
    learner = SymmetricPGPE(
        LearnerConfig(kind="pgpe", population=2), np.zeros((1, 2)), 0.1, _rngs(0)
    )
    with pytest.raises(ValueError, match="before ask"):
        learner.tell(np.zeros((1, 2)))
    learner.ask()
    with pytest.raises(ValueError, match="finite"):
        learner.tell(np.array([[np.nan, 0.0]]))


# -- configuration --------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["learner.kind='pgpe'", "learner.population=7"], "must be even"),
        (
            ["learner.kind='ars'", "learner.std_learning_rate=0", "training.episodes=1001"],
            "multiple of learner.population",
        ),
        (
            ["learner.kind='ars'", "learner.std_learning_rate=0.5"],
            r"learner.std_learning_rate: ARS keeps its noise ν fixed",
        ),
        (
            ["learner.kind='cmaes'", "policy.antithetic=true", "training.episodes_per_update=2"],
            r"policy.antithetic = True is an option of learner.kind = 'reinforce'",
        ),
        (["learner.kind='pgpe'", "training.episodes_per_update=2"], "option of learner.kind"),
        (["learner.kind='ars'", "learner.top_directions=5"], "top_directions must be <= 4"),
        (["learner.kind='sgd'"], "must be one of 'reinforce', 'pgpe', 'ars', 'cmaes'"),
    ],
)
def test_bad_learner_settings_name_the_key(overrides, message):
    with pytest.raises(ConfigError, match=message):
        load_config("climb", overrides=overrides)


@pytest.mark.parametrize("kind", ["pgpe", "ars", "cmaes"])
@pytest.mark.parametrize("exploration", ["output", "parameter"])
def test_population_learners_load_either_exploration(tmp_path, kind, exploration):
    """policy.exploration is reinforce's (they always perturb the weights): a population
    run folder loads whichever it holds (before the adaptive default, each wrote "output")."""
    override = f"policy.exploration='{exploration}'"
    config = load_config("climb", EXAMPLES / f"{kind}.toml", [override])
    assert config.learner.kind == kind and config.policy.exploration == exploration
    folder_config = tmp_path / "config.toml"  # as a run folder holds it: every key written
    folder_config.write_text(dumps(config))
    assert read_config(folder_config) == config


SHORT = [
    "--set", "episode.steps=60",
    "--set", "reward.flat_steps=60",
    "--set", "learner.population=4",
    "--set", "training.checkpoint_every=4",
]  # fmt: skip


_rows = metrics_without_wall_time


@pytest.mark.parametrize("kind", ["pgpe", "ars", "cmaes"])
def test_training_counts_every_candidate_and_resumes_bit_for_bit(tmp_path, kind):
    """8 episodes = 2 updates of 4 candidates; a run cut after the first update and resumed
    equals the uninterrupted one; a seed in lockstep equals the seed alone, whatever the
    thread count (one lane on 1 thread; 3 lanes cut the pair's 8 worlds 3, 3, 2)."""
    full, cut, pair = tmp_path / "full", tmp_path / "cut", tmp_path / "pair"
    args = ["train", "--quiet", "--learner", kind, *SHORT]
    assert (
        main([*args, "--episodes", "8", "--seed", "1", "--out", str(full), "--threads", "1"]) == 0
    )
    rows = _rows(full)
    assert [int(r["episode"]) for r in rows] == list(range(1, 9))
    assert len({r["reward"] for r in rows}) > 1  # the candidates differ
    assert [load_checkpoint(p).episode for p in list_checkpoints(full)] == [4, 8]
    assert main([*args, "--episodes", "4", "--seed", "1", "--out", str(cut)]) == 0
    assert main(["train", "--quiet", "--resume", str(cut), "--episodes", "8"]) == 0
    assert _rows(cut) == rows
    assert (cut / "policy.json").read_text() == (full / "policy.json").read_text()
    assert (
        main([*args, "--episodes", "8", "--seeds", "0,1", "--out", str(pair), "--threads", "3"])
        == 0
    )
    (seed1,) = pair.glob("climb__1__*")
    assert _rows(seed1) == rows


def test_a_missing_cma_is_one_line_and_leaves_no_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "cma", None)  # import cma raises ImportError
    out = tmp_path / "run"
    assert main(["train", "--quiet", "--learner", "cmaes", *SHORT, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "pip install" in err and "Traceback" not in err and len(err.splitlines()) == 1
    assert not out.exists() or not any(out.iterdir())


def test_a_policy_trained_by_a_population_learner_evaluates(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["train", "--quiet", "--learner", "ars", *SHORT, "--episodes", "4",
                 "--out", str(run)]) == 0  # fmt: skip
    shutil.copy(run / "policy.json", tmp_path / "p.json")
    assert main(["evaluate", str(run), "--steps", "30", "--json"]) == 0
    assert '"policy"' in capsys.readouterr().out


SWEEP = """
[sweep]
name = "learners"
seeds = "0-1"

[set]
"training.episodes" = 4
"episode.steps" = 40
"reward.flat_steps" = 40
"training.checkpoint_every" = 4

[cells.reinforce]
"learner.kind" = "reinforce"

[cells.pgpe]
"learner.kind" = "pgpe"
"learner.population" = 4
"""


def test_a_sweep_of_named_cells_compares_learners_in_one_figure(tmp_path):
    sweep = tmp_path / "learners.toml"
    sweep.write_text(SWEEP)
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "--quiet", "--no-evaluate", "--out", str(out)]) == 0
    summary = (out / "summary.csv").read_text()
    assert summary.splitlines()[1].startswith("reinforce,") and "\npgpe," in summary
    assert [len(read_metrics(p / "metrics.csv")) for p in sorted(out.glob("*/climb__*"))] == [4] * 4
    assert (out / "comparison.png").stat().st_size > 10_000
    import csv

    rows = {row["cell"]: row for row in csv.DictReader(summary.splitlines())}
    assert float(rows["pgpe"]["median_wall_s"]) > 0 and rows["pgpe"]["learner.kind"] == "pgpe"
    assert load_config("climb").learner.kind == "ars"  # the sweep changed no default


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        ('[cells.pgpe2]\n"training.episodes" = 8\n', "in both \\[cells.pgpe2\\] and \\[set\\]"),
        ('[cells."a b"]\n"learner.kind" = "ars"\n', "must be a folder name"),
        ('[cells.odd]\n"learner.kind" = "ars"\n"learner.population" = 3\n',
         "\\[cells.odd\\] 'learner.population' = 3: learner.population must be even"),
    ],
)  # fmt: skip
def test_bad_named_cells_name_the_table(tmp_path, capsys, extra, message):
    sweep = tmp_path / "s.toml"
    sweep.write_text(SWEEP + extra)
    assert main(["sweep", str(sweep), "--quiet", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1
    import re

    assert re.search(message, err), err


def test_resume_refuses_another_learner(tmp_path, capsys):
    run = tmp_path / "run"
    short = ["--set", "episode.steps=30", "--set", "reward.flat_steps=30"]
    assert main(["train", *ADAPTIVE, "--quiet", *short, "--episodes", "1", "--out", str(run)]) == 0
    assert main(["train", "--quiet", "--resume", str(run), "--learner", "pgpe"]) == 2
    assert "its own configuration" in capsys.readouterr().err


def test_a_diverged_candidate_is_that_candidates_failure_not_a_crash(tmp_path, monkeypatch):
    import json

    from proleg.learning.trainer import Trainer
    from proleg.world.episode import EpisodeRunner
    from proleg.world.simulation import SimulationDiverged

    overrides = [
        "learner.kind='pgpe'", "learner.population=4", "training.episodes=4",
        "episode.steps=40", "reward.flat_steps=40",
    ]  # fmt: skip
    config = load_config("climb", overrides=overrides)
    Trainer.create(config, [0], [tmp_path / "plain"]).train()
    trainer = Trainer.create(config, [0], [tmp_path / "diverged"])
    real_run, singles = EpisodeRunner.run, []

    def diverging_batch(self, build, *args, **kwargs):
        raise SimulationDiverged("MuJoCo warning in world 1 (seed 0) at control step 7")

    def diverging(self, controller, *args, **kwargs):
        assert self.batch_size == 1
        singles.append(1)
        if len(singles) == 2:
            raise SimulationDiverged("MuJoCo warning in world 0 (seed 0) at control step 7")
        return real_run(self, controller, *args, **kwargs)

    monkeypatch.setattr(EpisodeRunner, "run_lanes", diverging_batch)
    monkeypatch.setattr(EpisodeRunner, "run", diverging)
    warnings: list[str] = []
    trainer.warn = warnings.append
    assert trainer.train() == 4
    plain, diverged = _rows(tmp_path / "plain"), _rows(tmp_path / "diverged")
    assert float(diverged[1]["reward"]) == 0.0 and diverged[1]["crossed"] == "False"
    assert [diverged[i] for i in (0, 2, 3)] == [plain[i] for i in (0, 2, 3)]  # alone == batch
    assert len(warnings) == 1 and "candidate 2 of episode 2" in warnings[0]
    run = json.loads((tmp_path / "diverged" / "run.json").read_text())
    assert run["diverged_episodes"] == 1 and run["status"] == "finished"


def test_progress_hears_of_every_candidate_episode_as_metrics_csv_has_it(tmp_path):
    from proleg.learning.trainer import Trainer

    overrides = [
        "learner.kind='ars'", "learner.std_learning_rate=0", "learner.population=4",
        "training.episodes=8",
        "episode.steps=40", "reward.flat_steps=40",
    ]  # fmt: skip
    trainer = Trainer.create(load_config("climb", overrides=overrides), [0], [tmp_path / "r"])
    reports = []
    trainer.train(reports.append)
    assert [r.episode for r in reports] == list(range(1, 9))
    rows = read_metrics(tmp_path / "r" / "metrics.csv")
    assert [repr(r.results[0].reward) for r in reports] == [row["reward"] for row in rows]


def test_population_options_are_refused_under_reinforce():
    with pytest.raises(ConfigError, match="learner.population = 4 is an option of the pop"):
        load_config("climb", overrides=["learner.kind='reinforce'", "learner.population=4"])


def test_ars_nu_schedule_decays_to_its_floor_and_steps_along_unit_directions() -> None:
    """ν_k = max(std_min, ν₀ d^k); the update divides ε by the ν it was drawn with."""
    config = LearnerConfig(kind="ars", population=4, top_directions=1, std_decay=0.5, std_min=0.04)
    learner = AugmentedRandomSearch(config, np.zeros((1, 3)), 0.3, [np.random.default_rng(1)])
    twin = np.random.default_rng(1)
    nus = []
    for _ in range(4):
        nus.append(learner.nu)
        before = learner.mean.copy()
        candidates = learner.ask()
        normal = twin.standard_normal((2, 3))
        assert np.allclose(candidates[0, :2] - before[0], normal * nus[-1])
        learner.tell(np.array([[1.0, 0.0, 0.0, 0.0]]))  # direction 0 wins alone
        step = (learner.mean - before)[0]
        # α / (b σ_R) (r⁺ - r⁻) δ_0 with δ_0 = ε_0 / ν = the unit-variance draw itself
        assert np.allclose(step, 0.05 / 0.5 * normal[0])
    assert nus == pytest.approx([0.3, 0.15, 0.075, 0.04])
    assert learner.exploration_std == pytest.approx([0.04])


def test_ars_without_a_schedule_keeps_nu_even_below_std_min() -> None:
    learner = AugmentedRandomSearch(
        LearnerConfig(kind="ars", population=4), np.zeros((1, 2)), 0.01, [np.random.default_rng(0)]
    )
    learner.ask()
    learner.tell(np.array([[1.0, 0.0, 0.5, 0.2]]))
    assert learner.nu == 0.01


def test_std_decay_is_for_ars_alone() -> None:
    with pytest.raises(ConfigError, match="only ARS has a ν schedule"):
        load_config("climb", overrides=["learner.kind='pgpe'", "learner.std_decay=0.9"])
    with pytest.raises(ConfigError, match=r"learner.std_decay must be in \(0, 1\]"):
        load_config("climb", overrides=["learner.std_decay=1.5"])
    assert load_config("climb", overrides=["learner.std_decay=0.9"]).learner.std_decay == 0.9


def test_a_warm_start_begins_every_seed_at_the_policy_files_weights(tmp_path) -> None:
    """training.initial_policy: the learner's θ before its first update is the file's w."""
    from proleg.formats.policy_file import PolicyFile, save_policy
    from proleg.learning.trainer import Trainer

    tiny = ["training.episodes=8", "episode.steps=40", "reward.flat_steps=40"]
    config = load_config("climb", overrides=tiny)
    rng = np.random.default_rng(5)
    weights = rng.normal(size=(7, 6))
    save_policy(tmp_path / "start.json", PolicyFile(weights, config.policy, config.controller))
    warm = load_config(
        "climb", overrides=[*tiny, f"training.initial_policy='{tmp_path / 'start.json'}'"]
    )
    cold = Trainer.create(config, [0, 1], [tmp_path / "c0", tmp_path / "c1"])
    trainer = Trainer.create(warm, [0, 1], [tmp_path / "w0", tmp_path / "w1"])
    assert np.array_equal(trainer.learner.weights, np.stack([weights, weights]))
    assert not np.array_equal(cold.learner.weights[0], weights)
    trainer.train()
    cold.train()
    # the exploration draws are the cold run's: the same seeds, another start
    assert not np.array_equal(trainer.final_weights(), cold.final_weights())
    (tmp_path / "start.json").unlink()  # a resume starts from its checkpoints, not the file
    resumed = Trainer.resume([tmp_path / "w0", tmp_path / "w1"], episodes=16)
    assert np.array_equal(resumed.learner.weights, trainer.final_weights())
    resumed.train()


def test_a_warm_start_of_another_shape_is_refused_in_one_line(tmp_path) -> None:
    from proleg.formats.policy_file import PolicyFile, PolicyFileError, save_policy
    from proleg.learning.trainer import Trainer

    config = load_config("climb")
    save_policy(tmp_path / "p.json", PolicyFile(np.zeros((7, 5)), config.policy, config.controller))
    warm = load_config("climb", overrides=[f"training.initial_policy='{tmp_path / 'p.json'}'"])
    with pytest.raises(
        PolicyFileError, match=r"weights of shape \(7, 5\), this run's policy has \(7, 6\)"
    ):
        Trainer.create(warm, [0], [tmp_path / "run"])
    assert not (tmp_path / "run" / "config.toml").exists()
    missing = load_config("climb", overrides=["training.initial_policy='nowhere.json'"])
    with pytest.raises(PolicyFileError, match="nowhere.json: no such policy file"):
        Trainer.create(missing, [0], [tmp_path / "run2"])
