"""The rhythm generators (``proleg.control.generators``): each against a closed form or a
known property, the batch axis, determinism, and ``controller.generator`` in the config,
the policy files and the command line; the local rules on the generator (tegotae,
touch-to-amplitude). No simulation is stepped."""

import json
import math
import tomllib

import numpy as np
import pytest

from proleg.config import ConfigError, dumps, from_dict, load_config
from proleg.control import (
    GENERATOR_NAMES,
    Controller,
    ControllerConfig,
    HopfChain,
    MatsuokaOscillators,
    OpenLoop,
    PhaseOscillatorChain,
    SinusoidalGenerator,
    make_generator,
)
from proleg.control.feedback import Tegotae, TouchAmplitude, joint_load
from proleg.control.generators import (
    MatsuokaFlow,
    expm,
    matsuoka_cycle,
    matsuoka_derivative,
    matsuoka_frequency,
)
from proleg.formats.policy_file import load_policy
from proleg.shell.cli import main
from proleg.world.episode import GENERATOR_RULES, make_feedback

A = np.deg2rad(20.0)
T = 20
THETA = np.deg2rad(120.0)
J = 6


def eq1(steps: int) -> np.ndarray:
    """Eq. 1's oscillation A sin(2π t/T + i θ), i = 1..J, written out: (steps, J)."""
    t = np.arange(steps)[:, None]
    i = np.arange(1, J + 1)[None, :]
    return A * np.sin(2 * np.pi * t / T + i * THETA)


def run(generator, steps: int) -> np.ndarray:
    """The generator's outputs of steps 0..steps-1, (steps, B, J)."""
    return np.stack([generator.step(t) for t in range(steps)])


def rk4(derivative, state: np.ndarray, h: float, n: int) -> np.ndarray:
    """The obvious reference: n classical Runge-Kutta steps of size h."""
    for _ in range(n):
        k1 = derivative(state)
        k2 = derivative(state + h / 2 * k1)
        k3 = derivative(state + h / 2 * k2)
        k4 = derivative(state + h * k3)
        state = state + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return state


def written_out(generator):
    """The generator's ODE written out, for ``rk4`` (Matsuoka's: of its neurons, whose
    constant 1 stays put)."""
    if isinstance(generator, MatsuokaOscillators):
        c = generator.constants
        return lambda s: np.concatenate([matsuoka_derivative(s[..., :4], *c), 0 * s[..., 4:]], -1)
    return generator.derivative


def neuron_output(generator, neurons: np.ndarray) -> np.ndarray:
    """Matsuoka's osc_i = g_i (y_1 - y_2) of neuron states (..., J, 5), written out."""
    return generator.gain * (np.maximum(neurons[..., 0], 0) - np.maximum(neurons[..., 1], 0))


def perturbed(generator, size: float, seed: int) -> np.ndarray:
    """The generator's state with uniform noise of ±size on its variables (Matsuoka's:
    its phases on the limit cycle)."""
    rng = np.random.default_rng(seed)
    state = generator.state.copy()
    return state + rng.uniform(-size, size, state.shape)


def upward_crossings(signal: np.ndarray) -> np.ndarray:
    """Times (in samples, linearly interpolated) where ``signal`` goes from < 0 to >= 0."""
    k = np.nonzero((signal[:-1] < 0) & (signal[1:] >= 0))[0]
    return k + signal[k] / (signal[k] - signal[k + 1])


def wrapped(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % (2 * np.pi) - np.pi


def test_the_names_and_unknown_names():
    assert GENERATOR_NAMES == ("sine", "phase_oscillator", "hopf", "matsuoka")
    assert ControllerConfig().generator == "sine"
    with pytest.raises(ValueError, match="^controller.generator must be one of sine, "):
        ControllerConfig(generator="van_der_pol")
    with pytest.raises(ValueError, match="phase_oscillator, hopf, matsuoka, got 'x'$"):
        make_generator("x", J, 20.0, T, 120.0)


def test_sine_is_eq1_and_the_default_controller_uses_it():
    sine = make_generator("sine", J, 20.0, T, 120.0, batch_size=3)
    assert isinstance(sine, SinusoidalGenerator)
    np.testing.assert_allclose(run(sine, 45)[:, 0], eq1(45), rtol=0, atol=1e-14)
    controller = Controller(ControllerConfig(), J, J + 1, OpenLoop(J), 2)
    assert isinstance(controller.generator, SinusoidalGenerator)
    lam = np.full((2, J), 0.5)
    for t in range(3):
        offset, target = controller.act(lam)
        np.testing.assert_array_equal(target, controller.generator.oscillation_rad(t) + offset)


def test_phase_oscillator_started_locked_is_eq1():
    chain = PhaseOscillatorChain(np.full(J, A), T, THETA)
    np.testing.assert_allclose(run(chain, 200)[:, 0], eq1(200), rtol=0, atol=1e-9)


def test_phase_oscillator_locks_to_theta_from_perturbed_phases():
    chain = PhaseOscillatorChain(np.full(J, A), T, THETA, batch_size=4)
    rng = np.random.default_rng(3)
    chain.state = chain.state + rng.uniform(-1.0, 1.0, chain.state.shape)
    assert np.abs(wrapped(np.diff(chain.phase_rad, axis=1) - THETA)).max() > 0.5
    mean_before = chain.phase_rad.mean(axis=1)
    for t in range(400):
        chain.step(t)
    np.testing.assert_allclose(wrapped(np.diff(chain.phase_rad, axis=1) - THETA), 0, atol=1e-6)
    # the coupling terms cancel in the sum: the mean phase advances at ω exactly
    advance = chain.phase_rad.mean(axis=1) - mean_before
    np.testing.assert_allclose(advance, 400 * 2 * np.pi / T, rtol=1e-12)


@pytest.mark.parametrize("start", [0.2, 2.0])
def test_hopf_limit_cycle_has_radius_sqrt_mu_and_period_T(start):
    mu = 0.3**2
    hopf = HopfChain(np.array([np.sqrt(mu)]), T, THETA)
    hopf.state = hopf.state * start
    outputs = run(hopf, 30 * T)[:, 0, 0]
    np.testing.assert_allclose(hopf.radius, np.sqrt(mu), rtol=1e-4)
    crossings = upward_crossings(outputs[10 * T :])
    periods = np.diff(crossings)
    np.testing.assert_allclose(periods.mean(), T, rtol=1e-4)


def test_hopf_chain_locks_to_theta_and_starts_on_eq1():
    hopf = HopfChain(np.full(J, A), T, THETA, batch_size=2)
    np.testing.assert_allclose(run(hopf, 100)[:, 0], eq1(100), atol=1e-3 * A)
    rng = np.random.default_rng(5)
    hopf.state = hopf.state * rng.uniform(0.5, 1.5, hopf.state.shape)
    for t in range(100, 500):
        hopf.step(t)
    angle = np.angle(hopf.state)
    np.testing.assert_allclose(wrapped(np.diff(angle, axis=1) - THETA), 0, atol=1e-6)
    np.testing.assert_allclose(hopf.radius, A, rtol=1e-4)


def test_expm_against_closed_forms():
    t = 7.3  # a rotation by t (scaled and squared) and a diagonal
    np.testing.assert_allclose(
        expm(np.array([[0.0, -t], [t, 0.0]])),
        [[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]],
        atol=1e-12,
    )
    np.testing.assert_allclose(expm(np.diag([-3.0, 0.5])), np.diag(np.exp([-3.0, 0.5])))


@pytest.mark.parametrize("signs", [(1, 1), (1, -1), (-1, 1), (-1, -1)])
def test_matsuoka_flow_is_exact_within_each_linear_piece(signs):
    constants = (1.8, 5.5, 3.0, 3.0, 1.0)
    flow = MatsuokaFlow(*constants, 0.02)  # short enough not to reach a kink from |x| = 4
    state = np.array([4.0 * signs[0], 4.0 * signs[1], 0.3, -0.2, 1.0])

    def ode(s):
        return np.concatenate([matsuoka_derivative(s[:4], *constants), [0.0]])

    exact = rk4(ode, state, 0.02 / 64, 64)
    np.testing.assert_allclose(flow(state), exact, rtol=1e-12, atol=1e-14)
    assert np.sign(exact[:2]).tolist() == list(signs)


def test_matsuoka_period_follows_its_frequency_formula():
    cycle = matsuoka_cycle(float(T), 3.0, 3.0, 1.0, 3.0)
    # the formula's τ's (before the correction) give 2π/ω_n to within 1 %
    formula_tau_a = math.sqrt((4 * 3.0 - 3.0) / 3.0) / (2 * np.pi / T)
    formula_period = 2 * np.pi / matsuoka_frequency(formula_tau_a / 3, formula_tau_a, 3.0, 3.0)
    assert formula_period == pytest.approx(T)
    assert cycle.formula_period_steps == pytest.approx(formula_period, rel=0.01)
    assert cycle.formula_period_steps != pytest.approx(T, rel=1e-3)  # it needs the correction
    # the corrected generator runs at T, at eq. 1's phases, at peak amplitude A
    generator = MatsuokaOscillators(np.full(J, A), T, THETA)
    assert cycle.tau_a / cycle.tau_r == pytest.approx(3.0)
    outputs = run(generator, 40 * T)[:, 0]
    for joint in range(J):
        crossings = upward_crossings(outputs[:, joint])
        period = (crossings[-1] - crossings[0]) / (len(crossings) - 1)
        assert period == pytest.approx(T, rel=1e-3)
        # eq. 1's joint i crosses upwards where 2π t/T + i θ = 0 (mod 2π)
        expected = (-(joint + 1) * THETA / (2 * np.pi) * T) % T
        assert abs(wrapped(2 * np.pi * (crossings[0] - expected) / T)) < 2 * np.pi * 0.01


def test_matsuoka_peak_amplitude_is_A_and_bad_parameters_are_refused():
    slow = MatsuokaOscillators(np.array([A, 2 * A]), 200, THETA)
    outputs = run(slow, 400)[:, 0]
    np.testing.assert_allclose(np.abs(outputs).max(axis=0), [A, 2 * A], rtol=2e-3)
    with pytest.raises(ValueError, match="needs 1 \\+ τ_r/τ_a < a < 1 \\+ b"):
        MatsuokaOscillators(np.full(J, A), T, THETA, a=5.0, b=3.0)


@pytest.mark.parametrize(
    ("cls", "tolerance"),
    [(PhaseOscillatorChain, 1e-2), (HopfChain, 1e-2), (MatsuokaOscillators, 1e-5)],
)
def test_each_scheme_follows_its_ode_written_out(cls, tolerance):
    # from the same perturbed state, over one period: the scheme at its default substeps
    # against RK4 at 64 substeps of the ODE written out, as a share of A (Matsuoka's: of
    # its neurons, from their states at its perturbed phases)
    generator = cls(np.full(J, A), T, THETA)
    generator.state = perturbed(generator, 0.05, seed=1)
    matsuoka = isinstance(generator, MatsuokaOscillators)
    reference = generator.neurons if matsuoka else generator.state.copy()
    outputs, expected = [], []
    for t in range(T):
        outputs.append(generator.step(t))
        if matsuoka:
            expected.append(neuron_output(generator, reference))
        else:
            expected.append(generator._output(reference))
        reference = rk4(written_out(generator), reference, 1 / 64, 64)
    error = np.abs(np.array(outputs) - np.array(expected)).max()
    assert 0 < error < tolerance * A


@pytest.mark.parametrize("kind", GENERATOR_NAMES)
def test_a_batch_of_three_is_three_singles_and_reruns_are_identical(kind):
    batch = make_generator(kind, J, 20.0, T, 120.0, batch_size=3)
    singles = [make_generator(kind, J, 20.0, T, 120.0, batch_size=1) for _ in range(3)]
    if kind != "sine":  # three different states
        batch.state = perturbed(batch, 0.1, seed=7)
        for b, single in enumerate(singles):
            single.state = batch.state[b : b + 1].copy()
    together = np.broadcast_to(run(batch, 60), (60, 3, J))
    apart = np.concatenate([run(single, 60) for single in singles], axis=1)
    np.testing.assert_array_equal(together, apart)  # bit for bit
    # determinism: a fresh generator, and the same one after reset
    first = run(make_generator(kind, J, 20.0, T, 120.0, batch_size=2), 60)
    again = make_generator(kind, J, 20.0, T, 120.0, batch_size=2)
    np.testing.assert_array_equal(run(again, 60), first)
    again.reset()
    np.testing.assert_array_equal(run(again, 60), first)


@pytest.mark.parametrize("kind", ["phase_oscillator", "hopf", "matsuoka"])
def test_an_undriven_generator_replays_the_bits_it_would_integrate(kind):
    """Undriven, a step replays the shared free run; its bits are those of integrating
    every row; driven from step 30 on (frequency feedback), it goes on from that state
    exactly as a generator that integrated all along."""
    replayed = make_generator(kind, J, 20.0, T, 120.0, batch_size=3)
    integrated = make_generator(kind, J, 20.0, T, 120.0, batch_size=3)
    integrated.state = integrated.state  # set by hand: integrates every step
    assert replayed._free and not integrated._free
    scale = np.linspace(0.8, 1.2, 3 * J).reshape(3, J)
    for t in range(60):
        if t >= 30:
            for generator in (replayed, integrated):
                generator.modulate(frequency_scale=scale)
        a, b = replayed.step(t), integrated.step(t)
        np.testing.assert_array_equal(np.broadcast_to(a, b.shape), b)
        assert replayed._free == (t < 30)
    np.testing.assert_array_equal(replayed.state, integrated.state)
    replayed.reset()  # back on the free run, which a new generator shares
    other = make_generator(kind, J, 20.0, T, 120.0, batch_size=1)
    np.testing.assert_array_equal(run(replayed, 40)[:, :1], run(other, 40))


def test_ode_generators_only_run_forward():
    chain = PhaseOscillatorChain(np.full(J, A), T, THETA)
    chain.step(0)
    with pytest.raises(ValueError, match="at step 1, asked for step 5"):
        chain.step(5)


@pytest.mark.parametrize("kind", GENERATOR_NAMES)
def test_the_controller_adds_the_offset_to_each_generator(kind):
    config = ControllerConfig(generator=kind)
    controller = Controller(config, J, J + 1, OpenLoop(J), 2)
    reference = make_generator(kind, J, 20.0, T, 120.0, batch_size=2)
    lam = np.linspace(-1, 1, 2 * J).reshape(2, J)
    for t in range(5):
        offset, target = controller.act(lam)
        np.testing.assert_array_equal(target, reference.step(t) + offset)
    controller.reset()
    reference.reset()
    offset, target = controller.act(lam)
    np.testing.assert_array_equal(target, reference.step(0) + offset)


def test_generator_key_in_the_config_policy_files_and_the_command_line(tmp_path, capsys):
    config = load_config("climb", overrides=["controller.generator=hopf"])
    assert config.controller.generator == "hopf"
    assert from_dict(tomllib.loads(dumps(config))) == config
    with pytest.raises(ConfigError, match="controller.generator must be one of 'sine', "):
        load_config("climb", overrides=["controller.generator=kuramoto"])
    # a policy file written before the key existed loads as the sine
    old = {
        "format": "proleg-policy",
        "format_version": 1,
        "n_inputs": 7,
        "n_outputs": 6,
        "weights": np.zeros((7, 6)).tolist(),
        "controller": {"amplitude_deg": 20.0, "period_steps": 20},
    }
    path = tmp_path / "old.json"
    path.write_text(json.dumps(old))
    assert load_policy(path).controller.generator == "sine"
    assert main(["config", "--show"]) == 0
    assert 'generator = "sine"' in capsys.readouterr().out
    assert main(["run", "--steps", "5", "--set", "controller.generator=kuramoto"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "'phase_oscillator', 'hopf'" in err


# -- the local rules on the generator: tegotae and touch-to-amplitude -------------------------
def test_joint_load_is_the_mean_of_the_two_pads_over_the_rest_force():
    force = np.array([[2.0, 0.0, 4.0]])
    np.testing.assert_array_equal(joint_load(force, 2.0), [[0.5, 1.0]])


def test_tegotae_phase_follows_adlers_equation():
    # one uncoupled oscillator under a constant load: dφ/dt = ω - σN cos φ
    omega = 2 * np.pi / T
    slow = PhaseOscillatorChain(np.array([A]), T, THETA)
    load = np.array([[0.6 * omega]])
    phases = [slow.phase_rad[0, 0]]
    for t in range(2000):
        slow.step(t, load)
        phases.append(slow.phase_rad[0, 0])
    laps = np.floor((np.array(phases) - phases[0]) / (2 * np.pi))
    lap_steps = np.diff(np.nonzero(np.diff(laps))[0])
    # σN < ω: it still runs, at the period 2π / √(ω² - (σN)²)
    assert lap_steps.mean() == pytest.approx(
        2 * np.pi / np.sqrt(omega**2 - load[0, 0] ** 2), rel=2e-2
    )
    # σN > ω: it stops where cos φ = ω/(σN), on the side where sin φ < 0 (the stable one)
    held = PhaseOscillatorChain(np.array([A]), T, THETA)
    for t in range(300):
        held.step(t, np.array([[2 * omega]]))
    assert wrapped(held.phase_rad[0, 0]) == pytest.approx(-np.arccos(0.5), abs=1e-6)


def test_tegotae_without_load_is_the_locked_chain_and_needs_the_phase_oscillator():
    rule = Tegotae(J, rest_force_n=1.5)
    config = ControllerConfig(generator="phase_oscillator")
    controller = Controller(config, J, J + 1, rule, 2)
    targets = np.stack([controller.step(np.zeros((2, J + 1))) for _ in range(40)])
    np.testing.assert_allclose(targets[:, 0], eq1(40), atol=1e-9)
    loaded = Controller(config, J, J + 1, rule, 2)
    force = np.full((2, J + 1), 1.5)
    assert not np.allclose(np.stack([loaded.step(force) for _ in range(40)]), targets)
    assert np.allclose(loaded.generator.phase_rad[0], loaded.generator.phase_rad[1])
    with pytest.raises(ValueError, match="needs controller.generator = 'phase_oscillator'"):
        Controller(ControllerConfig(), J, J + 1, rule, 1)


def test_touch_amplitude_scales_the_oscillation_of_joints_off_the_ground():
    rule = TouchAmplitude(J, 1, gain=1.0, tau_steps=5.0)
    controller = Controller(ControllerConfig(), J, J + 1, rule, 1)
    touching = np.full((1, J + 1), 1.0)
    first = controller.step(touching)
    np.testing.assert_allclose(first, eq1(1), atol=1e-15)  # all pads down: eq. 1
    lifted = touching.copy()
    lifted[0, :2] = 0.0  # pads 1 and 2 in the air: joint 1 all, joint 2 half
    second = controller.step(lifted)
    g = 1 - np.exp(-1 / 5)
    scale = np.ones(J)
    scale[:2] = 1 + np.array([1.0, 0.5]) * g
    np.testing.assert_allclose(second[0], eq1(2)[1] * scale, rtol=1e-12)
    rule.reset()
    assert not rule.share.any()


def test_make_feedback_names_the_local_rules():
    config = load_config("climb", overrides=["controller.generator=phase_oscillator"])
    assert set(GENERATOR_RULES) == {"tegotae", "touch-amplitude"}
    rule, _ = make_feedback(
        "tegotae", J, 1, robot=config.robot, gravity_m_per_s2=config.physics.gravity_m_per_s2
    )
    assert rule.rest_force_n == config.robot.total_mass_kg * 9.81 / (J + 1)  # the default's
    moon, _ = make_feedback("tegotae", J, 1, robot=config.robot, gravity_m_per_s2=-1.62)
    assert moon.rest_force_n == config.robot.total_mass_kg * 1.62 / (J + 1)
    assert make_feedback("tegotae", J, 1, robot=config.robot)[0].rest_force_n == rule.rest_force_n
    with pytest.raises(ValueError, match="needs the robot"):
        make_feedback("tegotae", J, 1)
    assert isinstance(make_feedback("touch-amplitude", J, 2)[0], TouchAmplitude)
