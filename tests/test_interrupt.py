"""Ctrl-C and SIGTERM at random moments, a second process on a run folder, resume notes.

The children are real ``proleg`` processes, signalled as a user's terminal or a batch
scheduler does. Each child starts with SIGINT and SIGTERM at their default dispositions: a
process started in the background by a non-interactive shell inherits SIGINT ignored, and
Python then never raises KeyboardInterrupt in it.
"""

import csv
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from helpers import ADAPTIVE
from proleg.formats.policy_file import load_policy
from proleg.learning.checkpoint import list_checkpoints, load_checkpoint
from proleg.learning.run_folder import RunFolderLocked, RunLock
from proleg.shell.cli import main

if sys.platform == "win32":  # pragma: no cover
    pytest.skip("POSIX signals", allow_module_level=True)

# ~0.3 s episodes, so that a random moment falls inside an episode almost always
SETTINGS = [
    "--set",
    "episode.steps=400",
    "--set",
    "reward.flat_steps=100",
    "--set",
    "training.checkpoint_every=3",
]


def _default_signals() -> None:
    """The child's signals as in a terminal, even under ``nohup`` (which ignores SIGHUP)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if hasattr(signal, "SIGHUP"):
        signal.signal(signal.SIGHUP, signal.SIG_DFL)


def _start(args: list[str]) -> subprocess.Popen:
    learner = [] if "--resume" in args else ADAPTIVE  # a resumed run keeps its learner
    return subprocess.Popen(
        [sys.executable, "-m", "proleg", "train", "--quiet", *learner, *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_signals,
    )


def _rows(run_dir: Path) -> list[dict]:
    path = run_dir / "metrics.csv"
    if not path.is_file():
        return []
    with open(path) as handle:
        rows = [row for row in csv.DictReader(handle) if row.get("wall_s")]
    for row in rows:
        row.pop("wall_s")
    return rows


def _wait_for_rows(child: subprocess.Popen, run_dir: Path, n: int, limit_s: float = 60) -> None:
    deadline = time.monotonic() + limit_s
    while len(_rows(run_dir)) < n:
        assert child.poll() is None, child.communicate()
        assert time.monotonic() < deadline, "the child trains too slowly"
        time.sleep(0.02)


def _same_run(a: Path, b: Path) -> None:
    assert _rows(a) == _rows(b)
    np.testing.assert_array_equal(
        load_policy(a / "policy.json").weights, load_policy(b / "policy.json").weights
    )


def _interrupt_at_random(
    run: Path, extra: list[str], rng: np.random.Generator, times: int, sig: int
) -> list[str]:
    """Train ``run`` (for ever), stopping it ``times`` times with ``sig``; the children's errs."""
    errors = []
    args = ["--out", str(run), "--episodes", "1000", *SETTINGS, *extra]
    for attempt in range(times):
        child = _start(args if attempt == 0 else ["--resume", str(run)])
        _wait_for_rows(child, run, len(_rows(run)) + 1)
        time.sleep(rng.uniform(0.0, 0.5))  # a random moment, usually inside an episode
        child.send_signal(sig)
        _, err = child.communicate(timeout=60)
        expected = 128 + sig
        assert child.returncode == expected, err
        assert "Traceback" not in err
        assert f"proleg train --resume {run}" in err
        info = json.loads((run / "run.json").read_text())
        assert info["status"] == "interrupted"
        saved = [load_checkpoint(p).episode for p in list_checkpoints(run)]
        assert info["episodes_done"] == max(saved, default=0)
        errors.append(err)
    return errors


def _finish_and_compare(tmp_path: Path, run: Path, extra: list[str]) -> None:
    """Resume ``run`` to a few episodes past its last save; compare with a run that long."""
    saved = json.loads((run / "run.json").read_text())["episodes_done"]
    total = saved + 4  # whole updates of two episodes too
    assert main(["train", "--quiet", "--resume", str(run), "--episodes", str(total)]) == 0
    reference = tmp_path / "reference"
    args = ["--out", str(reference), "--episodes", str(total), *SETTINGS, *extra]
    assert main(["train", *ADAPTIVE, "--quiet", *args]) == 0
    _same_run(run, reference)


@pytest.mark.parametrize(
    ("extra", "times"),
    [
        ([], 5),
        # an update spans two episodes: resume from the last update, with σ adapting
        (
            [
                "--set",
                "policy.exploration='parameter'",
                "--set",
                "policy.antithetic=true",
                "--set",
                "training.episodes_per_update=2",
                "--set",
                "learner.std_learning_rate=0.5",
                "--set",
                "learner.baseline='moving_average'",
            ],
            3,
        ),
    ],
    ids=["paper", "pairs"],
)
def test_sigint_at_random_moments_then_resume_equals_uninterrupted(tmp_path, extra, times):
    run = tmp_path / "run"
    _interrupt_at_random(run, extra, np.random.default_rng(len(extra)), times, signal.SIGINT)
    _finish_and_compare(tmp_path, run, extra)


def test_sigterm_saves_like_ctrl_c(tmp_path, capsys):
    run = tmp_path / "run"
    (err,) = _interrupt_at_random(run, [], np.random.default_rng(7), 1, signal.SIGTERM)
    assert "terminated (SIGTERM)" in err and re.search(r"\d+ episodes? saved", err)
    capsys.readouterr()
    _finish_and_compare(tmp_path, run, [])
    assert "resuming from the checkpoint after episode" in capsys.readouterr().err


def test_a_second_process_on_a_run_folder_is_refused_until_the_first_dies(tmp_path, capsys):
    run = tmp_path / "run"
    child = _start(["--out", str(run), "--episodes", "1000", *SETTINGS])
    try:
        _wait_for_rows(child, run, 1)
        before = (run / "metrics.csv").read_text()
        assert main(["train", "--resume", str(run)]) == 2
        err = capsys.readouterr().err
        assert f"in use by process {child.pid}" in err and "Traceback" not in err
        assert main(["train", *ADAPTIVE, "--out", str(run)]) == 2  # a new run on top: refused too
        assert f"in use by process {child.pid}" in capsys.readouterr().err
        assert (run / "metrics.csv").read_text().startswith(before)  # untouched by them
    finally:
        child.kill()  # kill -9: no chance to clean up
        child.communicate()
    with RunLock(run) as lock:  # the dead process's lock does not block
        assert lock.held


def test_run_lock_in_one_process(tmp_path):
    first = RunLock(tmp_path / "run")
    with pytest.raises(RunFolderLocked, match=f"process {os.getpid()}"):
        RunLock(tmp_path / "run")
    first.release()
    with RunLock(tmp_path / "run"):
        pass


TINY = [
    "--episodes",
    "6",
    "--set",
    "episode.steps=40",
    "--set",
    "reward.flat_steps=100",
    "--set",
    "training.checkpoint_every=2",
]


def _stop_after(run: Path, episode: int) -> None:
    """A run interrupted after ``episode`` episodes (metrics and checkpoints as then)."""
    assert main(["train", *ADAPTIVE, "--quiet", "--out", str(run), *TINY]) == 0
    for path in list_checkpoints(run):
        if load_checkpoint(path).episode > episode:
            path.unlink()
    rows = (run / "metrics.csv").read_text().splitlines()[: episode + 1]
    (run / "metrics.csv").write_text("\n".join(rows) + "\n")
    info = json.loads((run / "run.json").read_text())
    info.update(status="interrupted", episodes_done=episode)
    (run / "run.json").write_text(json.dumps(info))
    (run / "policy.json").unlink()


def test_resume_without_metrics_reruns_the_lost_episodes(tmp_path, capsys):
    reference = tmp_path / "reference"
    assert main(["train", *ADAPTIVE, "--quiet", "--out", str(reference), *TINY]) == 0
    run = tmp_path / "run"
    _stop_after(run, 4)
    lines = (run / "metrics.csv").read_text().splitlines()
    (run / "metrics.csv").write_text("\n".join(lines[:3]) + "\n")  # episodes 1-2 left
    capsys.readouterr()
    assert main(["train", "--quiet", "--resume", str(run)]) == 0
    err = capsys.readouterr().err
    assert "metrics.csv holds episodes 1-2, not the 4" in err
    assert "resuming from the checkpoint after episode 2 of 6" in err
    _same_run(run, reference)
    (run / "metrics.csv").unlink()  # all of it gone: start over, and say so
    info = json.loads((run / "run.json").read_text())
    info.update(status="interrupted")
    (run / "run.json").write_text(json.dumps(info))
    assert main(["train", "--quiet", "--resume", str(run)]) == 0
    err = capsys.readouterr().err
    assert "holds no episode" in err and "training starts over from episode 0" in err
    _same_run(run, reference)


def test_resume_says_when_there_is_no_checkpoint_yet(tmp_path, capsys):
    run = tmp_path / "run"
    _stop_after(run, 1)  # checkpoint_every 2: none yet
    capsys.readouterr()
    assert main(["train", "--quiet", "--resume", str(run)]) == 0
    assert "no checkpoint yet: training starts from episode 0 of 6" in capsys.readouterr().err


SWEEP = """
[sweep]
name = "interrupted"
seeds = [0, 1]

[set]
"episode.steps" = 400
"reward.flat_steps" = 100
"training.episodes" = 8
"training.checkpoint_every" = 3
"learner.kind" = "reinforce"   # one episode an update: interrupts fall between updates
"""


def test_sweep_sigint_at_random_moments_then_rerun_equals_uninterrupted(tmp_path):
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(SWEEP)
    reference, out = tmp_path / "reference", tmp_path / "out"
    command = [sys.executable, "-m", "proleg", "sweep", str(sweep), "--quiet", "--no-evaluate"]
    assert main(command[3:] + ["--out", str(reference)]) == 0
    rng = np.random.default_rng(3)
    run = out / "base" / "climb__0"
    for _ in range(3):
        child = subprocess.Popen(
            [*command, "--out", str(out)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            preexec_fn=_default_signals,
        )
        _wait_for_rows(child, run, len(_rows(run)) + 1)
        time.sleep(rng.uniform(0.0, 0.5))
        child.send_signal(signal.SIGINT)
        _, err = child.communicate(timeout=60)
        assert child.returncode == 130, err
        assert "interrupted; continue with: proleg sweep" in err and "Traceback" not in err
        statuses = json.loads((out / "sweep.json").read_text())["cells"]["base"]["seeds"]
        assert {entry["status"] for entry in statuses.values()} == {"interrupted"}
    assert main(command[3:] + ["--out", str(out)]) == 0
    for seed in (0, 1):
        _same_run(out / "base" / f"climb__{seed}", reference / "base" / f"climb__{seed}")


def test_a_second_sweep_on_one_output_folder_is_refused(tmp_path, capsys):
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(SWEEP)
    out = tmp_path / "out"
    with RunLock(out):
        assert main(["sweep", str(sweep), "--quiet", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{out}: in use by process {os.getpid()}" in err and "Traceback" not in err
    assert not (out / "sweep.json").exists()


def test_a_checkpoint_folder_that_cannot_be_written_fails_in_one_line(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    (run / "checkpoints").write_text("a file where the checkpoint folder goes")
    assert main(["train", *ADAPTIVE, "--quiet", "--out", str(run), *TINY]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert f"cannot write or read {run / 'checkpoints'}" in err
    info = json.loads((run / "run.json").read_text())
    assert info["status"] == "failed" and info["episodes_done"] == 0  # none saved


def test_sighup_saves_like_ctrl_c_and_resume_says_what_runs_again(tmp_path, capsys):
    run = tmp_path / "run"
    (err,) = _interrupt_at_random(run, [], np.random.default_rng(5), 1, signal.SIGHUP)
    assert "terminated (SIGHUP)" in err
    info = json.loads((run / "run.json").read_text())
    logged = len(_rows(run))
    capsys.readouterr()
    _finish_and_compare(tmp_path, run, [])
    note = capsys.readouterr().err
    saved = info["episodes_done"]
    assert logged >= saved
    if not saved:  # no checkpoint yet: no "after it"
        assert "logged after it" not in note
        if logged > 1:
            assert f"(the logged episodes 1-{logged} run again)" in note
        elif logged == 1:
            assert "(the logged episode 1 runs again)" in note
    elif logged > saved + 1:  # usually: the interrupt comes after the last checkpoint
        assert f"(episodes {saved + 1}-{logged}, logged after it, run again)" in note
    elif logged == saved + 1:
        assert f"(episode {logged}, logged after it, runs again)" in note
    else:
        assert "logged after it" not in note


def test_resume_names_the_logged_episodes_that_run_again(tmp_path, capsys):
    run = tmp_path / "run"
    _stop_after(run, 5)  # checkpoint_every 2: the checkpoint after 4, 5 rows logged
    for path in list_checkpoints(run):
        if load_checkpoint(path).episode > 4:
            path.unlink()
    capsys.readouterr()
    assert main(["train", "--quiet", "--resume", str(run)]) == 0
    assert (
        "resuming from the checkpoint after episode 4 of 6 (episode 5, logged after it, runs "
        "again)" in capsys.readouterr().err
    )


def test_train_option_conflicts_are_refused(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["train", *ADAPTIVE, "--quiet", "--out", str(run), *TINY]) == 0
    for argv, needle in (
        (
            ["train", *ADAPTIVE, "--seed", "1", "--seeds", "0-1"],
            "give --seed N or --seeds LIST, not both",
        ),
        (["train", "--resume", str(run), "--out", str(tmp_path / "x")], "give no --out"),
        (["train", "--resume", str(run), str(run)], "given more than once"),
        (["train", "--resume", str(tmp_path / "nothing")], "no such folder"),
    ):
        assert main(argv) == 2
        assert needle in capsys.readouterr().err
