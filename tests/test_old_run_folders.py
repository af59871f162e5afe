"""Run folders written before the Task / layers refactor still load, resume and evaluate.

``tests/data/run_before_task_refactor`` was trained by commit 6226c02 (before ``world/task.py``,
``control/learner.py`` and ``proleg/envs`` existed) with

    proleg train --out RUN --episodes 2 --set episode.steps=100 --set reward.flat_steps=100 \
        --set training.checkpoint_every=1
"""

import csv
import shutil
from pathlib import Path

import numpy as np

from proleg.config import load_config, read_config
from proleg.control.policy_file import load_policy
from proleg.shell.cli import main

OLD = Path(__file__).parent / "data" / "run_before_task_refactor"
EXAMPLES = Path(__file__).parents[1] / "examples"
SETTINGS = ["--set", "episode.steps=100", "--set", "reward.flat_steps=100"]


def _rows(run: Path) -> list[dict]:
    with open(run / "metrics.csv") as handle:
        rows = list(csv.DictReader(handle))
    for row in rows:
        row.pop("wall_s")
    return rows


def test_an_old_run_extends_as_if_trained_by_this_code(tmp_path):
    run = tmp_path / "old"
    shutil.copytree(OLD, run)
    assert main(["train", "--quiet", "--resume", str(run), "--episodes", "4"]) == 0
    # the old run resumes in its own world (no servo armature: issue 11 added the key)
    assert read_config(run / "config.toml").robot.joint_armature_kgm2 == 0.0
    fresh = tmp_path / "fresh"
    args = ["--episodes", "4", *SETTINGS, "--set", "training.checkpoint_every=1"]
    args += ["--config", str(EXAMPLES / "world_v1.toml")]
    # its learner: the paper's, the default then (std_min 0.01, unused with σ fixed)
    args += ["--learner", "reinforce", "--set", "learner.std_min=0.01"]
    assert main(["train", "--quiet", "--out", str(fresh), *args]) == 0
    assert read_config(run / "config.toml") == read_config(fresh / "config.toml")
    assert _rows(run) == _rows(fresh)
    np.testing.assert_array_equal(
        load_policy(run / "policy.json").weights, load_policy(fresh / "policy.json").weights
    )


def test_an_old_run_evaluates_and_plots(tmp_path, capsys):
    run = tmp_path / "old"
    shutil.copytree(OLD, run)
    assert main(["evaluate", str(run), "--steps", "20", "--json"]) == 0
    assert '"policy"' in capsys.readouterr().out
    assert main(["run", "--controller", str(run), "--steps", "20"]) == 0


def test_a_key_added_later_takes_the_value_of_its_world_only_where_missing(tmp_path):
    """Old config.toml files lack the armature key: 0, their world; written keys stay."""
    assert load_config("climb").robot.joint_armature_kgm2 == 0.003
    assert read_config(OLD / "config.toml").robot.joint_armature_kgm2 == 0.0
    overridden = read_config(OLD / "config.toml", ["robot.joint_armature_kgm2=0.01"])
    assert overridden.robot.joint_armature_kgm2 == 0.01
    new = tmp_path / "config.toml"
    text = (OLD / "config.toml").read_text()
    new.write_text(text.replace("[robot]\n", "[robot]\njoint_armature_kgm2 = 0.003\n", 1))
    assert read_config(new).robot.joint_armature_kgm2 == 0.003
