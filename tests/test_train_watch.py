"""``proleg train --watch``: the update's candidates in MuJoCo Studio while it trains.

Watching reads the lanes' poses and writes nothing the training reads: the run folder of
``train --watch`` is the one of ``train`` bit for bit (but the wall times). The trainer
tells its ``watch`` callback each round's worlds; the display copies the ones it shows.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from helpers import metrics_without_wall_time, refused
from proleg.shell.cli import main

TINY = ["--episodes", "16", "--set", "episode.steps=60", "--set", "reward.flat_steps=40"]


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_train_watch_is_bit_identical_to_train(tmp_path: Path) -> None:
    pytest.importorskip("mujoco.studio", reason="MuJoCo Studio (mujoco >= 4.2) is not installed")
    plain, watched = tmp_path / "plain", tmp_path / "watched"
    assert main(["train", *TINY, "--out", str(plain), "--quiet"]) == 0
    port = _free_port()
    done = subprocess.run(
        [sys.executable, "-m", "proleg", "train", *TINY, "--out", str(watched), "--quiet",
         "--watch", "--port", str(port)],
        capture_output=True, text=True, timeout=300,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[0] == (
        f"proleg train --watch (seed 0's worlds): open http://localhost:{port}/ "
        "(this machine only; Ctrl-C to quit)"
    )
    assert metrics_without_wall_time(watched) == metrics_without_wall_time(plain)
    assert (watched / "policy.json").read_bytes() == (plain / "policy.json").read_bytes()
    assert len(metrics_without_wall_time(plain)) == 16


def test_the_watch_is_told_each_round_and_reads_the_lanes_poses(tmp_path: Path) -> None:
    from proleg.config import load_config
    from proleg.learning.trainer import Trainer

    config = load_config(
        overrides=["training.episodes=16", "episode.steps=60", "reward.flat_steps=40"]
    )
    trainer = Trainer.create(config, [3], [tmp_path / "run"], nthread=2)
    views = []
    trainer.watch = views.append
    trainer.train()
    assert [v.first_episode for v in views] == [1, 9]
    assert {(v.members, v.learner, v.total) for v in views} == {(8, "ars", 16)}
    assert views[0].seeds == (3,) * 8
    shown = np.zeros((8, trainer.runner.simulation.model.nq))
    views[-1].copy_poses(shown)  # the last round's worlds, where they ended
    for rows, lane in trainer.runner.lanes:
        for b in range(rows.start, rows.stop):
            np.testing.assert_array_equal(shown[b], lane.simulation.get_data(b - rows.start).qpos)
    start = trainer.runner.simulation.model.qpos0
    assert not np.allclose(shown, start)  # the robots moved: live poses, not the start
    first_two = np.zeros((2, len(start)))
    views[-1].copy_poses(first_two)  # fewer worlds shown than run: the first ones
    np.testing.assert_array_equal(first_two, shown[:2])


def test_watch_options_without_watch_and_a_port_in_use_are_one_line(capsys, tmp_path) -> None:
    pytest.importorskip("mujoco.studio", reason="MuJoCo Studio (mujoco >= 4.2) is not installed")
    out = tmp_path / "run"
    refused(capsys, ["train", *TINY, "--out", str(out), "--port", "8000"], "add --watch")
    refused(capsys, ["train", *TINY, "--out", str(out), "--host", "h"], "add --watch")
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        line = refused(
            capsys, ["train", *TINY, "--out", str(out), "--watch", "--port", str(port)], "in use"
        )
    assert line == (
        f"proleg train: error: port {port} is in use on 127.0.0.1; choose another with --port"
    )
    assert not out.exists()  # refused before any work
