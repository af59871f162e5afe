"""scripts/train_ppo.py: PPO from stable-baselines3 on the Gymnasium env (an optional extra)."""

import csv
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).parents[1] / "scripts" / "train_ppo.py"


def _train_ppo(out: Path, episodes: int) -> subprocess.CompletedProcess:
    """``train_ppo.py`` for ``episodes`` episodes of 100 steps into ``out``; it must succeed."""
    done = subprocess.run(
        [
            sys.executable,
            str(SCRIPT),
            "--episodes",
            str(episodes),
            "--steps",
            "100",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    return done


def test_ppo_trains_logs_every_episode_and_saves_its_model(tmp_path):
    pytest.importorskip("stable_baselines3", reason='the sb3 extra: pip install "proleg[sb3]"')
    out = tmp_path / "ppo"
    done = _train_ppo(out, episodes=2)
    with open(out / "metrics.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert [row["episode"] for row in rows] == ["1", "2"]
    assert all(0.0 < float(row["reward"]) < 2.0 for row in rows)
    assert (out / "ppo.zip").stat().st_size > 0
    assert "deterministic episode: reward" in done.stderr


def test_a_ppo_model_runs_over_perturbed_worlds_the_nominal_first(tmp_path):
    pytest.importorskip("stable_baselines3", reason='the sb3 extra: pip install "proleg[sb3]"')
    out = tmp_path / "ppo"
    trained = _train_ppo(out, episodes=1)
    table = tmp_path / "worlds.csv"
    evaluate = Path(__file__).parents[1] / "scripts" / "ppo_perturbed.py"
    done = subprocess.run(
        [sys.executable, str(evaluate), str(out), "--episodes", "3", "--csv", str(table)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    with open(table) as handle:
        rows = list(csv.DictReader(handle))
    assert [row["world"] for row in rows] == ["0", "1", "2"]
    assert float(rows[0]["start_shift_m"]) == 0.0 and float(rows[1]["start_shift_m"]) != 0.0
    nominal = trained.stderr.split("deterministic episode: reward ")[1].split(",")[0]
    assert f"{float(rows[0]['reward']):.3f}" == nominal  # the script's own final episode
    assert f"{out}: crosses " in done.stderr
    missing = subprocess.run(
        [sys.executable, str(evaluate), str(tmp_path)], capture_output=True, text=True
    )
    assert missing.returncode == 2 and "no ppo.zip" in missing.stderr
