"""The learner presets (``proleg train --learner NAME``, ``proleg.config.LEARNER_PRESETS``):
each a valid learner, equal to its example file, a layer between --config and --set."""

import dataclasses
import tomllib
from pathlib import Path

import pytest

from helpers import PAPER_LEARNER, PAPER_POLICY
from proleg.config import LEARNER_PRESETS, Config, ConfigError, load_config
from proleg.learning.sweep import load_sweep
from proleg.shell.arguments import LEARNERS
from proleg.shell.cli import main

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

#: each preset's example file
EXAMPLE_OF = {
    "adaptive": "adaptive_exploration.toml",
    "reinforce": "paper_learner.toml",
    "pgpe": "pgpe.toml",
    "ars": "ars.toml",
    "cmaes": "cmaes.toml",
}

#: where an example file and its preset disagree, as (preset's, file's) values: cmaes.toml
#: keeps its λ = 16 (with 1008 episodes), the preset λ = 10 (a divisor of the 1000 default)
DISAGREE = {"cmaes": {"learner.population": (10, 16)}}


def _learner_sections(config: Config) -> dict[str, object]:
    """``section.key`` -> value over the policy and learner sections."""
    return {
        f"{section}.{key}": value
        for section in ("policy", "learner")
        for key, value in dataclasses.asdict(getattr(config, section)).items()
    }


def test_the_cli_offers_exactly_the_presets():
    assert set(LEARNERS) == set(LEARNER_PRESETS) == set(EXAMPLE_OF)


def test_every_preset_sets_the_same_keys():
    """So that a preset alone decides the learner, whatever the layers below it hold."""
    keys = {name: {(s, k) for s in p for k in p[s]} for name, p in LEARNER_PRESETS.items()}
    assert len({frozenset(k) for k in keys.values()}) == 1
    assert LEARNER_PRESETS["adaptive"]["learner"]["kind"] == "reinforce"
    assert {p["learner"]["kind"] for p in LEARNER_PRESETS.values()} == {
        "reinforce",
        "pgpe",
        "ars",
        "cmaes",
    }


@pytest.mark.parametrize("name", sorted(LEARNER_PRESETS))
def test_every_preset_builds_a_valid_config_on_climb(name):
    config = load_config("climb", learner=name)
    assert isinstance(config, Config)
    assert config.scenario.name == "climb"
    preset = LEARNER_PRESETS[name]
    for section, values in preset.items():
        for key, value in values.items():
            assert getattr(getattr(config, section), key) == value, f"{section}.{key}"
    # the preset is the learner only: every other section is the scenario's
    plain = load_config("climb")
    assert config.replace(policy=plain.policy, learner=plain.learner) == plain


def test_the_default_is_the_ars_preset_and_its_example():
    default = load_config("climb")
    assert default == load_config("climb", learner="ars")
    example = load_config("climb", EXAMPLES / "ars.toml")
    assert (example.policy, example.learner) == (default.policy, default.learner)
    # the default until ARS: --learner adaptive, examples/adaptive_exploration.toml
    adaptive = load_config("climb", learner="adaptive")
    example = load_config("climb", EXAMPLES / "adaptive_exploration.toml")
    assert (example.policy, example.learner) == (adaptive.policy, adaptive.learner)
    assert adaptive.learner.kind == "reinforce" and adaptive.policy.exploration == "parameter"


def test_reinforce_is_the_papers_learner_and_paper_learner_toml():
    paper = load_config("climb", learner="reinforce")
    assert paper == load_config("climb", EXAMPLES / "paper_learner.toml")
    # the tests' own statement of the paper's settings (tests/helpers.py) is this preset's
    assert (paper.policy, paper.learner) == (PAPER_POLICY, PAPER_LEARNER)


@pytest.mark.parametrize("name", ["pgpe", "ars", "cmaes"])
def test_the_population_presets_equal_their_example_files(name):
    preset = _learner_sections(load_config("climb", learner=name))
    example_config = load_config("climb", EXAMPLES / EXAMPLE_OF[name])
    example = _learner_sections(example_config)
    differ = {key: (preset[key], example[key]) for key in preset if preset[key] != example[key]}
    assert differ == DISAGREE.get(name, {})


def test_the_preset_overrides_config_and_set_overrides_the_preset():
    over_file = load_config("climb", EXAMPLES / "pgpe.toml", learner="reinforce")
    paper = load_config("climb", learner="reinforce")
    assert (over_file.policy, over_file.learner) == (paper.policy, paper.learner)
    assert over_file.training.episodes == paper.training.episodes  # pgpe.toml sets none
    tuned = load_config("climb", overrides=["learner.learning_rate=0.3"], learner="reinforce")
    assert tuned.learner.learning_rate == 0.3
    assert tuned.replace(learner=paper.learner) == paper


def test_an_unknown_preset_is_refused_naming_it():
    with pytest.raises(ConfigError, match=r"--learner 'nope': unknown learner"):
        load_config("climb", learner="nope")
    with pytest.raises(ConfigError, match=r"did you mean 'pgpe'"):
        load_config("climb", learner="pgp")


def test_the_learners_sweep_cells_are_the_presets():
    cells = {cell.name: cell.config for cell in load_sweep(EXAMPLES / "sweep_learners.toml").cells}
    preset_of = {"reinforce": "reinforce", "reinforce_adaptive": "adaptive"}
    assert set(cells) == {"reinforce", "reinforce_adaptive", "pgpe", "ars", "cmaes"}
    for cell, config in cells.items():
        preset = load_config("climb", learner=preset_of.get(cell, cell))
        assert (config.policy, config.learner) == (preset.policy, preset.learner), cell


def test_train_with_the_paper_learner_writes_its_settings(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["train", "--learner", "reinforce", "--episodes", "1", "--quiet", "--out", str(out)]
    args += ["--set", "episode.steps=20", "--set", "reward.flat_steps=20"]
    assert main(args) == 0
    written = tomllib.loads((out / "config.toml").read_text())
    assert written["policy"]["exploration"] == "output"
    assert written["policy"]["exploration_std"] == 0.1
    assert written["learner"]["learning_rate"] == 0.1
    assert written["learner"]["baseline"] == "zero"
    assert written["learner"]["std_learning_rate"] == 0.0
    assert written["episode"]["steps"] == 20  # --set applies over the preset's layers too
    capsys.readouterr()
    assert main(["train", "--learner", "nope", "--out", str(tmp_path / "no")]) == 2
    assert "invalid choice: 'nope'" in capsys.readouterr().err
    assert not (tmp_path / "no").exists()


def test_config_show_prints_what_a_preset_trains(capsys):
    """`proleg config --learner NAME` prints the configuration `train --learner NAME` uses."""
    assert main(["config", "--show", "--learner", "reinforce"]) == 0
    shown = tomllib.loads(capsys.readouterr().out)
    assert main(["config", "--config", str(EXAMPLES / "paper_learner.toml")]) == 0
    assert shown == tomllib.loads(capsys.readouterr().out)
    assert shown["policy"]["exploration"] == "output"
    assert shown["learner"]["learning_rate"] == 0.1
    assert main(["config", "--learner", "ars", "--set", "learner.population=4"]) == 0
    ars = tomllib.loads(capsys.readouterr().out)
    assert (ars["learner"]["kind"], ars["learner"]["population"]) == ("ars", 4)
