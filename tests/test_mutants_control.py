"""Tests written to kill the mutants of ``proleg.control`` that mutation testing left alive.

Each pins a property that the older tests did not reach (docs/testing.md, "Mutation
testing"): Matsuoka's exact flow through its kinks and its zero crossings, which
``matsuoka_cycle``'s cache kept out of reach (the cycle of the defaults is computed once
per process), the IMU's configuration bounds, the network's input lists and the local
rules' constants. No simulation is stepped.
"""

import math

import numpy as np
import pytest

from proleg.control import (
    GaussianPolicy,
    MatsuokaOscillators,
    NeuralFeedback,
    PolicyConfig,
)
from proleg.control.behaviour_adapter import LeakyIntegrator
from proleg.control.feedback import Tegotae, TouchAmplitude, joint_load
from proleg.control.generators import (
    MatsuokaFlow,
    MatsuokaKinkFlow,
    _bisect,
    matsuoka_cycle,
    matsuoka_derivative,
)
from proleg.control.imu import (
    MAX_FILTER_TIME_CONSTANT_S,
    ImuConfig,
    ImuFilter,
    accelerometer_pitch_rad,
    imu_generators,
)

T = 20.0
DEFAULTS = (3.0, 3.0, 1.0, 3.0)  # a, b, c, τ_a/τ_r


def rk4(derivative, state: np.ndarray, duration: float, n: int) -> np.ndarray:
    """n classical Runge-Kutta steps over ``duration``."""
    h = duration / n
    for _ in range(n):
        k1 = derivative(state)
        k2 = derivative(state + h / 2 * k1)
        k3 = derivative(state + h / 2 * k2)
        k4 = derivative(state + h * k3)
        state = state + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return state


def ode(constants):
    """Matsuoka's ODE written out on the extended state (x1, x2, v1, v2, 1)."""
    return lambda s: np.concatenate([matsuoka_derivative(s[:4], *constants), [0.0]])


def output(state: np.ndarray) -> float:
    """y1 - y2 written out."""
    return max(state[0], 0.0) - max(state[1], 0.0)


def default_cycle():
    cycle = matsuoka_cycle(T, *DEFAULTS)
    a, b, c, _ = DEFAULTS
    return cycle, (cycle.tau_r, cycle.tau_a, a, b, c)


def pieces(state: np.ndarray) -> int:
    return int(state[0] > 0) + 2 * int(state[1] > 0)


# -- Matsuoka's exact flow through the kinks ----------------------------------------------------
def test_the_kink_flow_crosses_each_kink_as_the_ode_written_out():
    cycle, constants = default_cycle()
    states = cycle.states
    kinks = [k for k in range(len(states) - 1) if pieces(states[k]) != pieces(states[k + 1])]
    assert len(kinks) >= 2  # x1 and x2 each switch on and off once a period
    h = 0.7
    flow, plain = MatsuokaKinkFlow(*constants, h), MatsuokaFlow(*constants, h)
    assert flow.h == h
    for k in kinks:
        start = states[k - 40]  # 0.2 control steps before the kink: inside the step of h
        exact = rk4(ode(constants), start, h, 4000)
        np.testing.assert_allclose(flow(start), exact, atol=1e-9)
        assert np.abs(plain(start) - exact).max() > 1e-5  # the piece of the start alone
        # a shorter duration, and the kink again
        np.testing.assert_allclose(
            flow(start, 0.45), rk4(ode(constants), start, 0.45, 4000), atol=1e-9
        )
    # a whole period of steps closes the cycle
    state, steps = cycle.crossing, 160
    period = MatsuokaKinkFlow(*constants, T / steps)
    for _ in range(steps):
        state = period(state)
    np.testing.assert_allclose(state, cycle.crossing, atol=1e-9)


def test_the_plain_flow_reads_a_state_on_a_kink_as_off_and_takes_a_batch():
    _, constants = default_cycle()
    flow = MatsuokaFlow(*constants, 0.05)
    # x1 = 0 exactly, falling: y1 = max(0, x1) stays 0, the piece with x1 off is exact
    start = np.array([0.0, 1.2, 0.4, 0.9, 1.0])
    assert matsuoka_derivative(start[:4], *constants)[0] < 0
    np.testing.assert_allclose(flow(start), rk4(ode(constants), start, 0.05, 64), atol=1e-13)
    # the batch of states (..., 5), one row at a time
    batch = np.stack([start, [2.0, -1.0, 0.3, 0.1, 1.0], [-0.5, -0.4, 0.2, 0.2, 1.0]])
    np.testing.assert_array_equal(flow(batch), np.stack([flow(s) for s in batch]))
    np.testing.assert_array_equal(flow(np.stack([batch, batch]))[1], flow(batch))


def test_the_upward_crossing_is_the_cycles_and_none_is_an_error():
    cycle, constants = default_cycle()
    n = len(cycle.states) - 1
    flow = MatsuokaKinkFlow(*constants, 0.25)
    for k in (100, 2000, 4000):  # from a phase 2π k/n past the crossing: T (n - k)/n to go
        state, time = flow.to_upward_crossing(cycle.states[k], 2 * T)
        assert time == pytest.approx(T * (n - k) / n, abs=1e-7)
        np.testing.assert_allclose(state, cycle.crossing, atol=1e-7)
        assert 0.0 <= output(state) < 1e-12
    # just past a crossing: the next one is a period away
    assert flow.to_upward_crossing(cycle.states[1], 2 * T)[1] == pytest.approx(T * (n - 1) / n)
    with pytest.raises(ValueError, match="does not oscillate"):
        flow.to_upward_crossing(cycle.states[1], T / 2)


def test_the_cycle_of_another_setting_has_the_period_t_in_the_ode_written_out():
    """Computed here (a setting of its own, not in the cache): τ's, period, samples, peak."""
    a, b, c, ratio, period = 2.5, 2.5, 1.0, 2.0, 16.0
    cycle = matsuoka_cycle(period, a, b, c, ratio)
    constants = (cycle.tau_r, cycle.tau_a, a, b, c)
    assert cycle.tau_a / cycle.tau_r == pytest.approx(ratio)
    # the formula's τ_a (ω_n = 2π/T), scaled by T over the period it gives
    formula_tau_a = math.sqrt(((1 + ratio) * b - a) / a) / (2 * math.pi / period)
    assert cycle.tau_a == pytest.approx(formula_tau_a * period / cycle.formula_period_steps)
    assert cycle.formula_period_steps == pytest.approx(period, rel=0.01)
    assert cycle.formula_period_steps != pytest.approx(period, rel=1e-3)
    # from the crossing, the ODE comes back to it after T, through the samples
    assert output(cycle.crossing) == pytest.approx(0.0, abs=1e-12)
    n = len(cycle.states) - 1
    np.testing.assert_array_equal(cycle.states[0], cycle.crossing)
    quarter = rk4(ode(constants), cycle.crossing, period / 4, 2048)
    np.testing.assert_allclose(cycle.states[n // 4], quarter, atol=1e-8)
    np.testing.assert_allclose(
        rk4(ode(constants), quarter, 3 * period / 4, 6144), cycle.crossing, atol=1e-7
    )
    assert output(cycle.states[1]) > 0  # upward
    peak = max(abs(output(s)) for s in cycle.states)
    assert cycle.peak == pytest.approx(peak, rel=1e-15)
    # the generator of that setting: period T, peak A
    generator = MatsuokaOscillators(np.array([0.3]), period, 0.0, a=a, b=b, c=c, time_ratio=ratio)
    outputs = np.array([generator.step(t)[0, 0] for t in range(int(4 * period))])
    assert generator.gain[0] == pytest.approx(0.3 / cycle.peak, rel=1e-15)
    assert 0.29 < np.abs(outputs).max() <= 0.3 * (1 + 1e-6)
    np.testing.assert_allclose(outputs[16:32], outputs[:16], atol=1e-12)


def test_bisection_returns_the_first_point_outside_to_rounding():
    for edge, longest in ((0.3, 1.0), (1e-9, 1.0), (2.5, 4.0), (0.999, 1.0)):
        found = _bisect(lambda tau, e=edge: tau < e, longest)
        assert not found < edge and found - edge <= 4 * longest * 2.0**-52
    assert _bisect(lambda tau: False, 2.0) <= 2.0**-40  # outside right after 0
    assert _bisect(lambda tau: tau < 2.0, 2.0) == 2.0  # inside up to the end


# -- the generators' feedback interface -------------------------------------------------------
def test_matsuoka_refuses_a_lag_shift_naming_itself_and_takes_a_frequency():
    generator = MatsuokaOscillators(np.full(3, 0.3), T, 1.0)
    with pytest.raises(ValueError, match="MatsuokaOscillators.*phase-difference"):
        generator.modulate(lag_shift_rad=np.zeros((1, 2)))
    generator.modulate(frequency_scale=np.full((1, 3), 2.0))
    generator.step(0)
    np.testing.assert_allclose(generator.phase_rad, [np.arange(1, 4) + 2 * 2 * np.pi / T])


# -- the local rules --------------------------------------------------------------------------
def test_touch_amplitude_smooths_the_share_of_pads_off_the_ground():
    rule = TouchAmplitude(3, batch_size=2, gain=0.5, tau_steps=4.0)
    assert rule.n_outputs == 3 and rule.gain == 0.5
    assert rule.smoothing == pytest.approx(1 - math.exp(-1 / 4.0), rel=1e-15)
    np.testing.assert_array_equal(rule.share, np.zeros((2, 3)))
    contact = np.array([[1.0, 0.0, 0.0, 1.0], [1.0, 1.0, 1.0, 1.0]])
    force = np.zeros((2, 4))
    share = np.zeros((2, 3))
    off = np.array([[0.5, 1.0, 0.5], [0.0, 0.0, 0.0]])
    for _ in range(3):
        scale = rule.modulate(force, contact, contact).amplitude_scale
        share += (1 - math.exp(-1 / 4.0)) * (off - share)
        np.testing.assert_allclose(scale, 1 + 0.5 * share, rtol=1e-14)
    x, y, lam = rule.respond(contact, contact)
    assert y.shape == lam.shape == (2, 3) and not lam.any() and x is contact
    rule.reset()
    np.testing.assert_array_equal(rule.share, 0.0)
    assert TouchAmplitude(2, 1).gain == 1.0  # κ_T = 1 by default, τ = 5
    assert TouchAmplitude(2, 1).smoothing == pytest.approx(1 - math.exp(-1 / 5.0))
    assert TouchAmplitude(2, 1, gain=0.0).gain == 0.0
    for gain, tau in ((-0.1, 5.0), (math.nan, 5.0), (1.0, 0.0), (1.0, math.inf), (1.0, -1.0)):
        with pytest.raises(ValueError):
            TouchAmplitude(2, 1, gain=gain, tau_steps=tau)


def test_tegotae_loads_each_joint_with_sigma_times_its_pads_mean_force():
    rule = Tegotae(3, rest_force_n=2.0)
    assert rule.n_outputs == 3 and rule.gain == 0.1 and rule.needs_phase
    force = np.array([[2.0, 4.0, 0.0, 1.0]])
    load = rule.modulate(force, force, force).phase_load
    np.testing.assert_allclose(load, 0.1 * np.array([[1.5, 1.0, 0.25]]))
    np.testing.assert_allclose(joint_load(force, 2.0), [[1.5, 1.0, 0.25]])
    x, y, lam = rule.respond(np.ones((2, 4)), np.ones((2, 4)))
    assert y.shape == lam.shape == (2, 3) and not lam.any() and not y.any()
    assert Tegotae(3, 2.0, gain_per_step=0.3).gain == 0.3
    for rest in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="rest_force_n"):
            Tegotae(3, rest)


# -- the network's inputs ---------------------------------------------------------------------
@pytest.mark.parametrize(
    "inputs",
    [
        "contact",
        "loss_of_touch",
        "module_state",
        ["contact", "loss_of_touch"],
        ["loss_of_touch", "module_state", "contact"],
        ["pitch", "module_state"],
    ],
)
def test_the_network_reads_its_inputs_in_the_listed_order(inputs):
    config = PolicyConfig(inputs=inputs)
    names = config.input_names
    rng = np.random.default_rng(1)
    weights = rng.normal(size=(2, 4 * len(names), 3))
    policy = GaussianPolicy(weights, config, None, True)
    contact = rng.integers(0, 2, size=(2, 4)).astype(float)
    state = rng.uniform(size=(2, 4))
    pitch = rng.uniform(-1, 1, size=(2, 4))
    parts = {"contact": contact, "module_state": state, "loss_of_touch": 1 - state, "pitch": pitch}
    expected = np.concatenate([parts[name] for name in names], axis=1)
    x, y, lam = NeuralFeedback(policy).respond(contact, state, pitch)
    np.testing.assert_array_equal(x, expected)
    np.testing.assert_allclose(y, np.tanh(np.einsum("bi,bij->bj", expected, weights)), rtol=1e-14)
    np.testing.assert_array_equal(lam, y)
    assert NeuralFeedback(policy).sensor_inputs == config.sensor_inputs


# -- the IMU ----------------------------------------------------------------------------------
SIGMAS = (
    ("accel_noise_std_m_per_s2", "m/s²"),
    ("accel_bias_std_m_per_s2", "m/s²"),
    ("gyro_noise_std_rad_per_s", "rad/s"),
    ("gyro_bias_std_rad_per_s", "rad/s"),
)


@pytest.mark.parametrize(("key", "unit"), SIGMAS)
def test_each_imu_sigma_is_in_zero_to_its_bound_naming_key_and_unit(key, unit):
    assert getattr(ImuConfig(**{key: 0.0}), key) == 0.0
    assert getattr(ImuConfig(**{key: 1000.0}), key) == 1000.0
    for bad in (-1e-9, math.nan, math.inf):
        with pytest.raises(ValueError, match=rf"^imu\.{key} must be >= 0"):
            ImuConfig(**{key: bad})
    with pytest.raises(ValueError, match=rf"^imu\.{key} must be in \[0, 1000\] {unit}, got 1001$"):
        ImuConfig(**{key: 1001.0})


def test_the_imu_filter_gate_and_pitch_range_bounds():
    key = "filter_time_constant_s"
    assert ImuConfig(filter_time_constant_s=MAX_FILTER_TIME_CONSTANT_S)
    assert ImuConfig(filter_time_constant_s=1e-12)
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match=rf"^imu\.{key} must be > 0"):
            ImuConfig(filter_time_constant_s=bad)
    with pytest.raises(ValueError, match=rf"^imu\.{key} must be in \(0, 1e\+09\] s, got 2e\+09$"):
        ImuConfig(filter_time_constant_s=2e9)
    assert ImuConfig(accel_gate=math.inf) and ImuConfig(accel_gate=1e-9)
    for bad in (0.0, -1.0, math.nan):
        with pytest.raises(ValueError, match=r"^imu\.accel_gate must be > 0"):
            ImuConfig(accel_gate=bad)
    assert ImuConfig(pitch_range_deg=180.0) and ImuConfig(pitch_range_deg=0.5)
    for bad in (0.0, -5.0, 180.5, math.nan, math.inf):
        with pytest.raises(ValueError, match=r"^imu\.pitch_range_deg must be in \(0, 180\]"):
            ImuConfig(pitch_range_deg=bad)


def test_the_imu_filter_is_the_complementary_filter_written_out():
    """Noiseless, gate open: θ_t = α (θ_(t-1) + q Δt) + (1 - α) θ_a, clipped input."""
    config = ImuConfig(
        0.0, 0.0, 0.0, 0.0, filter_time_constant_s=0.2, accel_gate=math.inf, pitch_range_deg=10.0
    )
    imu = ImuFilter(config, 2, 0.1, imu_generators([0, 1]))
    assert imu.alpha == pytest.approx(0.2 / 0.3) and imu.batch_size == 2 and imu.n_modules == 2
    imu.reset()
    rng = np.random.default_rng(3)
    pitch = None
    for t in range(6):
        accel = rng.normal(size=(2, 2, 3)) + [0.0, 0.0, 9.81]
        gyro = rng.normal(scale=0.5, size=(2, 2, 3))
        step = imu.update(accel, gyro)
        measured = accelerometer_pitch_rad(accel)
        if t == 0:
            pitch = measured
        else:
            pitch = imu.alpha * (pitch - gyro[..., 1] * 0.1) + (1 - imu.alpha) * measured
        np.testing.assert_allclose(step.pitch_rad, pitch, rtol=1e-12, atol=1e-15)
        np.testing.assert_array_equal(step.accel_m_per_s2, accel)
        np.testing.assert_array_equal(step.true_gyro_rad_per_s, gyro)
        np.testing.assert_allclose(
            step.pitch_input, np.clip(pitch / math.radians(10.0), -1, 1), rtol=1e-12
        )
    with pytest.raises(ValueError, match=r"shape \(2, 2, 3\)"):
        imu.update(np.zeros((1, 2, 3)), np.zeros((2, 2, 3)))
    with pytest.raises(ValueError, match="need 2 generators, got 1"):
        imu.reseed(imu_generators([5]))


def test_the_imu_bias_is_drawn_per_episode_and_the_filter_restarts():
    config = ImuConfig(
        accel_noise_std_m_per_s2=0.0,
        gyro_noise_std_rad_per_s=0.0,
        accel_bias_std_m_per_s2=0.3,
        gyro_bias_std_rad_per_s=0.02,
    )
    imu = ImuFilter(config, 3, 0.05, imu_generators([4, 9], episode=2))
    np.testing.assert_array_equal(imu.accel_bias_m_per_s2, np.zeros((2, 3, 3)))
    imu.reset()
    for b, seed in enumerate((4, 9)):
        draw = imu_generators([seed], episode=2)[0].standard_normal((2, 3, 3))
        np.testing.assert_array_equal(imu.accel_bias_m_per_s2[b], 0.3 * draw[0])
        np.testing.assert_array_equal(imu.gyro_bias_rad_per_s[b], 0.02 * draw[1])
    level = np.broadcast_to([0.0, 0.0, 9.81], (2, 3, 3)).copy()
    first = imu.update(level, np.zeros((2, 3, 3)))
    np.testing.assert_array_equal(first.accel_m_per_s2, level + imu.accel_bias_m_per_s2)
    np.testing.assert_array_equal(first.pitch_rad, first.accel_pitch_rad)
    imu.update(level, np.zeros((2, 3, 3)))
    imu.reseed(imu_generators([4, 9], episode=2))
    imu.reset()  # the same episode again: the same bias, θ from the first reading again
    again = imu.update(level, np.zeros((2, 3, 3)))
    np.testing.assert_array_equal(again.pitch_rad, first.pitch_rad)
    for bad in (
        {"n_modules": 0},
        {"control_step_s": 0.0},
        {"control_step_s": math.nan},
        {"rngs": []},
    ):
        arguments = {
            "config": config,
            "n_modules": 3,
            "control_step_s": 0.05,
            "rngs": imu_generators([1]),
        } | bad
        with pytest.raises(ValueError):
            ImuFilter(**arguments)


# -- the targets' leaky integrator -------------------------------------------------------------
def test_the_leaky_integrator_is_eq4_with_a_tau_per_column():
    integrator = LeakyIntegrator(np.array([[1.0, 4.0, 10.0]]), batch_size=2)
    np.testing.assert_allclose(integrator.gain, -np.expm1(-1 / np.array([1.0, 4.0, 10.0])))
    np.testing.assert_array_equal(integrator.state, np.zeros((2, 3)))
    held = np.array([[0.5, -2.0, 1.0], [3.0, 0.25, -0.5]])
    for t in range(1, 6):
        u = integrator.update(held)
        expected = np.clip(held, -1, 1) * -np.expm1(-t / np.array([1.0, 4.0, 10.0]))
        np.testing.assert_allclose(u, expected, rtol=1e-12)
    u[...] = 7.0  # a copy
    assert integrator.state.max() <= 1.0
    integrator.reset()
    np.testing.assert_array_equal(integrator.state, 0.0)
    for bad in ([1.0, 0.0], [math.nan], [-2.0]):
        with pytest.raises(ValueError, match="tau_steps"):
            LeakyIntegrator(np.array(bad))
    with pytest.raises(ValueError, match="batch_size must be >= 1, got 0"):
        LeakyIntegrator(np.ones(2), 0)


# -- the controller's IMU path and its feedback targets ----------------------------------------
class _Held:
    """A high level whose λ is held at a given value (B, width), reading what it is given."""

    def __init__(self, lam: np.ndarray, sensor_inputs: tuple[str, ...] = ()) -> None:
        self.lam = lam
        self.n_outputs = lam.shape[1]
        self.drives_offset = False
        self.needs_phase = False
        self.sensor_inputs = sensor_inputs
        self.clock_inputs = ()
        self.pitch = []

    def reset(self) -> None:
        self.pitch.clear()

    def respond(self, contact, module_state, pitch_input=None):
        self.pitch.append(pitch_input)
        return module_state, self.lam, self.lam.copy()

    def modulate(self, force_n, contact, module_state):
        return None


def _imu(batch: int, modules: int) -> ImuFilter:
    return ImuFilter(ImuConfig(0.0, 0.0, 0.0, 0.0), modules, 0.05, imu_generators(range(batch)))


def _still(batch: int, modules: int, pitch: float) -> tuple[np.ndarray, np.ndarray]:
    accel = np.zeros((batch, modules, 3))
    accel[..., 0], accel[..., 2] = 9.81 * math.sin(pitch), 9.81 * math.cos(pitch)
    return accel, np.zeros((batch, modules, 3))


def test_the_controller_filters_the_imu_and_hands_the_pitch_to_its_high_level():
    from proleg.control import Controller, ControllerConfig, OpenLoop

    feedback = _Held(np.zeros((2, 3)), sensor_inputs=("pitch",))
    controller = Controller(ControllerConfig(), 3, 4, feedback, 2, imu=_imu(2, 4))
    force = np.ones((2, 4))
    controller.step(force, _still(2, 4, 0.2))
    step = controller.last
    np.testing.assert_allclose(step.imu.pitch_rad, 0.2, rtol=1e-12)
    np.testing.assert_array_equal(feedback.pitch[0], step.imu.pitch_input)
    np.testing.assert_allclose(feedback.pitch[0], 0.2 / math.radians(45.0), rtol=1e-12)
    assert step.targets is None and step.step == 0 and controller.t == 1
    with pytest.raises(ValueError, match="needs its readings"):
        controller.step(force)
    with pytest.raises(ValueError, match=r"'pitch'.*robot\.imu = true"):
        Controller(ControllerConfig(), 3, 4, feedback, 2)
    with pytest.raises(ValueError, match="IMU filter is for 1 robots of 4 modules.*2 of 4"):
        Controller(ControllerConfig(), 3, 4, feedback, 2, imu=_imu(1, 4))
    # an IMU nobody reads is still filtered, and the controller without one reads none
    plain = Controller(ControllerConfig(), 3, 4, OpenLoop(3), 2, imu=_imu(2, 4))
    plain.step(force, _still(2, 4, -0.1))
    np.testing.assert_allclose(plain.last.imu.pitch_rad, -0.1, rtol=1e-12)
    assert plain.sense_imu(_still(2, 4, 0.0)) is not None
    none = Controller(ControllerConfig(), 3, 4, OpenLoop(3), 2)
    assert none.sense_imu(None) is None
    none.step(force, _still(2, 4, 0.3))
    assert none.last.imu is None


def test_a_j_output_high_level_under_two_targets_drives_the_offset_and_rests_the_other():
    from proleg.control import Controller, ControllerConfig, SinusoidalGenerator

    config = ControllerConfig(feedback=["amplitude", "offset"], amplitude_gain=0.5)
    lam = np.array([[0.5, -1.0, 0.25]])
    controller = Controller(config, 3, 4, _Held(lam), 1)
    assert controller.n_outputs == 6
    sine = SinusoidalGenerator.uniform(3, 20.0, 20, 120.0)
    gain = 1 - math.exp(-1 / 5.0)
    offset = np.zeros((1, 3))
    for t in range(4):
        target = controller.step(np.ones((1, 4)))
        offset += gain * (sine.amplitude_rad * lam - offset)
        np.testing.assert_allclose(target, sine.step(t) + offset, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(controller.last.offset_rad, offset, rtol=1e-12)
        np.testing.assert_array_equal(controller.last.targets["amplitude"], 0.0)
        np.testing.assert_array_equal(controller.last.sensory_input, lam)


def test_two_targets_of_a_full_width_high_level_each_take_their_block():
    from proleg.control import Controller, ControllerConfig, SinusoidalGenerator

    config = ControllerConfig(feedback=["amplitude", "offset"], amplitude_gain=0.5,
                              amplitude_tau_steps=2.0)  # fmt: skip
    lam = np.array([[1.0, 0.5, -0.5, 0.2, 0.0, -0.4], [0.0, 0.0, 0.0, 1.0, 1.0, 1.0]])
    controller = Controller(config, 3, 4, _Held(lam), 2)
    sine = SinusoidalGenerator.uniform(3, 20.0, 20, 120.0)
    u, offset = np.zeros((2, 3)), np.zeros((2, 3))
    for t in range(5):
        target = controller.step(np.ones((2, 4)))
        u += (1 - math.exp(-1 / 2.0)) * (lam[:, :3] - u)
        offset += (1 - math.exp(-1 / 5.0)) * (sine.amplitude_rad * lam[:, 3:] - offset)
        expected = sine.step(t) * (1 + 0.5 * u) + offset
        np.testing.assert_allclose(target, expected, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(controller.last.targets["amplitude"], u, rtol=1e-12)
        np.testing.assert_allclose(controller.last.targets["offset"], offset, rtol=1e-12)
    with pytest.raises(ValueError, match=r"5 outputs for 3 joints and the 2 targets .*expected 6"):
        Controller(config, 3, 4, _Held(np.zeros((1, 5))), 1)
    with pytest.raises(ValueError, match=r"^feedback has 4 outputs for 3 joints$"):
        Controller(ControllerConfig(), 3, 4, _Held(np.zeros((1, 4))), 1)


def test_a_local_rule_under_targets_reaches_the_generator():
    from proleg.control import Controller, ControllerConfig, PhaseOscillatorChain

    config = ControllerConfig(generator="phase_oscillator", feedback=["offset", "phase"])
    rule = Tegotae(3, rest_force_n=1.0, gain_per_step=0.2)
    controller = Controller(config, 3, 4, rule, 1)
    chain = PhaseOscillatorChain(np.full(3, np.deg2rad(20.0)), 20, np.deg2rad(120.0))
    force = np.array([[1.0, 2.0, 0.0, 1.0]])
    for t in range(4):
        target = controller.step(force)
        expected = chain.step(t, 0.2 * joint_load(force, 1.0))
        np.testing.assert_allclose(target, expected, rtol=1e-12, atol=1e-15)
    with pytest.raises(ValueError, match=r"^Tegotae feeds the oscillators' phases.*'hopf'"):
        Controller(ControllerConfig(generator="hopf"), 3, 4, rule, 1)
    amplitude = TouchAmplitude(3, 1, gain=1.0, tau_steps=1.0)
    scaled = Controller(ControllerConfig(feedback=["offset", "amplitude"]), 3, 4, amplitude, 1)
    plain = Controller(ControllerConfig(), 3, 4, TouchAmplitude(3, 1, 1.0, 1.0), 1)
    off = np.zeros((1, 4))  # every pad in the air
    np.testing.assert_array_equal(scaled.step(off), plain.step(off))
    share = 1 - math.exp(-1.0)
    np.testing.assert_allclose(scaled.step(off), plain.step(off))
    sine = make_sine()
    np.testing.assert_allclose(plain.step(off), sine.step(2) * (1 + (1 - (1 - share) ** 3)))


def make_sine():
    from proleg.control import SinusoidalGenerator

    return SinusoidalGenerator.uniform(3, 20.0, 20, 120.0)


# -- the ODE generators: their settings and their modulated ODEs --------------------------------
def test_expm_of_zero_and_of_a_nilpotent_matrix():
    from proleg.control.generators import expm

    np.testing.assert_array_equal(expm(np.zeros((3, 3))), np.eye(3))
    nilpotent = np.array([[0.0, 40.0, 3.0], [0.0, 0.0, -20.0], [0.0, 0.0, 0.0]])
    exact = np.eye(3) + nilpotent + nilpotent @ nilpotent / 2  # M³ = 0
    np.testing.assert_allclose(expm(nilpotent), exact, rtol=1e-13, atol=1e-12)


@pytest.mark.parametrize("kind", ["sine", "phase_oscillator", "hopf", "matsuoka"])
def test_make_generator_takes_one_joint_and_refuses_none(kind):
    from proleg.control import make_generator

    generator = make_generator(kind, 1, 20.0, 20, 120.0, batch_size=2)
    assert generator.n_joints == 1
    assert generator.step(0).shape[1] == 1
    if kind != "sine":
        with pytest.raises(ValueError, match=r"^n_joints must be >= 1, got 0$"):
            make_generator(kind, 0, 20.0, 20, 120.0)


def test_the_chains_coupling_and_substeps():
    from proleg.control import PhaseOscillatorChain, make_generator

    chain = make_generator("phase_oscillator", 3, 20.0, 20, 120.0, 1, 0.0)
    assert chain.coupling == 0.0 and chain.substeps == 2 and chain.h == 0.5
    assert make_generator("phase_oscillator", 3, 20.0, 20, 120.0).coupling == 0.5
    for bad in (-0.1, math.nan, math.inf):
        with pytest.raises(ValueError, match=r"^coupling_per_step must be >= 0"):
            PhaseOscillatorChain(np.ones(3), 20, 1.0, coupling_per_step=bad)


@pytest.mark.parametrize("kind", ["phase_oscillator", "hopf"])
def test_settings_of_one_start_replay_their_own_free_run(kind):
    """Chains that start alike but run at other periods each follow eq. 1 at their own T."""
    from proleg.control import make_generator

    for period in (20, 40, 13):
        generator = make_generator(kind, 4, 20.0, period, 90.0)
        t = np.arange(3 * period)[:, None]
        eq1 = np.deg2rad(20.0) * np.sin(2 * np.pi * t / period + np.arange(1, 5) * np.pi / 2)
        outputs = np.array([generator.step(k)[0] for k in range(3 * period)])
        np.testing.assert_allclose(outputs, eq1, atol=1e-9)


def _modulated_reference(generator, frequency, lag):
    """The state after one step under held feedback, by RK4 on the ODE written out."""
    generator.modulate(frequency, lag)
    return rk4(generator.derivative, generator.state.copy(), 1.0, 256)


@pytest.mark.parametrize("kind", ["phase_oscillator", "hopf"])
def test_each_chain_under_feedback_follows_its_modulated_ode(kind):
    """One step under held feedback, at 64 substeps: RK4 on the ODE written out."""
    from proleg.control import HopfChain, PhaseOscillatorChain

    rng = np.random.default_rng(2)
    frequency = rng.uniform(0.6, 1.6, size=(2, 4))
    lag = rng.uniform(-0.6, 0.6, size=(2, 3))
    cls = PhaseOscillatorChain if kind == "phase_oscillator" else HopfChain
    generator = cls(np.full(4, np.deg2rad(20.0)), 20, np.deg2rad(120.0), 2, substeps=64)
    tolerance = 1e-3
    generator.state = generator.state + rng.uniform(-0.1, 0.1, generator.state.shape)
    start = generator.state.copy()
    for f, d in ((frequency, None), (None, lag), (frequency, lag)):
        generator.state = start.copy()
        expected = _modulated_reference(generator, f, d)
        generator.step(generator.t)
        np.testing.assert_allclose(generator.state, expected, atol=tolerance)
        # and the feedback mattered: unmodulated, the step lands elsewhere
        generator.state = start.copy()
        generator.modulate(None, None)
        plain = rk4(generator.derivative, start.copy(), 1.0, 256)
        assert np.abs(plain - expected).max() > 4 * tolerance
        generator.step(generator.t)


# -- the controller's settings: every message whole, every bound on both sides ----------------
TARGETS = "offset, amplitude, phase_difference, phase"


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        (
            {"touch_threshold_n": 2e5},
            "controller.touch_threshold_n must be in [0, 100000] N, got 200000",
        ),
        (
            {"filter_k": 2000},
            "controller.filter_k must be in [1, 1000] periods, got 2000",
        ),
        (
            {"phase_difference_deg": 400.0},
            "controller.phase_difference_deg must be in [-360, 360] °, got 400",
        ),
        (
            {"period_steps": 2_000_000},
            "controller.period_steps must be in (0, 1000000] steps, got 2000000",
        ),
        (
            {"tau_steps": 2e6},
            "controller.tau_steps must be in (0, 1000000] steps, got 2000000",
        ),
        (
            {"amplitude_tau_steps": 2e6},
            "controller.amplitude_tau_steps must be in (0, 1000000] steps, got 2000000",
        ),
        (
            {"phase_difference_tau_steps": 2e6},
            "controller.phase_difference_tau_steps must be in (0, 1000000] steps, got 2000000",
        ),
        (
            {"phase_tau_steps": 2e6},
            "controller.phase_tau_steps must be in (0, 1000000] steps, got 2000000",
        ),
        (
            {"phase_gain": 1.0},
            "controller.phase_gain must be in [0, 1), got 1.0",
        ),
        (
            {"phase_gain": -0.1},
            "controller.phase_gain must be in [0, 1), got -0.1",
        ),
        (
            {"phase_gain": math.nan},
            "controller.phase_gain must be in [0, 1), got nan",
        ),
        (
            {"amplitude_gain": 1.5},
            "controller.amplitude_gain must be in [0, 1], got 1.5",
        ),
        (
            {"amplitude_gain": math.inf},
            "controller.amplitude_gain must be in [0, 1], got inf",
        ),
        (
            {"phase_difference_gain_deg": 200.0},
            "controller.phase_difference_gain_deg must be in [0, 180], got 200.0",
        ),
        (
            {"feedback": "offset"},
            f"controller.feedback must be a list of {TARGETS}, got 'offset'",
        ),
        (
            {"feedback": 3},
            f"controller.feedback must be a list of {TARGETS}, got 3",
        ),
        (
            {"feedback": ["offset", "offset"]},
            f"controller.feedback must list distinct targets of {TARGETS} (at least "
            f"one), got ['offset', 'offset']",
        ),
        (
            {"feedback": []},
            f"controller.feedback must list distinct targets of {TARGETS} (at least one), got []",
        ),
        (
            {"feedback": ["speed"]},
            f"controller.feedback must list distinct targets of {TARGETS} (at least "
            f"one), got ['speed']",
        ),
        (
            {"feedback": ["phase"]},
            "controller.feedback lists 'phase' (each oscillator's frequency), but "
            "controller.generator = 'sine' has no phase of its own (eq. 1's is "
            "2πt/T): use 'phase_oscillator', 'hopf', 'matsuoka'",
        ),
        (
            {"feedback": ["phase_difference"], "generator": "matsuoka"},
            "controller.feedback lists 'phase_difference', but "
            "controller.generator = 'matsuoka' has no coupling between joints to "
            "shift: use 'sine', 'phase_oscillator', 'hopf'",
        ),
        (
            {
                "feedback": ["phase_difference"],
                "generator": "phase_oscillator",
                "phase_oscillator_coupling_per_step": 0.0,
            },
            "controller.feedback lists 'phase_difference', but the phase "
            "oscillators are uncoupled "
            "(controller.phase_oscillator_coupling_per_step = 0): no coupling "
            "between joints to shift",
        ),
    ],
)
def test_each_controller_setting_out_of_range_is_refused_with_its_whole_message(settings, message):
    from proleg.control.controller import ControllerConfig

    with pytest.raises(ValueError) as error:
        ControllerConfig(**settings)
    assert str(error.value) == message


@pytest.mark.parametrize(
    "settings",
    [
        {"touch_threshold_n": 1e5},
        {"touch_threshold_n": 0.0},
        {"filter_k": 1000},
        {"phase_difference_deg": 360.0},
        {"phase_difference_deg": -360.0},
        {"period_steps": 1_000_000},
        {"tau_steps": 1e6},
        {"phase_gain": 0.0},
        {"amplitude_gain": 1.0},
        {"amplitude_gain": 0.0},
        {"phase_difference_gain_deg": 180.0},
        {"feedback": ["phase"], "generator": "hopf"},
        {"feedback": ["phase"], "generator": "matsuoka"},
        {"feedback": ["phase"], "generator": "phase_oscillator"},
        {"feedback": ["phase_difference"], "generator": "sine"},
        {"feedback": ["phase_difference"], "generator": "hopf"},
        {"feedback": ("offset", "amplitude", "phase_difference")},
    ],
)
def test_the_controller_settings_on_their_bounds_are_accepted(settings):
    from proleg.control.controller import ControllerConfig

    config = ControllerConfig(**settings)
    assert isinstance(config.feedback, tuple)


def test_the_gait_phase_input_is_eq1s_phase_of_each_module_for_every_robot():
    from proleg.control import Controller, ControllerConfig, OpenLoop

    config = ControllerConfig(period_steps=20, phase_difference_deg=120.0)
    controller = Controller(config, 6, 7, OpenLoop(6), batch_size=3)
    theta = math.radians(120.0)
    for t in (0, 1, 7, 19, 20, 27, 413):
        value = controller.gait_phase_input(t)
        residue = t % 20
        expected = [math.sin(2 * math.pi * residue / 20 + m * theta) for m in range(1, 8)]
        assert value.shape == (3, 7)
        np.testing.assert_allclose(value, np.tile(expected, (3, 1)), rtol=0, atol=1e-12)
    assert controller.gait_phase_input(27) is controller.gait_phase_input(7)  # kept per residue
    assert controller.gait_phase_input(7) is not controller.gait_phase_input(8)
