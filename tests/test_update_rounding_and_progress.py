"""Issue 25: ``--episodes`` rounded up to whole updates, and a live progress that fits.

1. ``proleg train --episodes 10`` with ARS (8 episodes an update) runs 16 and says so in
   one line; ``--set training.episodes=10``, a ``--config`` file and ``--resume RUN
   --episodes N`` round alike; the run folder records what ran. A sweep file refuses a
   non-multiple in one line that names one (its cells share one budget).
2. The live display fits 80 columns without cutting the episode count or the times, and
   its time left comes from the trainer's own wall time per episode (episodes reported 8
   at once, an update longer than rich's 30 s speed window), not from rich's estimate.
"""

from __future__ import annotations

import io
import json
import re

import pytest

import proleg.shell.progress as progress_module
from helpers import ADAPTIVE
from proleg.learning.run_folder import read_metrics
from proleg.learning.sweep import SweepError, load_sweep
from proleg.learning.trainer import EpisodeReport
from proleg.shell.cli import main
from proleg.world.reward import EpisodeResult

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


# -- 2. the live progress -------------------------------------------------------------------
class _Clock:
    """A fake monotonic clock: at ``now``, a microsecond later at each reading (as a real
    one moves on between the reports of one update)."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        self.now += 1e-6
        return self.now


def _console(monkeypatch, width: int, terminal: bool = True):
    """The display's console: ``width`` columns, recorded, on ``clock``."""
    clock = _Clock()
    console = progress_module.Console(
        width=width,
        record=True,
        force_terminal=terminal,
        file=io.StringIO(),
        get_time=clock,
        color_system=None,
    )
    monkeypatch.setattr(progress_module, "Console", lambda *args, **kwargs: console)
    return console, clock


def _report(episode: int, total: int, elapsed_s: float, start: int = 0) -> EpisodeReport:
    result = EpisodeResult(0.812, 0.9, 0.5, 0.1, 0.01, False, None)
    return EpisodeReport(episode, total, [result], elapsed_s, episode - start)


def _train(display, clock: _Clock, total: int, updates: int, update_s: float) -> None:
    """``updates`` updates of 8 episodes, each ``update_s`` long, reported 8 at once."""
    for update in range(updates):
        clock.now = (update + 1) * update_s
        for k in range(8):
            display.update(_report(update * 8 + k + 1, total, clock.now))


def _last_line(console) -> str:
    """The display's line as it was left when it stopped (the frames of a one-line live
    display follow each other on one line of the recording: the last one from its
    "episode")."""
    text = console.export_text()
    assert "episode " in text, repr(text)
    return "episode " + text.rsplit("episode ", 1)[1].rstrip("\n")


def _seconds(clock_text: str) -> int:
    hours, minutes, seconds = (int(part) for part in clock_text.split(":"))
    return hours * 3600 + minutes * 60 + seconds


def _left_s(line: str) -> int:
    """The time left the line shows: h:mm:ss after the word "left" (rich's columns before
    the fix: ``0:00:24 left 0:00:01``), else before it (``0:00:24, 0:03:36 left``)."""
    found = re.search(r"left (\d+:\d\d:\d\d)", line) or re.search(r"(\d+:\d\d:\d\d) left", line)
    assert found, line
    return _seconds(found.group(1))


@pytest.mark.parametrize(("updates", "update_s", "left_s"), [(1, 24, 216), (3, 40, 280)])
def test_time_left_is_the_trainers_wall_time_per_episode(monkeypatch, updates, update_s, left_s):
    # 10 updates of 8 episodes; an update of 40 s is longer than rich's 30 s speed window
    console, clock = _console(monkeypatch, 120)
    with progress_module.TrainingProgress(80) as display:
        _train(display, clock, 80, updates, update_s)
    line = _last_line(console)  # (export_text empties the recording: read it once)
    assert abs(_left_s(line) - left_s) <= 1, line


@pytest.mark.parametrize("width", [80, 60])
def test_the_line_fits_the_terminal_with_whole_counts_and_times(monkeypatch, width):
    console, clock = _console(monkeypatch, width)
    with progress_module.TrainingProgress(1000) as display:
        _train(display, clock, 1000, 1, 24)
    line = _last_line(console)
    assert len(line) <= width, line
    assert "8/1000" in line and "0:00:24" in line, line
    assert abs(_left_s(line) - 992 * 3) <= 1, line
    assert "…" not in line, line


def test_a_batch_log_line_says_the_time_left_from_the_first_report_of_an_update(
    monkeypatch, capsys
):
    _console(monkeypatch, 80, terminal=False)
    with progress_module.TrainingProgress(80, per_update=8) as display:
        _train(display, _Clock(), 80, 1, 24)
    first = capsys.readouterr().err.splitlines()[0]
    assert first.startswith("episode 1/80 ") and first.endswith("  3.6 min left"), first


def test_time_left_estimator():
    left = progress_module.TimeLeft(per_update=8)
    assert left.seconds() is None  # nothing done yet: no estimate
    left.update(_report(1, 80, 24.0))  # the first report of an update: all 8 are done
    assert left.seconds() == pytest.approx(216)
    for k in range(2, 9):
        left.update(_report(k, 80, 24.0))
    assert left.seconds() == pytest.approx(216)
    assert left.seconds(since_s=10) == pytest.approx(206)  # counts down between updates
    assert left.seconds(since_s=1000) == 0
    resumed = progress_module.TimeLeft(per_update=8)  # resumed after 40: this process only
    resumed.update(_report(48, 80, 30.0, start=40))
    assert resumed.seconds() == pytest.approx(30 / 8 * 32)
