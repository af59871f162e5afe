"""Issue 25: ``--episodes`` rounded up to whole updates.

1. ``proleg train --episodes 10`` with ARS (8 episodes an update) runs 16 and says so in
   one line; ``--set training.episodes=10``, a ``--config`` file and ``--resume RUN
   --episodes N`` round alike; the run folder records what ran. A sweep file refuses a
   non-multiple in one line that names one (its cells share one budget).
"""

from __future__ import annotations

import json
import re

import pytest

from helpers import ADAPTIVE
from proleg.learning.run_folder import read_metrics
from proleg.learning.sweep import SweepError, load_sweep
from proleg.shell.cli import main

TINY = ["--set", "episode.steps=20", "--set", "reward.flat_steps=20"]
ROUNDED = "proleg train: --episodes 10 rounded up to 16: ARS updates every 8 episodes"


def _episodes_run(run) -> tuple[int, int, int]:
    """(training.episodes of config.toml, run.json's episodes_done, rows of metrics.csv)."""
    config = (run / "config.toml").read_text()
    episodes = int(re.search(r"^episodes = (\d+)$", config, re.MULTILINE).group(1))
    done = json.loads((run / "run.json").read_text())["episodes_done"]
    return episodes, done, len(read_metrics(run / "metrics.csv"))


# -- 1. --episodes rounded up to whole updates ------------------------------------------------
def test_episodes_10_run_16_with_ars_and_say_so_in_one_line(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["train", "--episodes", "10", *TINY, "--out", str(run), "--quiet"]) == 0
    assert capsys.readouterr().err.splitlines() == [ROUNDED]
    assert _episodes_run(run) == (16, 16, 16)


def test_set_and_config_file_round_as_episodes_does(tmp_path, capsys):
    run = tmp_path / "set"
    argv = ["train", "--set", "training.episodes=10", *TINY, "--out", str(run), "--quiet"]
    assert main(argv) == 0
    assert capsys.readouterr().err.splitlines() == [
        "proleg train: --set training.episodes=10 rounded up to 16: ARS updates every 8 episodes"
    ]
    assert _episodes_run(run) == (16, 16, 16)
    config = tmp_path / "ten.toml"
    config.write_text("[training]\nepisodes = 10\n")
    run = tmp_path / "file"
    argv = ["train", "--config", str(config), *TINY, "--out", str(run), "--quiet"]
    assert main(argv) == 0
    assert capsys.readouterr().err.splitlines() == [
        f"proleg train: training.episodes = 10 ({config}) rounded up to 16: "
        "ARS updates every 8 episodes"
    ]
    assert _episodes_run(run) == (16, 16, 16)


def test_resume_with_episodes_rounds_alike(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["train", "--episodes", "8", *TINY, "--out", str(run), "--quiet"]) == 0
    assert capsys.readouterr().err == ""
    assert main(["train", "--resume", str(run), "--episodes", "10", "--quiet"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err[0] == ROUNDED, err
    assert "traceback" not in "\n".join(err).lower()
    assert _episodes_run(run) == (16, 16, 16)
    # fewer than done: refused in one line that says what the number was rounded to
    assert main(["train", "--resume", str(run), "--episodes", "3", "--quiet"]) == 2
    assert capsys.readouterr().err.splitlines() == [
        f"proleg train: error: {run}: 16 episodes are done already, more than "
        "training.episodes = 8 (--episodes 3 rounded up to 8: ARS updates every 8 episodes)"
    ]


def test_other_learners_round_to_their_own_updates_or_not_at_all(tmp_path, capsys):
    run = tmp_path / "pgpe"
    argv = ["train", "--learner", "pgpe", "--episodes", "5", *TINY, "--out", str(run), "--quiet"]
    assert main(argv) == 0
    assert capsys.readouterr().err.splitlines() == [
        "proleg train: --episodes 5 rounded up to 8: PGPE updates every 8 episodes"
    ]
    assert _episodes_run(run) == (8, 8, 8)
    run = tmp_path / "adaptive"  # one episode an update: any number runs as it is
    argv = ["train", *ADAPTIVE, "--episodes", "3", *TINY, "--out", str(run), "--quiet"]
    assert main(argv) == 0
    assert capsys.readouterr().err == ""
    assert _episodes_run(run) == (3, 3, 3)


def test_help_and_config_show_say_what_train_runs(capsys):
    assert main(["train", "--help"]) == 0
    assert "rounded up" in " ".join(capsys.readouterr().out.split())
    assert main(["config", "--show", "--set", "training.episodes=10"]) == 0
    captured = capsys.readouterr()
    assert re.search(r"^episodes = 16$", captured.out, re.MULTILINE)
    assert captured.err.splitlines() == [
        "proleg config: --set training.episodes=10 rounded up to 16: ARS updates every 8 episodes"
    ]


def test_a_sweep_file_refuses_a_non_multiple_naming_one(tmp_path):
    sweep = tmp_path / "ten.toml"
    sweep.write_text('[sweep]\nseeds = "0"\n[set]\n"training.episodes" = 10\n')
    with pytest.raises(SweepError) as refused:
        load_sweep(sweep)
    message = str(refused.value)
    assert "'training.episodes' = 10" in message and "multiple" in message
    assert "e.g. 16" in message and "\n" not in message
