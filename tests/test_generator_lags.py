"""The lags the generators keep between neighbouring joints (issue 25), and the tegotae
rule's fixed point and coupling.

Matsuoka's joints are not coupled: each keeps the phase it starts at, iθ, so identical
oscillators keep the lag θ whatever θ is, undriven and under a frequency factor common to
every joint, and a lag moved by frequency feedback stays where it was moved. The lag is
read from the outputs alone, from a sine fitted to each joint's output over many periods
(``scripts/generator_lags.py``), at periods of a fractional number of steps: at an integer
period the samples meet the cycle at the same T phases every period, and the harmonics
T ± 1 of Matsuoka's waveform, aliased onto the first, move its fitted phase by up to 0.7°
(so at T = 20 the tests read the phases themselves). No simulation is stepped."""

import tomllib

import numpy as np
import pytest

from helpers import HeldFeedback
from proleg.config import dumps, from_dict, load_config
from proleg.control import Controller, ControllerConfig, MatsuokaOscillators, PhaseOscillatorChain
from proleg.control.feedback import Tegotae, joint_load
from proleg.shell.cli import main

A = np.deg2rad(20.0)
J = 6
#: The fractional part of the periods of the fitted sines: the golden ratio's, whose
#: multiples spread the samples most evenly over the cycle (the aliased harmonics average
#: out to 0.002-0.05° over 100-200 periods)
GOLDEN = (np.sqrt(5) - 1) / 2
PERIOD = 20 + GOLDEN
COUPLING = "controller.phase_oscillator_coupling_per_step"


def fitted_lags_deg(outputs: np.ndarray, period_steps: float) -> np.ndarray:
    """Joint i+1's phase minus joint i's, of sines of period ``period_steps`` fitted by least
    squares to the outputs (steps, J), in degrees wrapped to (-180, 180]: (J - 1,)."""
    t = np.arange(outputs.shape[0]) * 2 * np.pi / period_steps
    design = np.stack([np.sin(t), np.cos(t), np.ones_like(t)], axis=1)
    (sine, cosine, _), *_ = np.linalg.lstsq(design, outputs, rcond=None)
    phase = np.arctan2(cosine, sine)  # R sin(ωt + φ) = R cos φ sin ωt + R sin φ cos ωt
    return np.rad2deg((np.diff(phase) + np.pi) % (2 * np.pi) - np.pi)


def matsuoka_run(theta_deg, period_steps, steps, scale=None, scaled_steps=None):
    """Matsuoka's generator and its outputs (steps, J), ``scale`` (1, J) held for the first
    ``scaled_steps`` steps (all of them where None)."""
    generator = MatsuokaOscillators(np.full(J, A), period_steps, np.deg2rad(theta_deg))
    outputs = []
    for t in range(steps):
        if scale is not None and (scaled_steps is None or t < scaled_steps):
            generator.modulate(frequency_scale=scale)
        outputs.append(generator.step(t)[0])
    return generator, np.array(outputs)


# -- Matsuoka: the lag is iθ's, off the substeps' grid too -----------------------------------
@pytest.mark.parametrize("theta_deg", [100.0, 45.0, 37.0, 120.0])
def test_matsuoka_keeps_a_lag_off_the_substep_grid(theta_deg):
    """Before issue 25 the lags of 3 substeps per step (6° of phase each at T = 20) locked
    near that grid: 100° ran at 96.5-101.5°, 45° at 41.6-48.4°, 37° at 36.0-41.9°."""
    _, outputs = matsuoka_run(theta_deg, PERIOD, 4000)
    for start in (400, 2000):  # after transients, twice: it stays
        lags = fitted_lags_deg(outputs[start : start + 2000], PERIOD)
        np.testing.assert_allclose(lags, theta_deg, atol=0.1)
    # at T = 20, each joint's phase on the cycle (its state): iθ + ω t, to rounding
    generator, _ = matsuoka_run(theta_deg, 20, 4000)
    expected = np.deg2rad(theta_deg) * np.arange(1, J + 1) + 2 * np.pi / 20 * 4000
    np.testing.assert_allclose(generator.phase_rad[0], expected, rtol=1e-13)


@pytest.mark.parametrize(("theta_deg", "scaled_period"), [(100.0, 16), (45.0, 16), (37.0, 25)])
def test_matsuoka_keeps_the_lag_under_a_common_frequency_factor(theta_deg, scaled_period):
    """The ``phase`` target with one factor f on every joint (f = 1.24 and 0.80: periods
    of 16.6 and 25.6 steps): identical oscillators, the same lag (before issue 25, 100° at
    f = 1.25 ran at 95.8-106.2°)."""
    factor = PERIOD / (scaled_period + GOLDEN)
    _, outputs = matsuoka_run(theta_deg, PERIOD, 4000, np.full((1, J), factor))
    lags = fitted_lags_deg(outputs[1000:], scaled_period + GOLDEN)
    np.testing.assert_allclose(lags, theta_deg, atol=0.1)


@pytest.mark.parametrize("theta_deg", [100.0, 37.0])
def test_a_lag_shifted_by_frequency_feedback_stays_shifted(theta_deg):
    """Joint i at f_i = 1 + 0.02 (i - 1) for 5 periods, then f = 1: each neighbour lag moves
    by 0.02 · 360° · 5 = 36° and stays there (the joints are not coupled)."""
    scale = 1.0 + 0.02 * np.arange(J)[None, :]
    _, outputs = matsuoka_run(theta_deg, PERIOD, 4000, scale, scaled_steps=round(5 * PERIOD))
    lags = fitted_lags_deg(outputs[1000:], PERIOD)
    expected = theta_deg + 0.02 * 360 * round(5 * PERIOD) / PERIOD
    np.testing.assert_allclose(lags, expected, atol=0.1)


def test_matsuoka_phases_are_the_commanded_ones_exactly():
    """The state is each joint's phase on the limit cycle: iθ + ω Σ f, to rounding."""
    theta = np.deg2rad(37.0)
    generator = MatsuokaOscillators(np.full(J, A), 20, theta, batch_size=2)
    np.testing.assert_allclose(generator.phase_rad[0], np.arange(1, J + 1) * theta, rtol=1e-15)
    scale = np.linspace(0.8, 1.2, 2 * J).reshape(2, J)
    for t in range(400):
        if t < 100:
            generator.modulate(frequency_scale=scale)
        generator.step(t)
    expected = np.arange(1, J + 1) * theta + 2 * np.pi / 20 * (300 + 100 * scale)
    np.testing.assert_allclose(generator.phase_rad, expected, rtol=1e-12)


def test_the_phase_target_on_matsuoka_keeps_the_lag_of_equal_inputs():
    """``controller.feedback = ["phase"]`` with the same λ^φ held on every joint: the period
    becomes T / (1 + κ_φ λ^φ) = 16.6 steps, every lag stays θ = 100°."""
    config = ControllerConfig(
        generator="matsuoka", feedback=["phase"], phase_gain=0.25, phase_difference_deg=100.0
    )
    lam = (20 / (16 + GOLDEN) - 1) / 0.25  # 0.81
    controller = Controller(config, J, J + 1, HeldFeedback(np.full((1, J), lam)), batch_size=1)
    targets = np.stack([controller.step(np.ones((1, J + 1)))[0] for _ in range(4000)])
    lags = fitted_lags_deg(targets[1000:], 16 + GOLDEN)  # the adapter has settled (τ = 5)
    np.testing.assert_allclose(lags, 100.0, atol=0.1)


# -- Tegotae (Owaki et al. 2013): its fixed point, and the chain's coupling as an option --------
@pytest.mark.parametrize("load_over_omega", [1.5, 3.0, 10.0])
def test_tegotae_phase_settles_at_minus_arccos_omega_over_sigma_n(load_over_omega):
    """The tegotae rule on the uncoupled chain under a constant load σN > ω (every pad at the
    same force), from phases all round the circle: every joint ends at the stable zero of
    ω - σN cos φ, φ* = -arccos(ω/(σN)) (sin φ* < 0), not at +arccos(ω/(σN)) and not at
    π/2; φ* → 3π/2 (= -π/2) as σN grows (10 ω: within 6° of it)."""
    omega, rest = 2 * np.pi / 20, 1.5
    config = ControllerConfig(generator="phase_oscillator", phase_oscillator_coupling_per_step=0)
    rule = Tegotae(J, rest_force_n=rest)  # σ = 0.1 per step at N = 1
    controller = Controller(config, J, J + 1, rule, batch_size=4)
    starts = (np.arange(4 * J).reshape(4, J) + 0.5) * 2 * np.pi / (4 * J)  # off the zeros
    controller.generator.state = starts
    load = load_over_omega * omega  # σN
    force = np.full((4, J + 1), load / rule.gain * rest)
    for _ in range(300):
        controller.step(force)
    stable = 2 * np.pi - np.arccos(omega / load)
    np.testing.assert_allclose(np.mod(controller.generator.phase_rad, 2 * np.pi), stable, atol=1e-9)
    assert load * np.sin(stable) < 0  # the slope of dφ/dt there: stable
    if load_over_omega == 10:
        assert abs(stable - 3 * np.pi / 2) < np.deg2rad(6)
    # the rule's docstring names the stable point (until issue 25 it named π/2)
    doc = " ".join(Tegotae.__doc__.split())
    assert "-arccos(ω/(σ N_i))" in doc and "3π/2" in doc
    assert "φ_i → π/2" not in doc


def _tegotae_controller(coupling=None):
    """A controller on the phase-oscillator chain under the tegotae rule (a pad at 1.5 N)."""
    keys = {} if coupling is None else {"phase_oscillator_coupling_per_step": coupling}
    config = ControllerConfig(generator="phase_oscillator", **keys)
    return Controller(config, J, J + 1, Tegotae(J, rest_force_n=1.5), batch_size=1)


def test_uncoupled_tegotae_has_no_term_between_joints():
    """``controller.phase_oscillator_coupling_per_step = 0``: Owaki's dφ_i/dt = ω - σN_i cos φ_i.
    Without load, a joint moved off its phase stays moved and its neighbours keep theirs
    (the coupled chain pulls them together); under loads that differ joint by joint, each
    joint's phase is, bit for bit, that of a single oscillator under its own load."""
    omega, theta = 2 * np.pi / 20, np.deg2rad(120.0)
    for coupling, kept in ((0.0, True), (0.5, False)):
        controller = _tegotae_controller(coupling)
        start = controller.generator.state.copy()
        start[0, 2] += 0.5  # joint 3 half a radian ahead
        controller.generator.state = start
        for _ in range(100):
            controller.step(np.zeros((1, J + 1)))  # no load: σN = 0
        free = start + 100 * omega
        if kept:
            np.testing.assert_allclose(controller.generator.phase_rad, free, rtol=1e-13)
        else:
            assert np.abs(controller.generator.phase_rad - free).max() > 0.1
    controller = _tegotae_controller(0.0)
    force = np.linspace(0.0, 4.5, J + 1)[None, :]  # N_i from 0.25 to 2.75: some held
    load = 0.1 * joint_load(force, 1.5)
    singles = [PhaseOscillatorChain(np.array([A]), 20, (i + 1) * theta) for i in range(J)]
    for t in range(300):
        controller.step(force)
        for i, single in enumerate(singles):
            single.step(t, load[:, i : i + 1])
    alone = np.concatenate([single.phase_rad for single in singles], axis=1)
    np.testing.assert_array_equal(controller.generator.phase_rad, alone)


def test_the_coupled_default_is_todays_chain_bit_for_bit():
    """The key's default, w = 0.5, is the chain tegotae ran on before the key existed."""
    assert ControllerConfig().phase_oscillator_coupling_per_step == 0.5
    controller = _tegotae_controller()
    chain = PhaseOscillatorChain(np.full(J, A), 20, np.deg2rad(120.0), coupling_per_step=0.5)
    rng = np.random.default_rng(11)
    for t in range(200):
        force = rng.uniform(0, 3, (1, J + 1))
        target = controller.step(force)
        np.testing.assert_array_equal(target, chain.step(t, 0.1 * joint_load(force, 1.5)))
    np.testing.assert_array_equal(controller.generator.phase_rad, chain.phase_rad)


@pytest.mark.parametrize(
    ("keys", "message"),
    [
        ({"phase_oscillator_coupling_per_step": -0.1}, "must be in \\[0, 1\\], got -0.1"),
        ({"phase_oscillator_coupling_per_step": 1.5}, "must be in \\[0, 1\\], got 1.5"),
        ({"phase_oscillator_coupling_per_step": float("nan")}, "must be in \\[0, 1\\]"),
        (
            {
                "phase_oscillator_coupling_per_step": 0.0,
                "generator": "phase_oscillator",
                "feedback": ["phase_difference"],
            },
            "uncoupled",
        ),
    ],
)
def test_the_coupling_key_is_checked(keys, message):
    with pytest.raises(ValueError, match=message):
        ControllerConfig(**keys)


def test_the_coupling_key_in_the_config_and_the_command_line(capsys):
    overrides = ["controller.generator=phase_oscillator"]
    config = load_config("climb", overrides=[*overrides, f"{COUPLING}=0"])
    assert config.controller.phase_oscillator_coupling_per_step == 0.0
    assert from_dict(tomllib.loads(dumps(config))) == config
    assert load_config("climb").controller.phase_oscillator_coupling_per_step == 0.5
    assert main(["run", "--steps", "5", "--set", f"{COUPLING}=1.5"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "must be in [0, 1], got 1.5" in err
