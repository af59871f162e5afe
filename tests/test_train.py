"""Training: run folders, checkpoints, resume = uninterrupted, lockstep seeds, CLI smoke."""

import csv
import json

import numpy as np
import pytest

from helpers import ADAPTIVE
from proleg.config import load_config
from proleg.formats.policy_file import load_policy
from proleg.learning.checkpoint import CheckpointError, list_checkpoints, load_checkpoint
from proleg.learning.trainer import Trainer
from proleg.shell.cli import main

TINY = [
    "training.episodes=6",
    "episode.steps=40",
    "training.checkpoint_every=2",
    "reward.flat_steps=100",
]


def _config(*extra):
    """The adaptive learner (one episode an update) on TINY, then ``extra``."""
    return load_config("climb", overrides=TINY + list(extra), learner="adaptive")


def _metrics(run_dir):
    with open(run_dir / "metrics.csv") as handle:
        rows = list(csv.DictReader(handle))
    for row in rows:
        row.pop("wall_s")
    return rows


def _weights(run_dir):
    return load_policy(run_dir / "policy.json").weights


def _train(config, seeds, dirs, stop_at=None):
    trainer = Trainer.create(config, seeds, dirs)

    def progress(report):
        if stop_at is not None and report.episode == stop_at:
            raise KeyboardInterrupt

    try:
        trainer.train(progress)
    except KeyboardInterrupt:
        return False
    return True


def test_run_folder_contents(tmp_path):
    run = tmp_path / "run"
    _train(_config(), [0], [run])
    assert {p.name for p in run.iterdir()} >= {
        "config.toml",
        "metrics.csv",
        "policy.json",
        "run.json",
        "checkpoints",
    }
    rows = _metrics(run)
    assert [int(r["episode"]) for r in rows] == [1, 2, 3, 4, 5, 6]
    info = json.loads((run / "run.json").read_text())
    assert info["status"] == "finished" and info["episodes_done"] == 6
    assert set(info["versions"]) >= {"python", "numpy", "mujoco"}
    assert [p.name for p in list_checkpoints(run)] == [
        "episode_000002.npz",
        "episode_000004.npz",
        "episode_000006.npz",
    ]
    assert not np.array_equal(_weights(run), load_checkpoint(list_checkpoints(run)[0]).weights)


@pytest.mark.parametrize("stop_at", [3, 4])
def test_resume_after_interrupt_equals_uninterrupted(tmp_path, stop_at):
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    assert _train(_config(), [0], [whole])
    assert not _train(_config(), [0], [cut], stop_at=stop_at)
    assert json.loads((cut / "run.json").read_text())["status"] == "interrupted"
    Trainer.resume([cut]).train()
    assert _metrics(cut) == _metrics(whole)
    np.testing.assert_array_equal(_weights(cut), _weights(whole))


ANTITHETIC_PAIRS = [
    "policy.exploration=parameter",
    "policy.exploration_std=0.5",
    "policy.antithetic=true",
    "policy.inputs=loss_of_touch",
    "training.episodes_per_update=2",
    "learner.baseline=moving_average",
    "learner.std_learning_rate=0.5",
]


def test_resume_with_adaptive_exploration_equals_uninterrupted(tmp_path):
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    assert _train(_config(*ANTITHETIC_PAIRS, "episode.steps=120"), [0], [whole])
    assert not _train(_config(*ANTITHETIC_PAIRS, "episode.steps=120"), [0], [cut], stop_at=3)
    Trainer.resume([cut]).train()
    assert _metrics(cut) == _metrics(whole)
    np.testing.assert_array_equal(_weights(cut), _weights(whole))
    stds = [float(row["exploration_std"]) for row in _metrics(whole)]
    assert stds[0] == stds[1] == 0.5  # one +/- pair under the first σ
    assert stds[2] != 0.5 and stds[2] == stds[3]  # σ adapted at the update
    final = load_checkpoint(list_checkpoints(whole)[-1]).exploration_std
    assert final.shape == (7, 6) and not np.all(final == 0.5)


def test_resume_after_crash_and_corrupt_checkpoint(tmp_path):
    whole, crash = tmp_path / "whole", tmp_path / "crash"
    _train(_config(), [0], [whole])
    _train(_config(), [0], [crash], stop_at=5)  # checkpoint at 4 and the interrupt's at 5
    newest = list_checkpoints(crash)[-1]
    newest.write_bytes(newest.read_bytes()[:100])  # a crash mid-write: truncated
    with pytest.raises(CheckpointError, match=newest.name):
        load_checkpoint(newest)
    warnings = []
    trainer = Trainer.resume([crash], warn=warnings.append)
    assert trainer.episode == 4 and newest.name in warnings[0]
    trainer.train()
    assert _metrics(crash) == _metrics(whole)
    np.testing.assert_array_equal(_weights(crash), _weights(whole))


def test_lockstep_seeds_equal_single_seed_runs(tmp_path):
    _train(_config(), [0, 1], [tmp_path / "b0", tmp_path / "b1"])
    _train(_config("training.seed=1"), [1], [tmp_path / "s1"])
    assert _metrics(tmp_path / "b1") == _metrics(tmp_path / "s1")
    np.testing.assert_array_equal(_weights(tmp_path / "b1"), _weights(tmp_path / "s1"))
    assert _metrics(tmp_path / "b0") != _metrics(tmp_path / "b1")


def test_episodes_per_update_averages(tmp_path):
    run = tmp_path / "run"
    _train(_config("training.episodes_per_update=2"), [0], [run])
    assert len(_metrics(run)) == 6


def test_train_and_evaluate_commands(tmp_path, capsys):
    run = tmp_path / "cli"
    args = ["train", *ADAPTIVE, "--episodes", "2", "--out", str(run), "--quiet"]
    for item in TINY[1:]:
        args += ["--set", item]
    assert main(args) == 0
    assert main(args) == 2  # the folder is a run already: refused, not overwritten
    capsys.readouterr()
    assert main(["evaluate", str(run), "--json", "--steps", "30"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["controllers"]) == {"policy", "open-loop", "reflex"}
    assert main(["evaluate", str(tmp_path / "nothing")]) == 2
    assert main(["train", "--resume", str(tmp_path)]) == 2
    assert main(["train", *ADAPTIVE, "--seeds", "3-1"]) == 2


def test_resume_with_more_episodes_extends_a_finished_run(tmp_path, capsys):
    whole, short = tmp_path / "whole", tmp_path / "short"
    _train(_config(), [0], [whole])
    _train(_config("training.episodes=4"), [0], [short])
    assert main(["train", "--resume", str(short), "--episodes", "6", "--quiet"]) == 0
    assert _metrics(short) == _metrics(whole)
    np.testing.assert_array_equal(_weights(short), _weights(whole))
    assert main(["train", "--resume", str(short), "--episodes", "3", "--quiet"]) == 2
    assert "6 episodes are done already" in capsys.readouterr().err
