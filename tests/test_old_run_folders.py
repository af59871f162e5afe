"""Run folders written before the Task / layers refactor still load, resume and evaluate.

``tests/data/run_before_task_refactor`` was trained by commit 6226c02 (before ``world/task.py``,
``control/learner.py`` and ``proleg/envs`` existed) with

    proleg train --out RUN --episodes 2 --set episode.steps=100 --set reward.flat_steps=100 \
        --set training.checkpoint_every=1

Its ``config.toml`` and the controller section of its ``policy.json`` are as that commit
wrote them (the format under test: keys added since are missing). Its numbers
(``metrics.csv``, ``checkpoints/``, the policy's weights, and v0 and the versions in
``run.json``) were recorded anew under the lock (issue 25: MuJoCo 4.2.0, and
eq. 1's phase reduced mod T, which changed their last bits) by

    python tests/test_old_run_folders.py --record

which trains the same two episodes with this code and writes only those files. Under the
recorded numpy and MuJoCo the resumed run equals a fresh one bit for bit; under others the
commands say in one line that they are not bit-identical to the recorded run.
"""

import csv
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from proleg.config import load_config, read_config
from proleg.formats.policy_file import load_policy
from proleg.learning.run_folder import DECIDING_PACKAGES, versions
from proleg.shell.cli import main

OLD = Path(__file__).parent / "data" / "run_before_task_refactor"
EXAMPLES = Path(__file__).parents[1] / "examples"
SETTINGS = ["--set", "episode.steps=100", "--set", "reward.flat_steps=100"]
#: What this code trains to reproduce the old run (its world and its learner, then).
FRESH = [
    *SETTINGS,
    "--set",
    "training.checkpoint_every=1",
    "--config",
    str(EXAMPLES / "world_v1.toml"),
    # its learner: the paper's, the default then (std_min 0.01, unused with σ fixed)
    "--learner",
    "reinforce",
    "--set",
    "learner.std_min=0.01",
]
#: ``.ci/run`` sets it in the locked environment, where the exact check must run.
REQUIRE_EXACT = os.environ.get("PROLEG_REQUIRE_GOLDEN") == "1"
DRIFT = "not bit-identical to the recorded run"


def _recorded_versions(run: Path) -> dict[str, str]:
    recorded = json.loads((run / "run.json").read_text())["versions"]
    return {name: recorded[name] for name in DECIDING_PACKAGES}


def _this_versions() -> dict[str, str]:
    return {name: versions()[name] for name in DECIDING_PACKAGES}


def _rows(run: Path) -> list[dict]:
    with open(run / "metrics.csv") as handle:
        rows = list(csv.DictReader(handle))
    for row in rows:
        row.pop("wall_s")
    return rows


def test_an_old_run_extends_as_if_trained_by_this_code(tmp_path, capsys):
    if _recorded_versions(OLD) != _this_versions():
        message = (
            f"{OLD.name} was recorded under {_recorded_versions(OLD)}, this is "
            f"{_this_versions()}: results may differ in the last bits; record anew with "
            f"python {Path(__file__).name} --record"
        )
        if REQUIRE_EXACT:
            pytest.fail(f"PROLEG_REQUIRE_GOLDEN=1: {message}")
        pytest.skip(message)
    run = tmp_path / "old"
    shutil.copytree(OLD, run)
    assert main(["train", "--quiet", "--resume", str(run), "--episodes", "4"]) == 0
    assert DRIFT not in capsys.readouterr().err  # the recorded versions: no note
    # the old run resumes in its own world (no servo armature: issue 11 added the key)
    assert read_config(run / "config.toml").robot.joint_armature_kgm2 == 0.0
    fresh = tmp_path / "fresh"
    assert main(["train", "--quiet", "--out", str(fresh), "--episodes", "4", *FRESH]) == 0
    assert read_config(run / "config.toml") == read_config(fresh / "config.toml")
    assert _rows(run) == _rows(fresh)
    np.testing.assert_array_equal(
        load_policy(run / "policy.json").weights, load_policy(fresh / "policy.json").weights
    )


def _other_versions(run: Path) -> None:
    """Make ``run`` look recorded under another MuJoCo."""
    document = json.loads((run / "run.json").read_text())
    document["versions"]["mujoco"] = "3.9.9"
    (run / "run.json").write_text(json.dumps(document, indent=1) + "\n")


def test_a_run_of_other_versions_resumes_evaluates_runs_and_plots_with_one_note(tmp_path, capsys):
    run = tmp_path / "old"
    shutil.copytree(OLD, run)
    _other_versions(run)
    commands = {
        "train": ["train", "--quiet", "--resume", str(run), "--episodes", "3"],
        "evaluate": ["evaluate", str(run), "--steps", "20"],
        "run": ["run", "--controller", str(run), "--steps", "20"],
        "plot": ["plot", str(run), "--steps", "20", "-o", str(tmp_path / "figures")],
    }
    for name, command in commands.items():
        assert main(command) == 0, name
        notes = [line for line in capsys.readouterr().err.splitlines() if DRIFT in line]
        assert len(notes) == 1, (name, notes)
        assert notes[0].startswith(f"proleg {name}: note: ") and "mujoco 3.9.9" in notes[0]
        assert f"mujoco {versions()['mujoco']}" in notes[0]
    assert len(_rows(run)) == 3  # it went on


def test_a_run_of_these_versions_gets_no_note(tmp_path, capsys):
    run = tmp_path / "old"
    shutil.copytree(OLD, run)
    document = json.loads((run / "run.json").read_text())
    document["versions"].update(_this_versions())
    (run / "run.json").write_text(json.dumps(document, indent=1) + "\n")
    assert main(["evaluate", str(run), "--steps", "20"]) == 0
    assert main(["train", "--quiet", "--resume", str(run), "--episodes", "3"]) == 0
    assert DRIFT not in capsys.readouterr().err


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


def record() -> None:
    """Write the old run's numbers as this code computes them (config.toml is kept)."""
    with tempfile.TemporaryDirectory() as folder:
        fresh = Path(folder) / "fresh"
        assert main(["train", "--quiet", "--out", str(fresh), "--episodes", "2", *FRESH]) == 0
        shutil.copy2(fresh / "metrics.csv", OLD / "metrics.csv")
        policy = json.loads((OLD / "policy.json").read_text())  # its format, new weights
        policy["weights"] = json.loads((fresh / "policy.json").read_text())["weights"]
        (OLD / "policy.json").write_text(json.dumps(policy, indent=1) + "\n")
        shutil.rmtree(OLD / "checkpoints")
        shutil.copytree(fresh / "checkpoints", OLD / "checkpoints")
        old = json.loads((OLD / "run.json").read_text())
        new = json.loads((fresh / "run.json").read_text())
        old["flat_speed_m_per_s"] = new["flat_speed_m_per_s"]
        old["versions"] = new["versions"]
        (OLD / "run.json").write_text(json.dumps(old, indent=1) + "\n")
    print(f"wrote the numbers of {OLD} under {_this_versions()}")


if __name__ == "__main__":
    if sys.argv[1:] != ["--record"]:
        sys.exit(f"usage: python {Path(__file__).name} --record")
    record()
