"""The shipped example files stay valid as the schema changes."""

from pathlib import Path

from proleg.config import load_config
from proleg.learning.sweep import load_sweep

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_example_config_loads():
    config = load_config(None, EXAMPLES / "parameter_exploration.toml")
    assert config.policy.exploration == "parameter"
    assert config.learner.baseline == "moving_average"
    assert config.training.episodes == 1000  # the rest is the paper's setting


def test_example_sweep_loads():
    sweep = load_sweep(EXAMPLES / "sweep_hold.toml")
    assert len(sweep.cells) >= 2


def test_adaptive_exploration_example_is_the_parameter_one_plus_sigma_adaptation():
    fixed = load_config(None, EXAMPLES / "parameter_exploration.toml")
    adaptive = load_config(None, EXAMPLES / "adaptive_exploration.toml")
    assert adaptive.learner.std_learning_rate > 0
    assert adaptive.policy == fixed.policy
    assert adaptive.replace(learner=fixed.learner) == fixed
