"""benchmarks/harness.py: the benchmarks' one timing harness."""

import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
sys.path.insert(0, str(BENCHMARKS))
import harness  # noqa: E402


def test_the_cases_interleave_and_the_medians_are_per_case():
    order = []
    cases = {name: (lambda name=name: order.append(name) or len(order)) for name in "abc"}
    times = harness.interleaved(cases, 3)
    assert order == list("abcabcabc")
    assert times == {"a": [1, 4, 7], "b": [2, 5, 8], "c": [3, 6, 9]}
    assert harness.medians(times) == {"a": 4, "b": 5, "c": 6}


def test_the_world_is_the_scenario_and_the_command_line_says_what_is_not_default(monkeypatch):
    args = harness.parser("doc", 400, 5).parse_args([])
    assert (args.steps, args.repeats, args.scenario, args.set) == (400, 5, "climb", [])
    monkeypatch.setattr(sys, "argv", ["benchmarks/bench_x.py"])
    assert harness.command(args, "steps", "repeats") == (
        "command: python benchmarks/bench_x.py --steps 400 --repeats 5"
    )
    other = harness.parser("doc", 400).parse_args(
        ["--scenario", "paper", "--set", "episode.steps=30"]
    )
    config = harness.world(other, "robot.imu=true")
    assert config.scenario.name == "paper" and config.episode.steps == 30 and config.robot.imu
    assert harness.command(other, "steps").endswith("--scenario paper --set episode.steps=30")


@pytest.mark.parametrize("script", sorted(p.name for p in BENCHMARKS.glob("bench_*.py")))
def test_every_benchmark_parses_its_options(script):
    done = subprocess.run(
        [sys.executable, str(BENCHMARKS / script), "--help"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
