"""Feedback targets (issue 13, item 2): the high level's outputs drive offset, amplitude,
phase difference and phase (``controller.feedback``), each through its own adapter."""

import json

import numpy as np
import pytest

from helpers import HeldFeedback, metrics_without_wall_time
from proleg.config import load_config
from proleg.control import Controller, ControllerConfig, GaussianPolicy, PolicyConfig
from proleg.control.feedback import OpenLoop, TouchReflex
from proleg.formats.policy_file import PolicyFile, PolicyFileError, load_policy, save_policy
from proleg.learning.checkpoint import list_checkpoints, load_checkpoint
from proleg.shell.cli import main

J, PADS = 6, 7  # joints, pads (= modules)


def _run(config, feedback, steps, force=None):
    controller = Controller(config, J, PADS, feedback, batch_size=1)
    controller.reset()
    force = np.ones((1, PADS)) if force is None else force
    return controller, np.stack([controller.step(force)[0] for _ in range(steps)])


def _sine(config, t, shift=None):
    """Eq. 1's oscillation at step t, (J,), its phases shifted by ``shift`` (J,)."""
    i = np.arange(1, J + 1)
    phase = 2 * np.pi * t / config.period_steps + i * np.deg2rad(config.phase_difference_deg)
    return np.deg2rad(config.amplitude_deg) * np.sin(phase + (0 if shift is None else shift))


# -- the paper's default ---------------------------------------------------------------------
def test_the_default_is_the_paper_offset_and_resting_targets_change_no_bit():
    """["offset"] is the default; under ["offset", "amplitude", "phase_difference"] a high
    level whose extra blocks are 0 gives the paper's targets bit for bit, and the reflex
    (J outputs) drives the offset with the other targets at rest."""
    assert ControllerConfig().feedback == ("offset",)
    assert ControllerConfig().is_paper_feedback
    rng = np.random.default_rng(0)
    force = rng.uniform(0, 2, (200, 1, PADS))
    lam = rng.uniform(-1, 1, (1, J))
    paper = Controller(ControllerConfig(), J, PADS, HeldFeedback(lam))
    wide_config = ControllerConfig(feedback=["offset", "amplitude", "phase_difference"])
    wide = Controller(
        wide_config, J, PADS, HeldFeedback(np.concatenate([lam, 0 * lam, 0 * lam], 1))
    )
    reflex_paper = Controller(ControllerConfig(), J, PADS, TouchReflex(J))
    reflex_wide = Controller(ControllerConfig(feedback=["amplitude", "offset"]), J, PADS,
                             TouchReflex(J))  # fmt: skip
    for controllers in ((paper, wide), (reflex_paper, reflex_wide)):
        for c in controllers:
            c.reset()
        for f in force:
            a, b = (c.step(f) for c in controllers)
            np.testing.assert_array_equal(a, b)
    assert wide.last.targets["amplitude"].shape == (1, J) and paper.last.targets is None


def test_the_reflex_episode_is_the_same_with_a_resting_amplitude_target():
    from proleg.world.episode import EpisodeRunner

    results = []
    for extra in ([], ["controller.feedback=['offset', 'amplitude']"]):
        short = ["episode.steps=80", "reward.flat_steps=60", *extra]
        config = load_config("climb", overrides=short)
        runner = EpisodeRunner(config)
        results.append(runner.run(runner.controller(TouchReflex(J)))[0][0].as_dict())
    assert results[0] == results[1]


# -- amplitude ---------------------------------------------------------------------------------
def test_a_held_amplitude_input_settles_at_a_times_one_plus_kappa():
    """λ^A = 1 held: u_t = 1 - (1 - g)^(t+1) (the adapter's exact step, g = 1 - e^(-1/τ)),
    φ_t = A (1 + κ_A u_t) sin(...); after 200 steps the amplitude is A (1 + κ_A)."""
    config = ControllerConfig(feedback=["amplitude"], amplitude_gain=0.4, amplitude_tau_steps=3)
    _, target = _run(config, HeldFeedback(np.ones((1, J))), 200)
    g = -np.expm1(-1 / 3)
    t = np.arange(200)
    u = 1 - (1 - g) ** (t + 1)
    expected = np.stack([_sine(config, k) for k in t]) * (1 + 0.4 * u)[:, None]
    np.testing.assert_allclose(target, expected, rtol=0, atol=1e-12)
    plain = np.stack([_sine(config, k) for k in t[-20:]])
    seen = np.abs(plain) > 0.05
    ratio = target[-20:][seen] / plain[seen]  # the amplitude over A, settled
    np.testing.assert_allclose(ratio, 1.4, rtol=1e-12)


def test_an_amplitude_input_scales_every_generator():
    for generator in ("phase_oscillator", "hopf", "matsuoka"):
        plain = ControllerConfig(generator=generator)
        scaled = ControllerConfig(generator=generator, feedback=["amplitude"], amplitude_gain=1)
        _, a = _run(plain, HeldFeedback(np.zeros((1, J))), 120)
        _, b = _run(scaled, HeldFeedback(-np.ones((1, J))), 120)  # u → -1: 1 + κ u → 0
        assert np.abs(b[-20:]).max() < 1e-6 * np.abs(a[-20:]).max() + 1e-9


# -- phase difference ------------------------------------------------------------------------
def test_phase_difference_shifts_the_sine_neighbour_lags_as_written():
    """Lag between joints i and i+1 = θ + κ_θ u_i (i = 1..J-1): ψ_i = κ_θ Σ_(k<i) u_k."""
    config = ControllerConfig(feedback=["phase_difference"], phase_difference_gain_deg=30)
    lam = np.array([[1.0, -1.0, 0.5, 0.0, -0.5, 0.7]])
    _, target = _run(config, HeldFeedback(lam), 150)
    g = -np.expm1(-1 / config.phase_difference_tau_steps)
    for t in (0, 7, 149):
        u = lam[0] * (1 - (1 - g) ** (t + 1))
        psi = np.concatenate([[0.0], np.cumsum(np.deg2rad(30) * u[:-1])])
        np.testing.assert_allclose(target[t], _sine(config, t, psi), atol=1e-12)


@pytest.mark.parametrize("generator", ["phase_oscillator", "hopf"])
def test_phase_difference_relocks_the_chains_at_the_shifted_lags(generator):
    config = ControllerConfig(generator=generator, feedback=["phase_difference"])
    lam = np.array([[1.0, -1.0, 0.5, 0.0, -0.5, 0.7]])
    controller, _ = _run(config, HeldFeedback(lam), 400)
    state = controller.generator.state[0]
    lag = np.diff(state) if generator == "phase_oscillator" else np.angle(state[1:] / state[:-1])
    expected = np.deg2rad(120 + 30 * lam[0, :-1])  # the adapter has settled (τ = 5)
    np.testing.assert_allclose(np.mod(lag, 2 * np.pi), expected, atol=1e-6)


# -- phase (frequency) -----------------------------------------------------------------------
@pytest.mark.parametrize("generator", ["phase_oscillator", "hopf", "matsuoka"])
def test_phase_input_scales_each_oscillators_frequency(generator):
    """λ^φ = c held on every joint: the period becomes T / (1 + κ_φ c)."""
    config = ControllerConfig(generator=generator, feedback=["phase"], phase_gain=0.5)
    c = 0.5
    _, target = _run(config, HeldFeedback(np.full((1, J), c)), 400)
    signal = target[100:, 0]
    up = np.flatnonzero((signal[:-1] < 0) & (signal[1:] >= 0))
    # interpolated upward zero crossings of joint 1
    cross = up + signal[up] / (signal[up] - signal[up + 1])
    period = np.mean(np.diff(cross))
    assert period == pytest.approx(20 / (1 + 0.5 * c), rel=2e-3)


# -- bad combinations and keys: one line, exit 2 -------------------------------------------
@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["controller.feedback=['phase']"], "has no phase of its own"),
        (
            ["controller.generator='matsuoka'", "controller.feedback=['phase_difference']"],
            "has no coupling between joints",
        ),
        (["controller.feedback=['offset', 'offset']"], "distinct targets"),
        (["controller.feedback=['speed']"], "controller.feedback[0] must be one of"),
        (["controller.feedback=[]"], "at least one"),
        (["controller.amplitude_gain=1.5"], "controller.amplitude_gain must be in [0, 1]"),
        (["controller.phase_gain=1.0"], "controller.phase_gain must be in [0, 1)"),
        (["controller.phase_tau_steps=0"], "controller.phase_tau_steps must be > 0"),
        (["controller.feedback=['amplitude']"], "TouchReflex drives the offset"),
        (["controller.feedback=offset"], "a list of one: ['offset']"),
        (["controller.feedback=[offset,amplitude]"], "its strings need quotes"),
    ],
)
def test_bad_combinations_are_one_line_exit_2(overrides, message, capsys):
    sets = [a for o in overrides for a in ("--set", o)]
    assert main(["run", "--controller", "reflex", "--steps", "5", *sets]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_a_high_level_of_the_wrong_width_is_refused():
    with pytest.raises(ValueError, match="expected 18"):
        Controller(ControllerConfig(feedback=["offset", "amplitude", "phase_difference"]), J,
                   PADS, OpenLoop(2 * J))  # fmt: skip


@pytest.mark.parametrize(
    ("feedback", "targets"),
    [
        (TouchReflex(J), ["amplitude"]),  # the same width: it would drive the amplitude
        (TouchReflex(J), ["amplitude", "phase_difference"]),
        (OpenLoop(J), ["amplitude", "phase_difference"]),
    ],
)
def test_a_reference_that_drives_the_offset_needs_it_listed(feedback, targets):
    with pytest.raises(ValueError, match=r"must list 'offset', got \['amplitude'"):
        Controller(ControllerConfig(feedback=targets), J, PADS, feedback)
    Controller(ControllerConfig(feedback=["offset", *targets]), J, PADS, feedback)
    Controller(ControllerConfig(feedback=["amplitude"]), J, PADS, OpenLoop(J))  # λ = 0: nominal


def test_evaluate_runs_the_references_with_the_offset_put_first():
    from proleg.shell.commands import _settings_by_controller

    settings = _settings_by_controller(ControllerConfig(feedback=["amplitude"]))
    assert settings["policy"].feedback == ("amplitude",)
    assert settings["reflex"].feedback == settings["open-loop"].feedback == ("offset", "amplitude")
    paper = ControllerConfig()
    assert all(s is paper for s in _settings_by_controller(paper).values())


def test_config_show_names_the_keys(capsys):
    assert main(["config", "--show", "--set", "controller.feedback=['offset', 'amplitude']"]) == 0
    out = capsys.readouterr().out
    assert 'feedback = [\n    "offset",\n    "amplitude",\n]' in out
    assert "amplitude_gain = 0.5" in out and "phase_tau_steps = 5.0" in out


# -- the wider network: training, resume, policy files, export ---------------------------------
SHORT = [
    "--set", "episode.steps=60",
    "--set", "reward.flat_steps=60",
    "--set", "training.checkpoint_every=4",
    "--set", "controller.feedback=['offset', 'amplitude']",
]  # fmt: skip


_rows = metrics_without_wall_time


@pytest.mark.parametrize("kind", ["reinforce", "pgpe"])
def test_training_with_two_targets_checkpoints_and_resumes_bit_for_bit(tmp_path, kind):
    full, cut = tmp_path / "full", tmp_path / "cut"
    population = ["--set", "learner.population=4"] if kind != "reinforce" else []
    args = ["train", "--quiet", "--learner", kind, *SHORT, *population]
    assert main([*args, "--episodes", "8", "--seed", "3", "--out", str(full)]) == 0
    rows = _rows(full)
    assert [int(r["episode"]) for r in rows] == list(range(1, 9))
    assert [load_checkpoint(p).episode for p in list_checkpoints(full)] == [4, 8]
    policy = load_policy(full / "policy.json")
    assert policy.weights.shape == (PADS, 2 * J) and policy.controller.feedback[1] == "amplitude"
    assert main([*args, "--episodes", "4", "--seed", "3", "--out", str(cut)]) == 0
    assert main(["train", "--quiet", "--resume", str(cut), "--episodes", "8"]) == 0
    assert _rows(cut) == rows
    assert (cut / "policy.json").read_text() == (full / "policy.json").read_text()
    # the policy runs, records its 2J outputs, and is refused by the export (exit 2)
    assert main(["run", "--controller", str(full / "policy.json"), "--steps", "20"]) == 0
    from proleg.world.episode import EpisodeRunner, make_feedback

    runner = EpisodeRunner(load_config("climb", overrides=["reward.flat_steps=60"]))
    feedback, trained_with = make_feedback(str(full / "policy.json"), J, 1)
    recording = runner.run(runner.controller(feedback, trained_with), steps=20, record=True)[1]
    assert recording.sensory_input.shape == (1, 20, 2 * J)
    assert recording.offset_rad.shape == (1, 20, J)
    assert main(["export", str(full / "policy.json"), "--target", "json",
                 "-o", str(tmp_path / "p.json")]) == 2  # fmt: skip


def test_the_export_refuses_other_targets_in_one_line(tmp_path, capsys):
    from proleg.export.model import ExportRefused, export_model

    controller = ControllerConfig(feedback=["offset", "amplitude"])
    with pytest.raises(ExportRefused, match=r"^controller.feedback = .* is not covered"):
        export_model(PolicyFile(np.zeros((PADS, 2 * J)), controller=controller))
    path = save_policy(
        tmp_path / "p.json", PolicyFile(np.zeros((PADS, 2 * J)), controller=controller)
    )
    assert main(["export", str(path), "--target", "json", "-o", str(tmp_path / "out.json")]) == 2
    err = capsys.readouterr().err
    assert "controller.feedback" in err and len(err.strip().splitlines()) == 1


def test_old_policy_files_load_as_offset_and_widths_are_checked(tmp_path):
    path = save_policy(tmp_path / "p.json", PolicyFile(np.zeros((PADS, J))))
    document = json.loads(path.read_text())
    for key in list(document["controller"]):
        if key == "feedback" or key.startswith(("amplitude_", "phase_gain", "phase_t")):
            del document["controller"][key]
    document["controller"].pop("phase_difference_gain_deg")
    document["controller"].pop("phase_difference_tau_steps")
    path.write_text(json.dumps(document))
    assert load_policy(path).controller == ControllerConfig()
    document["controller"]["feedback"] = ["offset", "amplitude"]
    document["n_outputs"] = 5
    document["weights"] = np.zeros((PADS, 5)).tolist()
    path.write_text(json.dumps(document))
    with pytest.raises(PolicyFileError, match="not J per target"):
        load_policy(path)


def test_a_two_target_policy_drives_both():
    """A bias unit's weight of +inf-ish on the amplitude block holds λ^A = 1: wider swing."""
    policy_config = PolicyConfig(use_bias=True)
    weights = np.zeros((1, PADS + 1, 2 * J))
    weights[0, PADS, J:] = 20.0  # tanh(20) = 1 to 1e-17
    policy = GaussianPolicy(weights, policy_config, deterministic=True)
    from proleg.control import NeuralFeedback

    config = ControllerConfig(feedback=["offset", "amplitude"], amplitude_gain=0.5)
    _, target = _run(config, NeuralFeedback(policy), 200)
    assert np.abs(target[-20:]).max() == pytest.approx(np.deg2rad(20) * 1.5, rel=1e-9)


def test_the_gym_env_refuses_other_targets_in_one_line():
    from proleg.envs.caterpillar_climb import CaterpillarClimbEnv

    with pytest.raises(ValueError, match=r"takes λ for the offset only") as refused:
        CaterpillarClimbEnv(overrides=["controller.feedback=['offset', 'amplitude']"])
    assert "\n" not in str(refused.value)
