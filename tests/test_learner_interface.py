"""The one learner interface (``proleg.learners.interface``) and the one trainer loop."""

import ast
import typing
from pathlib import Path

import numpy as np
import pytest

import proleg.learning.trainer as trainer_module
from proleg.control.policy import PolicyConfig
from proleg.learners.interface import (
    Learner,
    PopulationSearch,
    ReinforceLearner,
    make_learner,
)
from proleg.learners.learner import LearnerConfig

POLICY = PolicyConfig(exploration="parameter", exploration_std=0.5)
CONFIGS = {
    "reinforce": LearnerConfig(kind="reinforce", std_learning_rate=0.5),
    "ars": LearnerConfig(kind="ars", population=4, top_directions=2),
    "pgpe": LearnerConfig(kind="pgpe", population=4, std_learning_rate=0.1),
}


def _learner(kind: str, seeds: int = 2, episodes_per_update: int = 2) -> Learner:
    weights = np.random.default_rng(7).normal(size=(seeds, 3, 2))
    rngs = [np.random.default_rng(s) for s in range(seeds)]
    return make_learner(CONFIGS[kind], POLICY, weights, rngs, episodes_per_update)


def test_the_trainer_has_one_loop_and_asks_no_learner_its_class():
    """No isinstance of a learner class, no test of learner.kind: the interface decides."""
    source = Path(trainer_module.__file__).read_text(encoding="utf-8")
    tree = ast.parse(source)
    calls = [
        node
        for node in ast.walk(tree)
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "isinstance"
    ]
    names = {ast.unparse(call.args[1]) for call in calls}
    assert not names & {"PopulationLearner", "EpisodicReinforce", "EpisodicLearner"}, names
    assert "PopulationLearner" not in source
    assert '"reinforce"' not in source.replace('``learner.kind = "reinforce"``', "")


@pytest.mark.parametrize("kind", sorted(CONFIGS))
def test_each_kind_is_made_as_its_learner(kind):
    learner = _learner(kind)
    expected = ReinforceLearner if kind == "reinforce" else PopulationSearch
    assert isinstance(learner, expected)
    assert learner.observes_steps is (kind == "reinforce")
    assert learner.members == (1 if kind == "reinforce" else CONFIGS[kind].population)
    assert learner.ask().weights.shape == (2 * learner.members, 3, 2)
    assert learner.weights.shape == (2, 3, 2)


def test_reinforce_updates_every_episodes_per_update_rounds_and_after_the_last():
    learner = _learner("reinforce", episodes_per_update=3)
    assert learner.between_updates
    for _ in range(2):
        learner.policy.reset()
        learner.tell(np.ones((2, 1)), final=False)
        assert not learner.between_updates
    learner.policy.reset()
    learner.tell(np.ones((2, 1)), final=False)
    assert learner.between_updates
    learner.policy.reset()
    learner.tell(np.ones((2, 1)), final=True)  # the run's last: a short update
    assert learner.between_updates


@pytest.mark.parametrize("kind", sorted(CONFIGS))
def test_a_seed_state_restored_goes_on_bit_for_bit(kind):
    """Snapshot between updates, restore into a fresh learner: the next rounds are equal."""
    learner = _learner(kind, episodes_per_update=1)
    rewards = np.random.default_rng(3).normal(size=(4, 2, learner.members))
    for reward in rewards[:2]:
        learner.ask()
        learner.policy.reset()
        learner.tell(reward, final=False)
    states = [learner.seed_state(b) for b in range(2)]
    rng_states = [rng.bit_generator.state for rng in _rngs_of(learner)]
    other = _learner(kind, episodes_per_update=1)
    other.load_seed_states(states)
    for rng, state in zip(_rngs_of(other), rng_states, strict=True):
        rng.bit_generator.state = state
    for reward in rewards[2:]:
        for each in (learner, other):
            each.ask()
            each.policy.reset()
            each.tell(reward, final=False)
        np.testing.assert_array_equal(learner.weights, other.weights)
        np.testing.assert_array_equal(learner.exploration_std, other.exploration_std)


def _rngs_of(learner: Learner) -> list[np.random.Generator]:
    if isinstance(learner, PopulationSearch):
        return learner.learner.rngs
    return learner.policy.rngs


# -- the one registry of names (proleg.learners.names) ---------------------------------------
def test_every_place_that_names_a_learner_reads_the_registry():
    from proleg.config import LEARNER_PRESETS
    from proleg.learners.learner import LearnerKind
    from proleg.learners.names import KINDS, POPULATION_KINDS, PRESETS
    from proleg.learners.population import CLASSES
    from proleg.shell.arguments import LEARNERS

    assert typing.get_args(LearnerKind) == tuple(KINDS)
    assert tuple(CLASSES) == POPULATION_KINDS == ("pgpe", "ars", "cmaes")
    assert LEARNERS == tuple(PRESETS) == ("ars", "adaptive", "reinforce", "pgpe", "cmaes")
    assert set(LEARNER_PRESETS) == set(PRESETS)
    for name, preset in PRESETS.items():
        assert preset.kind in KINDS
        assert LEARNER_PRESETS[name]["learner"]["kind"] == preset.kind


def test_an_unknown_kind_is_told_the_registrys_kinds():
    with pytest.raises(
        ValueError, match="^learner.kind must be 'reinforce', 'pgpe', 'ars' or 'cmaes', got 'x'$"
    ):
        LearnerConfig(kind="x")


def test_config_lists_the_presets_with_their_kinds(capsys):
    from proleg.learners.names import PRESETS
    from proleg.shell.cli import main

    assert main(["config", "--list-learners"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == list(PRESETS)
    for line, preset in zip(lines, PRESETS.values(), strict=True):
        assert f"learner.kind = '{preset.kind}'" in line
