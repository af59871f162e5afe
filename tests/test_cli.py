"""Smoke tests of the small commands: run, export-xml, config, --help."""

import json
import os
import subprocess
import sys
from pathlib import Path

import mujoco

from helpers import ADAPTIVE
from proleg.shell.cli import main

OLD_POLICY = Path(__file__).parent / "data" / "run_before_task_refactor" / "policy.json"


def test_help_lists_the_commands():
    out = subprocess.run(
        [sys.executable, "-m", "proleg", "--help"], capture_output=True, text=True, check=True
    ).stdout
    for command in ("run", "train", "evaluate", "export-xml", "config"):
        assert command in out


def test_run_json_has_exactly_the_result_keys(capsys):
    assert main(["run", "--controller", "reflex", "--steps", "40", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert list(result) == [
        "reward",
        "speed_ratio",
        "touch_ratio",
        "distance_m",
        "speed_m_per_s",
        "crossed",
        "steps_to_cross",
    ]


def test_run_table_and_bad_input(capsys):
    assert main(["run", "--steps", "20"]) == 0
    out = capsys.readouterr().out
    assert "open-loop" in out and "generator sine, feedback ['offset']" in out
    amplitude = ["--set", "controller.feedback=['offset', 'amplitude']"]
    assert main(["run", "--steps", "5", "--controller", "reflex", *amplitude]) == 0
    assert "feedback ['offset', 'amplitude']" in capsys.readouterr().out
    assert main(["run", "--steps", "0"]) == 2
    assert main(["run", "--scenario", "moon"]) == 2
    assert main(["run", "--controller", "missing.json"]) == 2
    err = capsys.readouterr().err
    assert "--steps must be >= 1" in err and "unknown scenario 'moon'" in err
    assert "missing.json: no such policy file" in err and "Traceback" not in err


def test_export_xml_compiles(tmp_path):
    path = tmp_path / "climb.xml"
    assert main(["export-xml", "--scenario", "climb", "-o", str(path)]) == 0
    model = mujoco.MjModel.from_xml_string(path.read_text())
    assert model.nu == 6 and model.nsensor == 7


def test_the_local_rules_run_from_the_command_line(capsys):
    phase = ["--set", 'controller.generator="phase_oscillator"']
    assert main(["run", "--controller", "tegotae", *phase, "--steps", "30", "--json"]) == 0
    assert main(["run", "--controller", "touch-amplitude", "--steps", "30", "--json"]) == 0
    capsys.readouterr()
    assert main(["run", "--controller", "tegotae", "--steps", "30"]) == 2  # sine has no phase
    assert "phase_oscillator" in capsys.readouterr().err


def test_an_unfinished_run_evaluates_with_its_newest_checkpoint(tmp_path, capsys):
    run = tmp_path / "run"
    short = ["--set", "episode.steps=30", "--set", "reward.flat_steps=30"]
    assert main(["train", *ADAPTIVE, "--quiet", "--out", str(run), "--episodes", "4", *short,
                 "--set", "training.checkpoint_every=2"]) == 0  # fmt: skip
    finished = json.loads((run / "policy.json").read_text())["weights"]
    (run / "policy.json").unlink()  # as after Ctrl-C: checkpoints, no policy.json
    capsys.readouterr()
    assert main(["evaluate", str(run), "--steps", "30", "--json"]) == 0
    captured = capsys.readouterr()
    assert "its checkpoint after episode 4" in captured.err
    assert not (run / "policy.json").exists()  # the run folder is left as it was
    assert main(["export", str(run), "--target", "json", "-o", str(tmp_path / "x")]) == 0
    exported = json.loads(next((tmp_path / "x").glob("*.json")).read_text())
    assert json.dumps(finished)[:40].strip("[") in json.dumps(exported)
    checkpoint = next((run / "checkpoints").glob("*.npz"))
    assert main(["evaluate", str(checkpoint)]) == 2
    assert "a checkpoint, not a policy file" in capsys.readouterr().err
    # the temporary policy file of the checkpoint is removed when the process exits
    temp = tmp_path / "temp"
    temp.mkdir()
    env = {**os.environ, "TMPDIR": str(temp)}
    command = [sys.executable, "-m", "proleg", "run", "--controller", str(run), "--steps", "5"]
    done = subprocess.run(command, env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "its checkpoint after episode 4" in done.stderr
    assert list(temp.iterdir()) == []


def test_export_refuses_targets_beyond_the_servos_range_unless_told(tmp_path, capsys):
    from proleg.control.controller import ControllerConfig
    from proleg.formats.policy_file import PolicyFile, load_policy, save_policy

    old = load_policy(OLD_POLICY)
    wide = tmp_path / "wide.json"
    save_policy(wide, PolicyFile(old.weights, old.policy, ControllerConfig(amplitude_deg=50.0)))
    assert main(["export", str(wide), "--target", "json", "-o", str(tmp_path / "a")]) == 2
    assert "up to 100°" in capsys.readouterr().err
    assert main(["export", str(wide), "--target", "json", "-o", str(tmp_path / "b"),
                 "--max-angle-deg", "120"]) == 0  # fmt: skip


def test_evaluate_refuses_perturbations_of_a_single_episode(capsys):
    assert main(["evaluate", str(OLD_POLICY), "--friction-spread", "0.1", "--steps", "20"]) == 2
    assert "--episodes N" in capsys.readouterr().err
