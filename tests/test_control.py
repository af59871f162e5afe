"""The controller stack (eqs. 1-9) against hand-computed values and obvious loops."""

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

from helpers import PAPER_LEARNER, PAPER_POLICY
from proleg.control import (
    BehaviourAdapter,
    Controller,
    ControllerConfig,
    GaussianPolicy,
    NeuralFeedback,
    OpenLoop,
    PolicyConfig,
    SensorFilter,
    SinusoidalGenerator,
    TouchReflex,
    instantaneous_contact,
)
from proleg.control.policy import log_density, mean_output
from proleg.formats.policy_file import PolicyFile, PolicyFileError, load_policy, save_policy
from proleg.learners import EpisodicReinforce, LearnerConfig
from proleg.learners.learner import eligibility_increment


def test_control_imports_no_simulator():
    code = "import sys, proleg.control, proleg.formats.policy_file; print('mujoco' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


@pytest.mark.parametrize(
    "package", ["proleg.control", "proleg.learners", "proleg.formats", "proleg.robot.drive_loop"]
)
def test_the_numpy_layers_load_neither_gymnasium_nor_mujoco(package):
    # the check, for the controller and for the layers a real robot needs with it
    code = (
        f"import sys, {package}; "
        "assert not any(m.startswith(('gymnasium', 'mujoco')) for m in sys.modules), "
        "sorted(m for m in sys.modules if m.startswith(('gymnasium', 'mujoco')))"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


# eq. 1 ---------------------------------------------------------------------------------------
def test_generator_hand_values():
    gen = SinusoidalGenerator.uniform(
        6, amplitude_deg=20, period_steps=20, phase_difference_deg=120
    )
    a = np.deg2rad(20)
    phi = gen.joint_angles_rad(5, np.zeros((1, 6)))
    # joint 1 at t = 5: A sin(2π·5/20 + 1·2π/3) = A sin(π/2 + 2π/3) = A cos(2π/3) = -A/2
    assert phi[0, 0] == pytest.approx(-a / 2)
    # joint 3 at t = 5: A sin(π/2 + 2π) = A
    assert phi[0, 2] == pytest.approx(a)
    offset = np.full((2, 6), 0.1)
    assert np.allclose(gen.joint_angles_rad(5, offset), phi + 0.1)


@pytest.mark.parametrize("period_steps", [20, 37, 20.5])
def test_the_generator_does_not_drift_over_any_length(period_steps):
    """Eq. 1's phase is reduced mod T (as the C export does): t and t + kT give the same bits.

    Unreduced, 2π t/T rounds worse as t grows: 9e-12 rad at 10^6 steps, 5.5e-11 at 10^7,
    past the export's documented 1e-12.
    """
    gen = SinusoidalGenerator.uniform(6, 20, period_steps, 100)
    whole_periods = 2 * period_steps  # an integer number of steps for T = 20.5 too
    for far in (10**6, 10**7, 10**9):
        start = int(far // whole_periods * whole_periods)
        for t in range(int(whole_periods)):
            np.testing.assert_array_equal(gen.oscillation_rad(start + t), gen.oscillation_rad(t))
    shift = np.full((1, 5), 0.1)
    np.testing.assert_array_equal(
        gen.shifted_oscillation_rad(int(10**7 // whole_periods * whole_periods) + 3, shift),
        gen.shifted_oscillation_rad(3, shift),
    )


@pytest.mark.parametrize("period_steps", [20, 37, 20.5])
def test_the_generator_step_kept_per_residue_is_oscillation_to_the_bit(period_steps):
    """``step`` keeps one row per t mod T (whole T): the bits of ``oscillation_rad(t)``."""
    gen = SinusoidalGenerator.uniform(6, 20, period_steps, 120)
    kept = float(period_steps).is_integer()
    for t in [*range(3 * 41), 10**6 + 7]:
        row = gen.step(t)
        assert row.shape == (1, 6) and row.flags.writeable != kept
        np.testing.assert_array_equal(row[0], gen.oscillation_rad(t))
    assert len(gen._steps) == (int(period_steps) if kept else 0)


def test_positive_phase_runs_wave_tail_to_head():
    gen = SinusoidalGenerator.uniform(6, 20, 20, 120)
    lag = 120 / 360 * 20  # steps by which joint i+1 leads joint i
    angles = np.array([gen.oscillation_rad(t) for t in range(200)])
    peak_joint2 = np.argmax(angles[20:40, 1]) + 20
    peak_joint1 = np.argmax(angles[peak_joint2 : peak_joint2 + 20, 0]) + peak_joint2
    assert peak_joint1 - peak_joint2 == pytest.approx(lag, abs=1)


# eqs. 2-3 ------------------------------------------------------------------------------------
def test_threshold_eq2():
    s = instantaneous_contact(np.array([0.0, 0.5, 0.51, 4.0]), threshold_n=0.5)
    assert s.tolist() == [0.0, 0.0, 1.0, 1.0]


@pytest.mark.parametrize("k", [1, 2])
def test_filter_matches_window_sum_eq3(k):
    rng = np.random.default_rng(3)
    period, batch, n = 4, 3, 5
    forces = rng.choice([0.0, 2.0], p=[0.85, 0.15], size=(300, batch, n))
    forces[100:140, 0, :] = 0.0  # a long loss of touch
    filt = SensorFilter(n, 0.5, period, k, batch)
    history = [np.ones((batch, n))] * (k * period)  # the window starts full of ones
    for force in forces:
        s, state = filt.step(force)
        history.append(s)
        window = np.sum(history[-(k * period + 1) :], axis=0)
        np.testing.assert_array_equal(state, (window > 0).astype(float))
    assert filt.window_steps == k * period


def test_filter_starts_in_periodic_touch():
    filt = SensorFilter(2, 0.5, period_steps=3, k=1)
    states = [filt.step(np.zeros((1, 2)))[1][0, 0] for _ in range(5)]
    assert states == [1.0, 1.0, 1.0, 0.0, 0.0]  # S = 1 while the window t-kT..t holds a 1


# eq. 4 ---------------------------------------------------------------------------------------
def test_adapter_exact_discretisation():
    amp = np.deg2rad(np.full(6, 20.0))
    adapter = BehaviourAdapter(amp, tau_steps=5)
    lam = np.full((1, 6), 0.5)
    first = adapter.step(lam)
    assert first[0, 0] == pytest.approx((1 - np.exp(-1 / 5)) * amp[0] * 0.5)
    for _ in range(9):
        omega = adapter.step(lam)
    # constant input: Ω(t) = A λ (1 - e^(-t/τ)) at integer t, the continuous solution
    assert omega[0, 0] == pytest.approx(amp[0] * 0.5 * (1 - np.exp(-10 / 5)))


def test_adapter_clips_input_and_leaks_back():
    amp = np.deg2rad(np.full(2, 20.0))
    adapter = BehaviourAdapter(amp, tau_steps=1e-9)
    assert np.allclose(adapter.step(np.array([[3.0, -3.0]])), [[amp[0], -amp[1]]])
    slow = BehaviourAdapter(amp, tau_steps=5)
    slow.step(np.ones((1, 2)))
    for _ in range(100):
        omega = slow.step(np.zeros((1, 2)))
    assert np.all(np.abs(omega) < 1e-6)


# eqs. 5-9 ------------------------------------------------------------------------------------
def test_eq5_printed_is_minus_tanh_half():
    net = np.linspace(-3, 3, 13)
    printed = (1 - np.exp(net)) / (1 + np.exp(net))
    np.testing.assert_allclose(printed, -np.tanh(net / 2), atol=1e-12)
    weights = np.array([[[0.3], [-0.7]]])
    assert mean_output(weights, np.array([[1.0, 1.0]]))[0, 0] == pytest.approx(np.tanh(-0.4))


def test_eq9_is_log_likelihood_gradient():
    rng = np.random.default_rng(0)
    sigma = 0.1
    weights = rng.normal(0, 0.5, size=(1, 7, 6))
    x = rng.integers(0, 2, size=(1, 7)).astype(float)
    lam = mean_output(weights, x) + sigma * rng.standard_normal((1, 6))

    def ln_g(w):
        return log_density(lam, mean_output(w, x), sigma)[0]

    numeric = np.zeros_like(weights)
    eps = 1e-6
    for idx in np.ndindex(weights.shape):
        plus, minus = weights.copy(), weights.copy()
        plus[idx] += eps
        minus[idx] -= eps
        numeric[idx] = (ln_g(plus) - ln_g(minus)) / (2 * eps)
    analytic = eligibility_increment(x, mean_output(weights, x), lam) / sigma**2
    np.testing.assert_allclose(analytic, numeric, rtol=1e-5, atol=1e-6)


def test_one_reinforce_step_raises_expected_reward():
    # A one-step bandit: x = 1, reward 1 - mean((λ - 0.5)²); E[r] = 1 - mean((y - .5)²) - σ².
    batch, sigma = 4000, 0.1
    config = dataclasses.replace(PAPER_POLICY, exploration_std=sigma)
    rngs = [np.random.default_rng(i) for i in range(batch)]
    weights = np.tile(np.array([[[-0.2, 0.1]]]), (batch, 1, 1))
    policy = GaussianPolicy(weights, config, rngs)
    learner = EpisodicReinforce(
        dataclasses.replace(PAPER_LEARNER, learning_rate=0.5), weights.shape
    )
    x, y, lam = policy.act(np.ones((batch, 1)))
    learner.accumulate(x, y, lam)
    reward = 1 - np.mean((lam - 0.5) ** 2, axis=1)
    new = learner.update(weights, reward).mean(axis=0, keepdims=True)

    def expected(w):
        return 1 - np.mean((np.tanh(w[0, 0]) - 0.5) ** 2) - sigma**2

    assert expected(new) > expected(weights[:1]) + 1e-3


def test_moving_average_baseline():
    learner = EpisodicReinforce(
        dataclasses.replace(PAPER_LEARNER, baseline="moving_average", baseline_decay=0.5),
        (1, 1, 1),
    )
    weights = np.zeros((1, 1, 1))
    learner.accumulate(np.ones((1, 1)), np.zeros((1, 1)), np.ones((1, 1)))
    weights = learner.update(weights, np.array([1.0]))  # b was 0: Δw = 0.1 · 1 · 1
    assert weights[0, 0, 0] == pytest.approx(0.1)
    assert learner.baseline[0] == pytest.approx(1.0)
    learner.accumulate(np.ones((1, 1)), np.zeros((1, 1)), np.ones((1, 1)))
    weights = learner.update(weights, np.array([1.0]))  # r - b = 0: no change
    assert weights[0, 0, 0] == pytest.approx(0.1)


def test_deterministic_policy_removes_noise():
    weights = np.random.default_rng(0).normal(size=(2, 7, 6))
    policy = GaussianPolicy(weights, PAPER_POLICY, deterministic=True)
    x, y, lam = policy.act(np.ones((2, 7)))
    np.testing.assert_array_equal(y, lam)


def test_bias_unit():
    config = dataclasses.replace(PAPER_POLICY, use_bias=True)
    policy = GaussianPolicy.random(7, 6, config, [np.random.default_rng(0)])
    assert policy.weights.shape == (1, 8, 6)
    x, _, _ = policy.act(np.zeros((1, 7)))
    assert x[0, -1] == 1.0


# reflex --------------------------------------------------------------------------------------
def test_reflex_fires_on_bridged_dip():
    reflex = TouchReflex(6)
    contact = np.array([[1, 1, 0, 0, 0, 1, 1], [1, 1, 1, 1, 1, 1, 1]], dtype=float)
    _, _, lam = reflex.respond(contact, contact)
    # joint i between pads i and i+1: joints 3 and 4 have both neighbours free, pads on each side
    assert lam[0].tolist() == [0, 0, 1, 1, 0, 0]
    assert lam[1].tolist() == [0] * 6


# Fig. 1: the controller, batched against a loop ------------------------------------------------
def _controllers(batch, deterministic=False):
    config = ControllerConfig()
    weights = np.random.default_rng(42).normal(0, 0.5, size=(batch, 7, 6))
    rngs = [np.random.default_rng(100 + b) for b in range(batch)]
    policy = GaussianPolicy(weights, PAPER_POLICY, rngs, deterministic)
    batched = Controller(config, 6, 7, NeuralFeedback(policy), batch)
    singles = [
        Controller(
            config,
            6,
            7,
            NeuralFeedback(
                GaussianPolicy(
                    weights[b : b + 1],
                    PAPER_POLICY,
                    [np.random.default_rng(100 + b)],
                    deterministic,
                )
            ),
            1,
        )
        for b in range(batch)
    ]
    return batched, singles


def test_batched_controller_equals_loop_bit_for_bit():
    batch = 4
    batched, singles = _controllers(batch)
    forces = np.random.default_rng(1).choice([0.0, 3.0], size=(120, batch, 7))
    for force in forces:
        targets = batched.step(force)
        for b, single in enumerate(singles):
            np.testing.assert_array_equal(targets[b : b + 1], single.step(force[b : b + 1]))
            for name in ("module_state", "mean", "sensory_input", "offset_rad"):
                np.testing.assert_array_equal(
                    getattr(batched.last, name)[b : b + 1], getattr(single.last, name)
                )


def test_open_loop_controller_is_plain_sine():
    controller = Controller(ControllerConfig(), 6, 7, OpenLoop(6), 1)
    gen = SinusoidalGenerator.uniform(6, 20, 20, 120)
    for t in range(30):
        target = controller.step(np.full((1, 7), 2.0))
        np.testing.assert_allclose(target[0], gen.oscillation_rad(t))
    controller.reset()
    assert controller.t == 0


# policy file ---------------------------------------------------------------------------------
def test_policy_file_round_trip(tmp_path):
    weights = np.random.default_rng(5).normal(size=(7, 6))
    path = save_policy(tmp_path / "p.json", PolicyFile(weights, metadata={"seed": 5}))
    loaded = load_policy(path)
    np.testing.assert_array_equal(loaded.weights, weights)
    assert loaded.metadata == {"seed": 5}
    a = GaussianPolicy(weights[None], PolicyConfig(), deterministic=True)
    b = GaussianPolicy(loaded.weights[None], loaded.policy, deterministic=True)
    state = np.random.default_rng(0).integers(0, 2, size=(1, 7)).astype(float)
    np.testing.assert_array_equal(a.act(state)[2], b.act(state)[2])


def test_policy_file_errors(tmp_path):
    path = save_policy(tmp_path / "p.json", PolicyFile(np.zeros((7, 6))))
    text = path.read_text()
    (tmp_path / "cut.json").write_text(text[: len(text) // 2])
    with pytest.raises(PolicyFileError, match="cut.json.*truncated"):
        load_policy(tmp_path / "cut.json")
    doc = json.loads(text)
    doc["format_version"] = 99
    (tmp_path / "v.json").write_text(json.dumps(doc))
    with pytest.raises(PolicyFileError, match="v.json.*format_version 99"):
        load_policy(tmp_path / "v.json")
    doc["format_version"] = 1
    doc["n_inputs"] = 8
    (tmp_path / "s.json").write_text(json.dumps(doc))
    with pytest.raises(PolicyFileError, match="s.json.*shape"):
        load_policy(tmp_path / "s.json")
    with pytest.raises(PolicyFileError, match="no such policy file"):
        load_policy(tmp_path / "missing.json")


# bad input -----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("make", "name"),
    [
        (lambda: ControllerConfig(period_steps=0), "period_steps"),
        (lambda: ControllerConfig(filter_k=0), "filter_k"),
        (lambda: ControllerConfig(tau_steps=0), "tau_steps"),
        (lambda: PolicyConfig(exploration_std=0), "exploration_std"),
        (lambda: SensorFilter(7, 0.5, period_steps=-1, k=1), "period_steps"),
        (lambda: SensorFilter(7, 0.5, period_steps=20, k=0), "k"),
        (lambda: BehaviourAdapter(np.ones(6), tau_steps=-1), "tau_steps"),
        (lambda: SinusoidalGenerator.uniform(6, 20, 0, 120), "period_steps"),
        (lambda: LearnerConfig(learning_rate=0), "learning_rate"),
    ],
)
def test_bad_parameters_name_themselves(make, name):
    with pytest.raises(ValueError, match=name):
        make()


def test_bad_arrays_are_refused():
    controller = Controller(ControllerConfig(), 6, 7, OpenLoop(6), 2)
    with pytest.raises(ValueError, match=r"force_n must have shape \(2, 7\)"):
        controller.step(np.zeros((2, 6)))
    with pytest.raises(ValueError, match="force_n contains NaN"):
        controller.step(np.full((2, 7), np.nan))
    adapter = BehaviourAdapter(np.ones(6), 5)
    with pytest.raises(ValueError, match="sensory_input"):
        adapter.step(np.zeros((1, 5)))
    with pytest.raises(ValueError, match="rngs"):
        GaussianPolicy(np.zeros((2, 7, 6)), PolicyConfig(), [np.random.default_rng(0)])


def test_parameter_exploration_step_raises_expected_reward():
    # The same bandit, exploring in weight space: w̃ = w + σ ε once per episode, λ = y(w̃).
    batch, sigma = 4000, 0.1
    config = PolicyConfig(exploration_std=sigma, exploration="parameter")
    weights = np.tile(np.array([[[-0.2, 0.1]]]), (batch, 1, 1))
    policy = GaussianPolicy(weights, config, [np.random.default_rng(i) for i in range(batch)])
    learner = EpisodicReinforce(
        dataclasses.replace(PAPER_LEARNER, learning_rate=0.5), weights.shape
    )
    policy.reset()
    x, y, lam = policy.act(np.ones((batch, 1)))
    np.testing.assert_array_equal(y, np.tanh(weights + policy.perturbation)[:, 0])
    learner.accumulate(x, y, lam)  # λ = y: no output-noise eligibility
    learner.add_eligibility(policy.perturbation)
    reward = 1 - np.mean((lam - 0.5) ** 2, axis=1)
    new = learner.update(weights, reward).mean(axis=0, keepdims=True)

    def expected(w):
        return 1 - np.mean((np.tanh(w[0, 0]) - 0.5) ** 2)

    assert expected(new) > expected(weights[:1]) + 1e-3


def test_noise_hold_and_contact_inputs():
    config = dataclasses.replace(PAPER_POLICY, noise_hold_steps=3, inputs="contact")
    policy = GaussianPolicy(np.zeros((1, 7, 6)), config, [np.random.default_rng(0)])
    feedback = NeuralFeedback(policy)
    feedback.reset()
    contact, state = np.zeros((1, 7)), np.ones((1, 7))
    lams = [feedback.respond(contact, state)[2] for _ in range(6)]
    np.testing.assert_array_equal(lams[0], lams[2])  # one draw held for 3 steps
    assert not np.array_equal(lams[2], lams[3])
    x, _, _ = feedback.respond(contact, state)
    np.testing.assert_array_equal(x, contact)  # the raw contacts s are the inputs


def test_loss_of_touch_inputs_keep_the_linear_gait_on_flat_ground():
    rng = np.random.default_rng(3)
    config = PolicyConfig(inputs="loss_of_touch", exploration="parameter", exploration_std=0.5)
    policy = GaussianPolicy(rng.normal(size=(2, 7, 6)), config, [np.random.default_rng(0)] * 2)
    feedback = NeuralFeedback(policy)
    feedback.reset()
    contact, state = np.ones((2, 7)), np.ones((2, 7))  # flat ground: "periodic touch" all over
    x, y, lam = feedback.respond(contact, state)
    np.testing.assert_array_equal(x, 0.0)
    np.testing.assert_array_equal(lam, 0.0)  # whatever the (perturbed) weights
    state[:, 3] = 0.0  # module 4 loses touch: its row of weights drives λ
    x, y, lam = feedback.respond(contact, state)
    np.testing.assert_array_equal(x[:, 3], 1.0)
    np.testing.assert_allclose(lam, np.tanh(policy.weights[:, 3] + policy.perturbation[:, 3]))


def test_controller_sense_then_act_equals_step():
    config = ControllerConfig()
    rng = np.random.default_rng(5)
    forces = rng.uniform(0.0, 2.0, size=(60, 2, 7))
    whole = Controller(config, 6, 7, TouchReflex(6), batch_size=2)
    halves = Controller(config, 6, 7, TouchReflex(6), batch_size=2)
    reflex = TouchReflex(6)
    for force in forces:
        target = whole.step(force)
        contact, state = halves.sense(force)
        _, _, lam = reflex.respond(contact, state)
        _, split_target = halves.act(lam)
        np.testing.assert_array_equal(target, split_target)
    assert whole.t == halves.t == 60
    with pytest.raises(ValueError, match="sensory_input"):
        halves.act(np.full((2, 6), np.nan))


def test_antithetic_parameter_exploration_mirrors_every_second_episode():
    config = PolicyConfig(exploration="parameter", exploration_std=0.5, antithetic=True)
    policy = GaussianPolicy(np.zeros((2, 7, 6)), config, [np.random.default_rng(s) for s in (0, 1)])
    draws = []
    for _ in range(4):
        policy.reset()
        draws.append(policy.perturbation.copy())
    np.testing.assert_array_equal(draws[1], -draws[0])
    np.testing.assert_array_equal(draws[3], -draws[2])
    assert not np.allclose(np.abs(draws[2]), np.abs(draws[0]))  # a fresh pair
    learner = EpisodicReinforce(
        dataclasses.replace(PAPER_LEARNER, baseline="moving_average"), (2, 7, 6)
    )
    learner.baseline[:] = 0.3  # cancels out of a +/- pair
    for draw, reward in ((draws[0], [0.5, 0.2]), (draws[1], [0.1, 0.4])):
        learner.add_eligibility(draw)
        learner.end_episode(np.array(reward))
    new = learner.apply(np.zeros((2, 7, 6)))
    expected = 0.1 * np.array([0.4, -0.2])[:, None, None] * draws[0] / 2
    np.testing.assert_allclose(new, expected, rtol=1e-12, atol=1e-15)
    with pytest.raises(ValueError, match="policy.antithetic"):
        PolicyConfig(exploration="output", antithetic=True)


def test_std_update_follows_sehnke_and_keeps_the_floor():
    config = dataclasses.replace(
        PAPER_LEARNER, baseline="moving_average", std_learning_rate=0.5, std_min=0.05
    )
    learner = EpisodicReinforce(config, (1, 2, 1))
    learner.baseline[:] = 0.2
    std = np.array([[[0.5], [0.1]]])
    epsilon = np.array([[[1.0], [0.0]]])  # a wide draw on w_11, none on w_21
    learner.add_eligibility(epsilon)
    learner.add_exploration(epsilon, std)
    learner.end_episode(np.array([0.6]))  # better than the baseline
    new = learner.apply_std(std)
    # σ_11 grows toward the draw that paid: 0.5 + 0.5 * 0.4 * (1 - 0.25) / 0.5 = 0.8
    np.testing.assert_allclose(new[0, 0, 0], 0.8)
    # σ_21 shrinks: 0.1 + 0.5 * 0.4 * (0 - 0.01) / 0.1 = 0.08
    np.testing.assert_allclose(new[0, 1, 0], 0.08)
    learner.apply(np.zeros((1, 2, 1)))
    learner.add_exploration(epsilon, new)
    learner.end_episode(np.array([-5.0]))  # far worse: σ_11 would go negative
    assert learner.apply_std(new)[0, 0, 0] == 0.05
    with pytest.raises(ValueError, match="moving_average"):
        LearnerConfig(kind="reinforce", baseline="zero", std_learning_rate=0.1)
