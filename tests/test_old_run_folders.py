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

from proleg.control.policy_file import load_policy
from proleg.shell.cli import main

OLD = Path(__file__).parent / "data" / "run_before_task_refactor"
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
    fresh = tmp_path / "fresh"
    args = ["--episodes", "4", *SETTINGS, "--set", "training.checkpoint_every=1"]
    assert main(["train", "--quiet", "--out", str(fresh), *args]) == 0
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
