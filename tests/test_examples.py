"""The shipped example files stay valid as the schema changes."""

import dataclasses
from pathlib import Path

import pytest

from proleg.config import load_config
from proleg.learning.sweep import load_sweep

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_example_config_loads():
    config = load_config(None, EXAMPLES / "parameter_exploration.toml")
    assert config.policy.exploration == "parameter"
    assert config.learner.baseline == "moving_average"
    assert config.learner.std_learning_rate == 0.0  # σ fixed: adaptive_exploration.toml adapts it
    assert config.training.episodes == 1000  # the rest is the paper's setting


def test_example_sweep_loads():
    sweep = load_sweep(EXAMPLES / "sweep_hold.toml")
    assert len(sweep.cells) >= 2
    # the hold is of the paper's output noise: every cell is the paper's learner but its grid
    paper = load_config("climb", learner="reinforce")
    for cell in sweep.cells:
        assert cell.config.policy.exploration == "output"
        assert cell.config.policy.exploration_std == paper.policy.exploration_std
        assert cell.config.learner.learning_rate == paper.learner.learning_rate
        assert cell.config.learner.std_learning_rate == 0.0
    assert {c.config.learner.baseline for c in sweep.cells} == {"zero", "moving_average"}
    assert {c.config.policy.noise_hold_steps for c in sweep.cells} == {1, 20}


def test_adaptive_exploration_example_is_the_parameter_one_plus_sigma_adaptation():
    fixed = load_config(None, EXAMPLES / "parameter_exploration.toml")
    adaptive = load_config(None, EXAMPLES / "adaptive_exploration.toml")
    assert adaptive.learner.std_learning_rate > 0
    assert adaptive.policy == fixed.policy
    assert adaptive.replace(learner=fixed.learner) == fixed


GRID_TARGETS = {("offset",), ("offset", "amplitude"), ("offset", "phase_difference"),
                ("offset", "amplitude", "phase_difference")}  # fmt: skip
GRID_INPUTS = {"module_state", ("module_state", "pitch")}


@pytest.mark.parametrize(
    ("name", "learner"),
    [("sweep_feedback.toml", "ars"), ("sweep_feedback_adaptive.toml", "adaptive")],
)
def test_feedback_sweeps_are_one_learner_over_targets_and_inputs(name, learner):
    sweep = load_sweep(EXAMPLES / name)
    default = load_config("climb", learner=learner)
    assert len(sweep.cells) == 8
    for cell in sweep.cells:  # the learner is --learner LEARNER, whatever the cell
        assert cell.config.learner == default.learner
        assert cell.config.policy.exploration == default.policy.exploration
        assert cell.config.policy.exploration_std == default.policy.exploration_std
        assert cell.config.training.episodes == 200
    grid = {(cell.config.controller.feedback, cell.config.policy.inputs) for cell in sweep.cells}
    assert grid == {(t, i) for t in GRID_TARGETS for i in GRID_INPUTS}


DOC_SWEEPS = EXAMPLES.parent / "docs" / "sweeps"


@pytest.mark.parametrize("name", ["fb_ars_a", "fb_ars_b", "fb_ars_c", "fb_ars_d", "fb_ars_best"])
def test_the_sweeps_that_ran_the_grid_are_cuts_of_the_example(name):
    """docs/feedback.md: each sweep that ran ARS cells is sweep_feedback.toml cut to them."""
    example = load_sweep(EXAMPLES / "sweep_feedback.toml")
    grid = {cell.name: cell for cell in example.cells}
    sweep = load_sweep(DOC_SWEEPS / f"{name}.toml")
    assert sweep.name == name and sweep.seeds == example.seeds
    for cell in sweep.cells:
        assert cell.config == grid[cell.name].config, cell.name


def test_the_grid_ran_once_per_cell_over_the_sweeps_and_offset_s():
    """Every cell of the grid ran in one of the recorded sweeps, offset_S in issue 12's study."""
    ran = [c.name for n in "abcd" for c in load_sweep(DOC_SWEEPS / f"fb_ars_{n}.toml").cells]
    grid = [cell.name for cell in load_sweep(EXAMPLES / "sweep_feedback.toml").cells]
    assert sorted(ran + ["offset_S"]) == sorted(grid)


#: the sweeps that ran the grid on paper's hills with 6 N of adhesion: fb_ars_adh6{_b,_c}.toml
STRONG = ("", "_b", "_c")


def test_the_paper_sweeps_are_the_grid_on_paper():
    grid = {cell.name: cell.config for cell in load_sweep(EXAMPLES / "sweep_feedback.toml").cells}
    # fb_ars_paper ran at 1 N per contact, the scenario's value then (6 N since)
    on_paper = load_config("paper", overrides=["robot.pad_adhesion_per_contact_n=1"])
    world = ("scenario", "terrain", "robot", "episode")
    for cell in load_sweep(DOC_SWEEPS / "fb_ars_paper.toml").cells:
        assert (cell.config.terrain, cell.config.robot) == (on_paper.terrain, on_paper.robot)
        climb = grid[cell.name]
        assert cell.config.replace(**{key: getattr(climb, key) for key in world}) == climb
    strong = [c for n in STRONG for c in load_sweep(DOC_SWEEPS / f"fb_ars_adh6{n}.toml").cells]
    assert sorted(c.name for c in strong) == sorted(grid)  # the whole grid at 6 N, once
    for cell in strong:  # the grid's cell on paper's terrain, with 6 N of adhesion
        climb = grid[cell.name]
        assert cell.config.terrain == on_paper.terrain
        assert cell.config.robot == dataclasses.replace(climb.robot, pad_adhesion_per_contact_n=6.0)
        assert cell.config.replace(**{key: getattr(climb, key) for key in world}) == climb
