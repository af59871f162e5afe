"""scripts/reward_landscape.py: the reward along w = s w*, checked at its two ends."""

import csv
import json
import subprocess
import sys
from pathlib import Path

from helpers import ADAPTIVE
from proleg.shell.cli import main

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "reward_landscape.py"
TINY = ["--set", "episode.steps=40", "--set", "reward.flat_steps=40"]


def test_s_zero_is_the_open_loop_and_s_one_the_trained_policy(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["train", *ADAPTIVE, "--episodes", "2", "--quiet", "--out", str(run), *TINY]) == 0
    out = tmp_path / "landscape.csv"
    command = [sys.executable, str(SCRIPT), str(run), "--scales", "0,1", "--csv", str(out)]
    subprocess.run(command, capture_output=True, text=True, timeout=120, check=True)
    rows = list(csv.DictReader(out.open()))
    assert [float(row["scale"]) for row in rows] == [0.0, 1.0]
    capsys.readouterr()
    assert main(["run", "--json", *TINY]) == 0  # the open loop, on the run's scenario
    open_loop = json.loads(capsys.readouterr().out)
    assert float(rows[0]["reward"]) == round(open_loop["reward"], 4)
    assert main(["run", "--controller", str(run), "--json"]) == 0  # the deterministic policy
    policy = json.loads(capsys.readouterr().out)
    assert float(rows[1]["reward"]) == round(policy["reward"], 4)
    assert rows[0]["reward"] != rows[1]["reward"]


def test_bad_scales_are_one_line(tmp_path):
    command = [sys.executable, str(SCRIPT), str(tmp_path), "--scales", "1:0:0.1"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert "needs STEP > 0 and STOP >= START" in done.stderr


def test_runs_on_different_terrains_are_refused(tmp_path):
    climb, flat = tmp_path / "climb", tmp_path / "flat"
    assert main(["train", *ADAPTIVE, "--episodes", "1", "--quiet", "--out", str(climb), *TINY]) == 0
    args = [
        "train",
        *ADAPTIVE,
        "--scenario",
        "flat",
        "--episodes",
        "1",
        "--quiet",
        "--out",
        str(flat),
    ]
    assert main([*args, *TINY]) == 0
    command = [sys.executable, str(SCRIPT), str(climb), str(flat), "--scales", "0,1"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert "different terrains" in done.stderr
