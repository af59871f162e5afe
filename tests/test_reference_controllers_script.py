"""scripts/reference_controllers.py: one row per setting and controller, repeated --set."""

import csv
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "reference_controllers.py"


def _run(*args: str) -> subprocess.CompletedProcess:
    command = [sys.executable, str(SCRIPT), "--scenario", "climb", *args]
    return subprocess.run(command, capture_output=True, text=True, timeout=120)


def test_repeated_set_runs_every_combination_and_writes_each_key(tmp_path):
    out = tmp_path / "rows.csv"
    settings = ["--set", "episode.steps=20", "--set", "robot.pad_adhesion_per_contact_n=0,2"]
    options = ["--controllers", "open-loop,reflex", "--episodes", "2", "--csv", str(out)]
    done = _run(*settings, *options)
    assert done.returncode == 0, done.stderr
    rows = list(csv.DictReader(open(out)))
    assert [(r["robot.pad_adhesion_per_contact_n"], r["controller"]) for r in rows] == [
        ("0", "open-loop"), ("0", "reflex"), ("2", "open-loop"), ("2", "reflex"),
    ]  # fmt: skip
    assert {r["episode.steps"] for r in rows} == {"20"}
    assert all(r["crossing_rate"] == "0.00" and float(r["median_distance_m"]) < 0.2 for r in rows)


def test_a_set_without_a_value_or_given_twice_is_a_usage_error():
    done = _run("--set", "episode.steps")
    assert done.returncode == 2
    assert "expected KEY=V1,V2" in done.stderr
    assert "Traceback" not in done.stderr
    twice = _run("--set", "episode.steps=20", "--set", "episode.steps=30")
    assert twice.returncode == 2 and "given twice" in twice.stderr
