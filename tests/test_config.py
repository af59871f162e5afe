"""The configuration schema: defaults, layers, and refusals that name the key and file."""

import tomllib

import pytest

from proleg.config import (
    Config,
    ConfigError,
    Override,
    dumps,
    load_config,
    read_config,
    scenario_names,
)
from proleg.shell.cli import main


def test_defaults_are_the_papers():
    """The paper's world and experiment (Table II, η, 1000 episodes); its learner whole with
    --learner reinforce, the default learner being ARS (issue 12) and the one before it
    --learner adaptive."""
    config = load_config()
    assert config.scenario.name == "climb"
    assert (config.controller.amplitude_deg, config.controller.period_steps) == (20.0, 20)
    assert config.controller.phase_difference_deg == 120.0 and config.controller.tau_steps == 5.0
    assert config.reward.eta == 0.8
    assert config.training.episodes == 1000 and config.training.episodes_per_update == 1
    assert config.robot.n_segments == 7 and config.robot.friction == 0.6
    assert set(scenario_names()) >= {"climb", "paper", "flat"}
    assert load_config("paper").terrain.height_m == 0.5
    # the default learner: ARS V1-t, 4 ± directions, the best 2, ν = 0.3, α = 0.05
    assert (config.learner.kind, config.learner.population) == ("ars", 8)
    assert (config.learner.top_directions, config.policy.exploration_std) == (2, 0.3)
    assert (config.learner.learning_rate, config.learner.std_learning_rate) == (0.05, 0.0)
    # the default until ARS: parameter exploration with σ adapted (adaptive_exploration.toml)
    adaptive = load_config(learner="adaptive")
    assert adaptive.learner.kind == "reinforce"
    assert (adaptive.policy.exploration, adaptive.policy.exploration_std) == ("parameter", 0.5)
    assert (adaptive.learner.learning_rate, adaptive.learner.baseline) == (1.0, "moving_average")
    assert (adaptive.learner.std_learning_rate, adaptive.learner.std_min) == (0.5, 0.05)
    # the paper's learner: σ = 0.1 on the outputs (eqs. 6-7), α' = 0.1, b = 0, σ fixed
    paper = load_config(learner="reinforce")
    assert paper.learner.kind == "reinforce"
    assert (paper.policy.exploration, paper.policy.exploration_std) == ("output", 0.1)
    assert (paper.learner.learning_rate, paper.learner.baseline) == (0.1, "zero")
    assert paper.learner.std_learning_rate == 0.0 and paper.learner.eligibility == "sum"
    assert not paper.policy.antithetic and paper.policy.noise_hold_steps == 1
    assert not paper.policy.use_bias and paper.policy.inputs == "module_state"
    # the preset changes the learner only: the world and experiment stay the paper's
    assert paper.replace(policy=config.policy, learner=config.learner) == config


def test_layers_override_in_order(tmp_path):
    user = tmp_path / "mine.toml"
    user.write_text('[scenario]\nname = "flat"\n[training]\nepisodes = 24\nseed = 3\n')
    config = load_config(None, user, ["training.seed=4", "learner.baseline_decay=0.5"])
    assert config.terrain.kind == "flat"  # the scenario the file names
    assert config.training.episodes == 24 and config.training.seed == 4
    assert config.learner.baseline_decay == 0.5  # (the default: 0.9)


def test_dump_reads_back_identical(tmp_path):
    config = load_config("climb", overrides=["terrain.height_m=0.2"])
    path = tmp_path / "config.toml"
    path.write_text(dumps(config))
    assert read_config(path) == config
    assert isinstance(read_config(path), Config)


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        (
            "[terrain]\nheigth_m = 0.2\n",
            r"mine.toml: unknown key 'terrain.heigth_m' \(did you mean 'height_m'\?\)",
        ),
        ("[terrain]\nheight_m = 'high'\n", r"mine.toml: terrain.height_m must be a number"),
        ("[training]\nepisodes = 1.5\n", r"mine.toml: training.episodes must be an integer"),
        ("[training]\nepisodes = 0\n", r"mine.toml: training.episodes must be >= 1"),
        ("[learner]\nbaseline = 'mean'\n", r"mine.toml: learner.baseline must be one of"),
        ("[robot]\nn_segments = 1\n", r"mine.toml: robot.n_segments"),
        ("[nonsense]\nx = 1\n", r"mine.toml: unknown key 'nonsense'"),
        ("[terrain\n", r"mine.toml: not valid TOML"),
        (
            "[policy]\nexploration = 'parameter'\nantithetic = true\n",
            r"mine.toml: policy.antithetic needs an even training.episodes_per_update",
        ),
    ],
)
def test_bad_values_are_refused_naming_key_and_file(tmp_path, text, pattern):
    user = tmp_path / "mine.toml"
    user.write_text(text)
    with pytest.raises(ConfigError, match=pattern):
        load_config(None, user)


def test_bad_override_and_scenario():
    with pytest.raises(ConfigError, match=r"--set controller.tau_steps=-1: controller.tau_steps"):
        load_config(overrides=["controller.tau_steps=-1"])
    with pytest.raises(ConfigError, match="expected section.key=value"):
        load_config(overrides=["tau_steps"])
    with pytest.raises(ConfigError, match="unknown scenario 'moon'"):
        load_config("moon")


def test_an_override_names_its_own_source():
    with pytest.raises(ConfigError, match=r"^--episodes 0: training.episodes") as error:
        load_config(overrides=[Override("training.episodes=0", "--episodes 0")])
    assert "--set" not in str(error.value)
    config = load_config(overrides=["training.seed=4", Override("training.episodes=16", "x")])
    assert (config.training.seed, config.training.episodes) == (4, 16)


def test_cli_refuses_in_one_line_with_status_2(capsys):
    assert main(["run", "--set", "physics.timestep_s=0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "physics.timestep_s" in err[0] and "Traceback" not in err[0]


def test_config_show_prints_the_defaults(capsys):
    assert main(["config", "--show"]) == 0
    shown = tomllib.loads(capsys.readouterr().out)
    assert shown["controller"]["tau_steps"] == 5.0 and shown["training"]["episodes"] == 1000
