"""Smoke tests of the small commands: run, export-xml, config, --help."""

import json
import subprocess
import sys

import mujoco

from proleg.shell.cli import main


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
    assert "open-loop" in capsys.readouterr().out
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
