"""Crossing as a probability: evaluation over perturbed worlds (issue 11, item 5)."""

import json

import numpy as np
import pytest

from helpers import ADAPTIVE
from proleg.config import load_config
from proleg.shell.cli import main
from proleg.world import episode
from proleg.world.perturbation import PerturbationRanges, perturbed_worlds
from proleg.world.simulation import SimulationDiverged

TINY = ["--set", "episode.steps=30", "--set", "reward.flat_steps=40"]


def test_worlds_are_nominal_first_within_their_ranges_and_the_same_for_a_seed():
    robot = load_config("climb").robot
    ranges = PerturbationRanges(0.1, 0.2, 0.1, 0.002)
    worlds = perturbed_worlds(robot, ranges, 30, np.random.default_rng(4))
    assert worlds[0].robot == robot and worlds[0].start_shift_m == 0.0
    frictions = [w.robot.friction for w in worlds[1:]]
    assert all(0.6 * 0.8 <= f <= 0.6 * 1.2 for f in frictions) and len(set(frictions)) == 29
    assert all(abs(w.start_shift_m) <= 0.1 for w in worlds)
    assert all(0.003 <= w.robot.joint_armature_kgm2 <= 0.005 for w in worlds)  # 3e-3 + [0, 2e-3]
    assert all(0.135 <= w.robot.segment_mass_kg <= 0.165 for w in worlds)
    again = perturbed_worlds(robot, ranges, 30, np.random.default_rng(4))
    assert again == worlds
    other = perturbed_worlds(robot, ranges, 30, np.random.default_rng(5))
    assert other != worlds


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("perturb") / "run"
    assert (
        main(["train", *ADAPTIVE, "--quiet", "--out", str(folder), "--episodes", "1", *TINY]) == 0
    )
    return folder


def _evaluate(run, capsys, *extra):
    argv = ["evaluate", str(run), "--episodes", "3", "--json", *TINY, *extra]
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_evaluate_reports_each_perturbed_world_deterministically(run, capsys):
    spread = ["--friction-spread", "0.3", "--mass-spread", "0.2", "--armature-max", "0.001"]
    first = _evaluate(run, capsys, *spread)
    assert first == _evaluate(run, capsys, *spread)
    frictions = [w["friction"] for w in first["worlds"]]
    assert frictions[0] == 0.6 and len(set(frictions)) == 3
    assert all(len(v) == 3 for v in first["controllers"].values())
    plain = _evaluate(run, capsys)
    assert "worlds" not in plain  # start shifts only: the batch as before
    assert plain["controllers"]["open-loop"][0] == first["controllers"]["open-loop"][0]


def test_a_diverging_world_is_counted_not_fatal(run, capsys, monkeypatch):
    """The three controllers of a world run side by side; when that diverges, each runs
    again alone, and only the one that diverges (here the second world's open loop) is
    counted as diverged."""
    real_lanes, real_run = episode.EpisodeRunner.run_lanes, episode.EpisodeRunner.run
    calls = {"lanes": 0, "alone": 0}

    def lanes_or_diverge(self, *args, **kwargs):
        calls["lanes"] += 1
        if calls["lanes"] == 2:  # the second world
            raise SimulationDiverged("MuJoCo warning in world 1")
        return real_lanes(self, *args, **kwargs)

    def run_or_diverge(self, *args, **kwargs):
        calls["alone"] += 1
        if calls["alone"] == 2:  # the second world's open loop, alone
            raise SimulationDiverged("MuJoCo warning in world 0")
        return real_run(self, *args, **kwargs)

    monkeypatch.setattr(episode.EpisodeRunner, "run_lanes", lanes_or_diverge)
    monkeypatch.setattr(episode.EpisodeRunner, "run", run_or_diverge)
    argv = ["evaluate", str(run), "--episodes", "3", *TINY, "--friction-spread", "0.3"]
    assert main(argv) == 0
    table = capsys.readouterr().out
    assert "diverged" in table
    open_loop = next(line for line in table.splitlines() if "open-loop" in line)
    assert open_loop.rstrip(" │").endswith("1")
    policy = next(line for line in table.splitlines() if line.lstrip("│ ").startswith("policy"))
    assert policy.rstrip(" │").endswith("0")
    assert calls == {"lanes": 3, "alone": 3}


@pytest.mark.parametrize(
    ("option", "value"),
    [
        ("--friction-spread", "-0.1"),
        ("--friction-spread", "nan"),
        ("--mass-spread", "0.95"),
        ("--armature-max", "inf"),
        ("--armature-max", "-1"),
    ],
)
def test_bad_ranges_are_one_line_naming_the_option(run, capsys, option, value):
    assert main(["evaluate", str(run), "--episodes", "2", *TINY, option, value]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"proleg evaluate: error: {option} must be")


def _load_perturbed_study():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "scripts" / "perturbed_study.py"
    spec = importlib.util.spec_from_file_location("perturbed_study", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_script_and_evaluate_count_a_diverged_world_the_same_way(
    run, capsys, monkeypatch, tmp_path
):
    """In the second world every batch diverges and, alone, only the open loop does: both
    ``proleg evaluate`` and ``scripts/perturbed_study.py`` (``learning.studies``) count that
    world as diverged for the open loop only, and as run for the policy and the reflex."""
    from proleg.control.feedback import OpenLoop

    spread = ["--friction-spread", "0.3", "--mass-spread", "0.1", "--armature-max", "0.001"]
    ranges = PerturbationRanges(0.1, 0.3, 0.1, 0.001)
    robot = load_config("climb").robot  # the run's (--scenario climb's defaults)
    doomed = perturbed_worlds(robot, ranges, 3, np.random.default_rng(0))[1].robot
    real_lanes, real_run = episode.EpisodeRunner.run_lanes, episode.EpisodeRunner.run

    def lanes_or_diverge(self, *args, **kwargs):
        if self.config.robot == doomed:
            raise SimulationDiverged("MuJoCo warning in world 0")
        return real_lanes(self, *args, **kwargs)

    def run_or_diverge(self, controller, *args, **kwargs):
        if self.config.robot == doomed and isinstance(controller.feedback, OpenLoop):
            raise SimulationDiverged("MuJoCo warning in world 0")
        return real_run(self, controller, *args, **kwargs)

    monkeypatch.setattr(episode.EpisodeRunner, "run_lanes", lanes_or_diverge)
    monkeypatch.setattr(episode.EpisodeRunner, "run", run_or_diverge)
    evaluated = _evaluate(run, capsys, "--jitter", "0.1", *spread)["controllers"]
    by_cli = {name: [r is None for r in results] for name, results in evaluated.items()}
    assert by_cli == {
        "policy": [False, False, False],
        "open-loop": [False, True, False],
        "reflex": [False, False, False],
    }
    out = tmp_path / "perturbed.csv"
    argv = ["perturbed_study.py", str(run), "--episodes", "3", "--references", "--csv", str(out)]
    monkeypatch.setattr("sys.argv", [*argv, "--jitter", "0.1", *spread])
    _load_perturbed_study().main()
    import csv

    rows = list(csv.DictReader(open(out)))
    by_script = {
        name: [r["diverged"] == "True" for r in rows if r["controller"] == name]
        for name in (str(run), "open-loop", "reflex")
    }
    assert by_script == {
        str(run): by_cli["policy"],
        "open-loop": by_cli["open-loop"],
        "reflex": by_cli["reflex"],
    }
    reflex = [r["reward"] for r in rows if r["controller"] == "reflex"]
    assert reflex == [f"{r['reward']:.4f}" for r in evaluated["reflex"]]  # the same worlds


def test_perturbed_is_the_standard_set_in_20_worlds(run, capsys):
    """``evaluate --perturbed``: STANDARD_PERTURBATION (the script's defaults), 20 worlds."""
    from proleg.world.perturbation import STANDARD_EPISODES, STANDARD_PERTURBATION

    assert STANDARD_PERTURBATION == PerturbationRanges(0.1, 0.1, 0.1, 0.003)
    spelled = ["--friction-spread", "0.1", "--mass-spread", "0.1", "--armature-max", "0.003"]
    assert _evaluate(run, capsys, "--perturbed") == _evaluate(run, capsys, *spelled)
    argv = ["evaluate", str(run), "--perturbed", "--json", *TINY]
    assert main(argv) == 0
    worlds = json.loads(capsys.readouterr().out)["worlds"]
    assert len(worlds) == STANDARD_EPISODES == 20
    friction = load_config("climb").robot.friction
    assert max(abs(w["friction"] / friction - 1) for w in worlds) > 0.05
    both = _evaluate(run, capsys, "--perturbed", "--friction-spread", "0")
    assert {w["friction"] for w in both["worlds"]} == {friction}  # a given option wins
