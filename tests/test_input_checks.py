"""Bad inputs of issue 25: each is one line on standard error, exit status 2, nothing written.

Checked as in ``test_misuse.py``: ``main`` returns 2 and standard error holds exactly one
line, ``proleg <command>: error: ...``, naming the input.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from helpers import refused as _refused
from proleg.config import load_config, scenario_names
from proleg.shell.cli import main


def test_too_many_seeds_says_so_with_the_limit(capsys, tmp_path):
    line = _refused(capsys, ["train", "--seeds", "0-1000", "--out", str(tmp_path / "x")])
    assert "at most 1000 seeds" in line and "got 1001" in line, line
    assert "expected e.g." not in line
    line = _refused(capsys, ["train", "--seeds", "0-999,2000-2999"], "at most 1000 seeds")
    assert "got 2000" in line
    _refused(capsys, ["train", "--seeds", "0-x"], "--seeds '0-x'", "expected e.g. 0-9")
    assert not (tmp_path / "x").exists()


def test_an_unknown_key_of_another_section_points_there(capsys):
    line = _refused(capsys, ["config", "--show", "--set", "terrain.friction=0"])
    assert "unknown key 'terrain.friction'" in line and "did you mean robot.friction?" in line
    show = ["config", "--show", "--set"]
    _refused(capsys, [*show, "physics.steps=3"], "did you mean episode.steps?")
    _refused(capsys, [*show, "robot.kind=x"], "terrain.kind or learner.kind")
    # a near name of the same section is still suggested as before
    _refused(capsys, [*show, "terrain.heigth_m=0"], "did you mean 'height_m'")


@pytest.mark.parametrize(
    ("override", "needle"),
    [
        ("terrain.height_m=1e300", "terrain.height_m must be in [0, 100] m"),
        ("terrain.width_m=1e6", "terrain.width_m must be in (0, 100] m"),
        ("terrain.step_height_m=1e4", "terrain.step_height_m"),
        ("terrain.piece_length_m=1e300", "terrain.piece_length_m must be <= 200 m"),
        ("robot.segment_length_m=1e9", "robot.segment_length_m must be in (0, 100] m"),
        ("robot.gap_m=1e9", "robot.gap_m"),
        ("robot.segment_mass_kg=1e300", "robot.segment_mass_kg must be in (0, 1000] kg"),
        ("robot.pad_mass_kg=1e5", "robot.pad_mass_kg"),
        ("robot.servo_force_limit_nm=1e300", "robot.servo_force_limit_nm"),
        ("robot.servo_kp_nm_per_rad=1e300", "robot.servo_kp_nm_per_rad"),
        ("robot.servo_kv_nms_per_rad=1e300", "robot.servo_kv_nms_per_rad"),
        ("robot.servo_timeconst_s=1e9", "robot.servo_timeconst_s"),
        ("robot.friction=1e300", "robot.friction must be in (0, 10]"),
        ("robot.pad_adhesion_per_contact_n=1e300", "robot.pad_adhesion_per_contact_n"),
        ("robot.joint_armature_kgm2=1e300", "robot.joint_armature_kgm2"),
        ("robot.joint_damping_nms_per_rad=1e300", "robot.joint_damping_nms_per_rad"),
        ("robot.joint_frictionloss_nm=1e300", "robot.joint_frictionloss_nm"),
        ("physics.control_step_s=5000", "physics.control_step_s must be in (0, 1] s"),
        ("physics.contact_timeconst_s=1e300", "physics.contact_timeconst_s"),
        ("physics.gravity_m_per_s2=-1e300", "physics.gravity_m_per_s2 must be in [-1000, 1000]"),
        ("episode.head_x_m=1e300", "episode.head_x_m must be in [-200, 200] m"),
        ("episode.success_x_m=1e300", "episode.success_x_m"),
        ("controller.touch_threshold_n=1e300", "controller.touch_threshold_n"),
        ("controller.period_steps=100000000", "controller.period_steps"),
        ("controller.tau_steps=1e300", "controller.tau_steps"),
        ("controller.phase_difference_deg=1e300", "controller.phase_difference_deg"),
        ("controller.filter_k=1000000", "controller.filter_k"),
        ("imu.accel_noise_std_m_per_s2=1e300", "imu.accel_noise_std_m_per_s2"),
        ("imu.gyro_bias_std_rad_per_s=1e300", "imu.gyro_bias_std_rad_per_s"),
        ("imu.filter_time_constant_s=1e300", "imu.filter_time_constant_s"),
    ],
)
def test_absurd_physical_values_are_refused_naming_key_and_range(capsys, override, needle):
    line = _refused(capsys, ["config", "--show", "--set", override], needle)
    assert f"--set {override}" in line and ("must be in" in line or "<=" in line)


def test_the_physical_bounds_themselves_still_load():
    config = load_config(
        overrides=[
            "terrain.height_m=100",
            "robot.segment_mass_kg=1000",
            "robot.friction=10",
            "physics.gravity_m_per_s2=-1000",
            "controller.touch_threshold_n=1e5",
        ]
    )
    assert config.terrain.height_m == 100 and config.robot.friction == 10
    for name in scenario_names():  # and every shipped scenario (examples: test_examples.py)
        load_config(name)


def _tiny_sweep(folder: Path) -> Path:
    """A sweep file of one cell and one seed: 8 ARS episodes of 20 steps."""
    path = folder / "tiny.toml"
    path.write_text(
        '[sweep]\nname = "tiny"\nseeds = "0"\n[set]\n"training.episodes" = 8\n'
        '"episode.steps" = 20\n"reward.flat_steps" = 20\n'
    )
    return path


def test_sweep_out_that_cannot_be_its_folder_is_refused_before_the_banner(tmp_path, capsys):
    sweep = str(_tiny_sweep(tmp_path))
    a_file = tmp_path / "afile"
    a_file.write_text("mine\n")
    for out, needle in (
        (a_file, "cannot create sweep folder"),
        (Path("/proc/x"), "cannot create sweep folder"),
        (a_file / "sub", "cannot create sweep folder"),
    ):
        _refused(capsys, ["sweep", sweep, "--out", str(out)], needle, str(out))
    notes = tmp_path / "notes"
    notes.mkdir()
    (notes / "notes.txt").write_text("mine")
    _refused(capsys, ["sweep", sweep, "--out", str(notes)], "other files in it (notes.txt)")
    run = tmp_path / "run"
    run.mkdir()
    (run / "run.json").write_text("{}")
    (run / "config.toml").write_text("")
    _refused(capsys, ["sweep", sweep, "--out", str(run)], f"--out {run}: a run folder")
    assert a_file.read_text() == "mine\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile", "notes", "run", "tiny.toml"]
    assert sorted(p.name for p in notes.iterdir()) == ["notes.txt"]
    assert sorted(p.name for p in run.iterdir()) == ["config.toml", "run.json"]


def test_an_empty_output_path_is_refused_not_taken_for_the_default(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # where ./runs, climb.mp4, ... would go
    sweep = str(_tiny_sweep(tmp_path))
    for argv, option in (
        (["train", "--out", "", "--learner", "adaptive", "--episodes", "1"], "--out"),
        (["train", "--seeds", "0-1", "--out", ""], "--out"),
        (["sweep", sweep, "--out", ""], "--out"),
        (["render", "open-loop", "-o", "", "--steps", "2"], "-o"),
        (["export-xml", "-o", ""], "-o"),
    ):
        _refused(capsys, argv, f"{option} '': an empty path")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tiny.toml"]


def test_evaluate_of_a_run_folder_without_config_names_it(tmp_path, capsys):
    import numpy as np

    from proleg.control import PolicyConfig
    from proleg.formats.policy_file import PolicyFile, save_policy

    run = tmp_path / "run"
    run.mkdir()
    save_policy(run / "policy.json", PolicyFile(np.zeros((7, 6)), PolicyConfig()))
    for command in (["evaluate", str(run)], ["run", "--controller", str(run)]):
        line = _refused(capsys, [*command, "--steps", "2"], f"{run}: no config.toml")
        assert str(run / "policy.json") in line  # what to give for the policy alone
    # the policy file alone is evaluated (on the default world, here 2 steps)
    assert main(["evaluate", str(run / "policy.json"), "--steps", "2", "--json"]) == 0
    empty = tmp_path / "empty"
    empty.mkdir()
    _refused(capsys, ["evaluate", str(empty)], f"{empty}: not a proleg run folder (no config.toml)")


def test_evaluate_of_a_sweep_folder_names_a_run_folder_in_it(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["sweep", str(_tiny_sweep(tmp_path)), "--out", str(out), "--quiet"]) == 0
    capsys.readouterr()
    run = out / "base" / "climb__0"
    for target in (out, out / "base"):
        line = _refused(capsys, ["evaluate", str(target)], "not a run folder", f"e.g. {run}")
        assert "train --resume" not in line
    _refused(capsys, ["plot", str(out)], f"e.g. {run}")
    assert main(["evaluate", str(run), "--steps", "2", "--json"]) == 0  # the suggestion works


def test_evaluate_jitter_of_one_episode_is_refused(tmp_path, capsys):
    import numpy as np

    from proleg.control import PolicyConfig
    from proleg.formats.policy_file import PolicyFile, save_policy

    policy = str(save_policy(tmp_path / "p.json", PolicyFile(np.zeros((7, 6)), PolicyConfig())))
    for argv in ([policy, "--jitter", "0.5"], [policy, "--jitter", "0.1", "--episodes", "1"]):
        _refused(
            capsys,
            ["evaluate", *argv, "--steps", "2"],
            "--jitter shifts the starts of the episodes after the first",
            "--episodes N with N >= 2",
        )
    _refused(capsys, ["evaluate", policy, "--jitter", "nan"], "--jitter must be in 0..1.0")
    fast = ["--steps", "2", "--json", "--set", "reward.flat_steps=20"]
    assert main(["evaluate", policy, *fast]) == 0  # the default jitter, one episode: fine
    assert main(["evaluate", policy, "--jitter", "0", *fast]) == 0  # no shift asked
    assert main(["evaluate", policy, "--jitter", "0.5", "--episodes", "2", *fast]) == 0


def test_view_checks_its_target_before_the_display(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    nope = str(tmp_path / "NOPE")
    line = _refused(capsys, ["view", nope], f"{nope}: not a run folder, a policy file")
    assert "desktop" not in line and "DISPLAY" not in line
    # then the port (without a desktop, the web viewer's)
    _refused(capsys, ["view", "open-loop", "--steps", "1", "--port", "0"], "--port must be in")
