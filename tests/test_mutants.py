"""Tests written to kill the mutants that mutation testing found alive (docs/testing.md).

Each one pins a behaviour that the older tests let slip: a boundary, an average, a default.
"""

import dataclasses
import json
import re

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
)
from proleg.control._checks import all_finite, batch_array, in_range
from proleg.control.policy import log_density
from proleg.formats.policy_file import (
    PolicyFile,
    PolicyFileError,
    load_policy,
    save_policy,
)
from proleg.learners import EpisodicReinforce, LearnerConfig
from proleg.world.task import (
    FALL_DEPTH_M,
    EpisodeConfig,
    RewardConfig,
    StepKernel,
    Task,
    off_track,
    success_line_m,
)
from proleg.world.terrain import TerrainConfig, obstacle_end_x_m


# eq. 9: several episodes per update -----------------------------------------------------------
def test_multi_episode_update_averages_the_episodes_delta_w():
    learner = EpisodicReinforce(PAPER_LEARNER, (1, 1, 1))
    for eligibility, reward in ((1.0, 2.0), (3.0, 1.0)):
        learner.add_eligibility(np.full((1, 1, 1), eligibility))
        learner.end_episode(np.array([reward]))
    assert learner.pending_episodes == 2
    new = learner.apply(np.zeros((1, 1, 1)))
    # mean of α' r_k e_k over the two episodes: 0.1 * (2 * 1 + 1 * 3) / 2
    assert new[0, 0, 0] == pytest.approx(0.25, rel=1e-15)
    assert learner.pending_episodes == 0 and learner.episodes == 2


# eq. 3: the window's boundary -----------------------------------------------------------------
def test_contact_exactly_kt_steps_ago_still_counts_as_periodic_touch():
    period, k = 4, 2
    filt = SensorFilter(1, 0.5, period, k)
    filt.step(np.ones((1, 1)))  # a touch at step 0
    states = [filt.step(np.zeros((1, 1)))[1][0, 0] for _ in range(k * period + 1)]
    # steps 1..kT still hold step 0's touch in their window t-kT..t; step kT+1 does not
    assert states == [1.0] * (k * period) + [0.0]


# ---------------------------------------------------------------------------------------------
# refusals: the exact message, and the boundary values that are still accepted
# ---------------------------------------------------------------------------------------------
NAN = float("nan")
REFUSED = [
    (
        lambda: ControllerConfig(amplitude_deg=-0.5),
        r"^controller\.amplitude_deg must be in \[0, 90\]",
    ),
    (
        lambda: ControllerConfig(amplitude_deg=90.5),
        r"^controller\.amplitude_deg must be in \[0, 90\]",
    ),
    (lambda: ControllerConfig(amplitude_deg=NAN), r"^controller\.amplitude_deg must be in"),
    (lambda: ControllerConfig(period_steps=2.5), r"^controller\.period_steps must be an integer"),
    (
        lambda: ControllerConfig(phase_difference_deg=NAN),
        r"^controller\.phase_difference_deg must be finite$",
    ),
    (lambda: ControllerConfig(tau_steps=0), r"^controller\.tau_steps must be > 0"),
    (
        lambda: ControllerConfig(touch_threshold_n=-0.1),
        r"^controller\.touch_threshold_n must be >= 0",
    ),
    (
        lambda: ControllerConfig(touch_threshold_n=NAN),
        r"^controller\.touch_threshold_n must be >= 0",
    ),
    (lambda: SensorFilter(0, 0.5, 20, 1), r"^n_modules must be >= 1, got 0$"),
    (lambda: SensorFilter(2, 0.5, 2.5, 1), r"^period_steps must be an integer > 0, got 2.5$"),
    (lambda: SensorFilter(2, 0.5, 20, 1, batch_size=0), r"^batch_size must be >= 1, got 0$"),
    (lambda: SensorFilter(2, -1.0, 20, 1), r"^threshold_n must be finite and >= 0, got -1.0$"),
    (lambda: SensorFilter(2, NAN, 20, 1), r"^threshold_n must be finite and >= 0, got nan$"),
    (lambda: PolicyConfig(exploration_std=0), r"^policy\.exploration_std must be > 0"),
    (lambda: PolicyConfig(init_weight_std=-1), r"^policy\.init_weight_std must be >= 0, got -1$"),
    (lambda: PolicyConfig(init_weight_std=NAN), r"^policy\.init_weight_std must be >= 0"),
    (lambda: PolicyConfig(noise_hold_steps=0), r"^policy\.noise_hold_steps must be >= 1, got 0$"),
    (
        lambda: PolicyConfig(exploration="x"),
        r"^policy\.exploration must be 'output' or 'parameter', got 'x'$",
    ),
    (
        lambda: PolicyConfig(inputs="x"),
        r"^policy\.inputs must be 'module_state', 'contact' or 'loss_of_touch', got 'x'$",
    ),
    (
        lambda: PolicyConfig(exploration="output", antithetic=True),
        r"^policy\.antithetic needs policy\.exploration = 'parameter'$",
    ),
    (lambda: LearnerConfig(learning_rate=0), r"^learner\.learning_rate must be > 0"),
    (
        lambda: LearnerConfig(baseline="x"),
        r"^learner\.baseline must be 'zero' or 'moving_average', got 'x'$",
    ),
    (
        lambda: LearnerConfig(baseline_decay=1.0),
        r"^learner\.baseline_decay must be in \[0, 1\), got 1.0$",
    ),
    (lambda: LearnerConfig(baseline_decay=1.5), r"^learner\.baseline_decay must be in \[0, 1\)"),
    (
        lambda: LearnerConfig(eligibility="x"),
        r"^learner\.eligibility must be 'sum' or 'mean', got 'x'$",
    ),
    (
        lambda: LearnerConfig(std_learning_rate=NAN),
        r"^learner\.std_learning_rate must be >= 0, got nan$",
    ),
    (lambda: LearnerConfig(std_learning_rate=-1), r"^learner\.std_learning_rate must be >= 0"),
    (lambda: LearnerConfig(std_min=0), r"^learner\.std_min must be > 0"),
    (
        lambda: LearnerConfig(kind="reinforce", baseline="zero", std_learning_rate=0.1),
        r"^learner\.std_learning_rate > 0 needs learner\.baseline = 'moving_average'$",
    ),
    (lambda: SinusoidalGenerator.uniform(0, 20, 20, 120), r"^n_joints must be >= 1, got 0$"),
    (lambda: SinusoidalGenerator.uniform(2, 20, -1, 120), r"^period_steps must be > 0"),
    (
        lambda: SinusoidalGenerator(np.array([-0.1]), np.array([20.0]), 0.0),
        r"^amplitude_rad must be finite and >= 0 per joint",
    ),
    (
        lambda: SinusoidalGenerator(np.array([NAN]), np.array([20.0]), 0.0),
        r"^amplitude_rad must be finite and >= 0 per joint",
    ),
    (
        lambda: SinusoidalGenerator(np.ones((2, 2)), 20.0, 0.0),
        r"^amplitude_rad must be finite and >= 0 per joint",
    ),
    (
        lambda: SinusoidalGenerator(np.ones(2), np.array([20.0, 0.0]), 0.0),
        r"^period_steps must be > 0, got",
    ),
    (
        lambda: SinusoidalGenerator(np.ones(2), np.array([20.0, NAN]), 0.0),
        r"^period_steps must be > 0, got",
    ),
    (
        lambda: SinusoidalGenerator(np.ones(2), 20.0, NAN),
        r"^phase_difference_rad must be finite, got nan$",
    ),
    (lambda: BehaviourAdapter(np.ones(2), tau_steps=0), r"^tau_steps must be > 0"),
    (lambda: BehaviourAdapter(np.ones(2), 5, batch_size=0), r"^batch_size must be >= 1, got 0$"),
    (
        lambda: Controller(ControllerConfig(), 6, 7, OpenLoop(5)),
        r"^feedback has 5 outputs for 6 joints$",
    ),
    (
        lambda: GaussianPolicy(np.zeros((7, 6)), PolicyConfig(), deterministic=True),
        r"^weights must have shape \(batch, inputs, outputs\), got \(7, 6\)$",
    ),
    (
        lambda: GaussianPolicy(np.full((1, 7, 6), NAN), PolicyConfig(), deterministic=True),
        r"^weights contain NaN or infinite values$",
    ),
    (
        lambda: GaussianPolicy(np.zeros((2, 7, 6)), PolicyConfig()),
        r"^rngs must hold one numpy\.random\.Generator per batch row$",
    ),
    (lambda: in_range("x", 0, 1, 3), r"^x must be >= 1, got 0$"),
    (lambda: in_range("x", 4, 1, 3), r"^x must be <= 3, got 4$"),
    (
        lambda: batch_array("v", np.zeros((2, 4)), 3),
        r"^v must have shape \(batch, 3\), got \(2, 4\)$",
    ),
    (
        lambda: batch_array("v", np.zeros((2, 3)), 3, batch=1),
        r"^v must have shape \(1, 3\), got \(2, 3\)$",
    ),
    (lambda: EpisodeConfig(steps=0), r"^episode\.steps must be >= 1, got 0$"),
    (lambda: EpisodeConfig(head_x_m=NAN), r"^episode\.head_x_m must be finite, got nan$"),
    (
        lambda: EpisodeConfig(success_x_m=float("inf")),
        r"^episode\.success_x_m must be finite, got inf$",
    ),
    (lambda: RewardConfig(eta=1.01), r"^reward\.eta must be in \[0, 1\]"),
    (lambda: RewardConfig(flat_steps=19), r"^reward\.flat_steps must be >= 20, got 19$"),
]


#: plain test ids (mutmut passes node ids back to pytest: no regex characters in them)
REFUSED_IDS = [re.sub(r"\W+", "_", message).strip("_") for _, message in REFUSED]


@pytest.mark.parametrize(("make", "message"), REFUSED, ids=REFUSED_IDS)
def test_each_refusal_names_the_parameter_and_its_rule(make, message):
    with pytest.raises(ValueError, match=message):
        make()


def test_the_boundary_values_are_accepted():
    ControllerConfig(amplitude_deg=0.0)
    ControllerConfig(amplitude_deg=90.0, period_steps=1, touch_threshold_n=0.0, filter_k=1)
    SensorFilter(1, 0.0, period_steps=1, k=1)
    PolicyConfig(init_weight_std=0.0)
    LearnerConfig(baseline_decay=0.0)
    LearnerConfig(eligibility="mean")
    assert in_range("x", 1, 1, 3) == 1 and in_range("x", 3, 1, 3) == 3
    gen = SinusoidalGenerator.uniform(1, 0.0, 1, 0.0)  # one joint, A = 0, T = 1 step
    np.testing.assert_array_equal(gen.oscillation_rad(3), [0.0])
    EpisodeConfig(steps=1)
    RewardConfig(eta=0.0, flat_steps=20)
    RewardConfig(eta=1.0)


def test_array_checks_name_the_argument_and_the_batch():
    with pytest.raises(ValueError, match=r"^force_n must have shape \(2, 3\)"):
        SensorFilter(3, 0.5, 4, 1, batch_size=2).step(np.zeros((1, 3)))
    with pytest.raises(ValueError, match=r"^force_n must have shape \(2, 7\)"):
        Controller(ControllerConfig(), 6, 7, OpenLoop(6), 2).sense(np.zeros((1, 7)))
    with pytest.raises(ValueError, match=r"^sensory_input must have shape \(2, 2\)"):
        BehaviourAdapter(np.ones(2), 5, batch_size=2).step(np.zeros((1, 2)))
    with pytest.raises(ValueError, match=r"^offset_rad must have shape \(batch, 6\)"):
        SinusoidalGenerator.uniform(6, 20, 20, 120).joint_angles_rad(0, np.zeros((1, 5)))
    policy = GaussianPolicy(np.zeros((2, 7, 6)), PolicyConfig(), deterministic=True)
    with pytest.raises(ValueError, match=r"^module_state must have shape \(2, 7\)"):
        policy.act(np.zeros((1, 7)))
    assert batch_array("v", [[1, 2]], 2).dtype == np.float64  # integers become float64


@pytest.mark.parametrize(
    ("entries", "finite"),
    [
        ([1e308, 1e308, -5.0], True),  # the sum overflows; every entry is finite
        ([1.0, NAN, 2.0], False),
        ([1.0, float("inf")], False),
        ([-float("inf"), 0.0], False),
        ([float("inf"), -float("inf")], False),  # their sum is NaN
        ([], True),
    ],
)
@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")
def test_all_finite_is_the_entrywise_check(entries, finite):
    array = np.array([entries], dtype=np.float64)
    assert all_finite(array) is finite
    assert finite == bool(np.isfinite(array).all())
    if not finite:
        with pytest.raises(ValueError, match=r"^v contains NaN or infinite values$"):
            batch_array("v", array, array.shape[1])


# ---------------------------------------------------------------------------------------------
# eq. 1, the generator's stored arrays
# ---------------------------------------------------------------------------------------------
def test_generator_stores_read_only_float64_arrays():
    gen = SinusoidalGenerator([1, 2], [20, 10], 0.5)
    for array, value in ((gen.amplitude_rad, [1.0, 2.0]), (gen.period_steps, [20.0, 10.0])):
        assert isinstance(array, np.ndarray) and array.dtype == np.float64
        assert array.tolist() == value
        assert not array.flags.writeable
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 0.0
    assert gen.n_joints == 2


# ---------------------------------------------------------------------------------------------
# eq. 4 and the controller
# ---------------------------------------------------------------------------------------------
def test_adapter_flattens_amplitudes_and_resets_to_zero():
    adapter = BehaviourAdapter(np.deg2rad(np.full((2, 3), 20.0)), 5)
    assert adapter.amplitude_rad.shape == (6,) and adapter.amplitude_rad.dtype == np.float64
    assert BehaviourAdapter([1, 2], 5).amplitude_rad.dtype == np.float64
    adapter.step(np.ones((1, 6)))
    assert np.all(adapter.offset_rad > 0)
    adapter.reset()
    np.testing.assert_array_equal(adapter.offset_rad, 0.0)


def test_controller_defaults_and_what_one_step_records():
    config = ControllerConfig()
    controller = Controller(config, 6, 7, TouchReflex(6))
    assert controller.batch_size == 1 and controller.config is config
    assert controller.last is None
    force = np.array([[2.0, 2.0, 0.0, 0.0, 0.0, 2.0, 2.0]])
    controller.step(force)
    target = controller.step(force)  # t = 1, with Ω > 0 under the reflex
    last = controller.last
    assert last.step == 1 and controller.t == 2
    np.testing.assert_array_equal(last.force_n, force)
    np.testing.assert_array_equal(last.contact, (force > 0.5).astype(float))
    np.testing.assert_array_equal(last.network_input, last.contact)  # the reflex reads s
    np.testing.assert_array_equal(last.target_rad, target)
    assert np.any(last.offset_rad > 0)
    # eq. 1: φ = A sin(...) + Ω, the offset added, not subtracted
    np.testing.assert_allclose(target, controller.generator.joint_angles_rad(1, last.offset_rad))
    controller.reset()
    assert controller.last is None and controller.t == 0


def test_act_adds_the_offset_to_the_sine():
    controller = Controller(ControllerConfig(), 6, 7, OpenLoop(6), 2)
    lam = np.tile(np.linspace(-1, 1, 6), (2, 1))
    offset, target = controller.act(lam)
    assert np.any(offset != 0)
    np.testing.assert_array_equal(target, controller.generator.oscillation_rad(0)[None] + offset)


# ---------------------------------------------------------------------------------------------
# eqs. 2-3
# ---------------------------------------------------------------------------------------------
def test_filter_window_of_one_period_and_states_are_floats():
    filt = SensorFilter(1, 0.5, period_steps=1, k=1)
    states = [filt.step(np.array([[f]]))[1][0, 0] for f in (1.0, 0.0, 0.0, 1.0)]
    assert states == [1.0, 1.0, 0.0, 1.0]  # kT = 1: a touch one step ago still counts


# ---------------------------------------------------------------------------------------------
# eqs. 5-8: the policy
# ---------------------------------------------------------------------------------------------
def test_log_density_is_the_gaussian_log_pdf():
    lam = np.array([[0.3, -0.2], [0.0, 0.0]])
    mean = np.array([[0.1, 0.1], [0.0, 0.5]])
    sigma = 0.2
    expected = [
        sum(
            -0.5 * ((a - m) / sigma) ** 2 - np.log(np.sqrt(2 * np.pi) * sigma)
            for a, m in zip(row_l, row_m, strict=True)
        )
        for row_l, row_m in zip(lam, mean, strict=True)
    ]
    np.testing.assert_allclose(log_density(lam, mean, sigma), expected, rtol=1e-14)


def test_random_weights_come_from_each_rows_generator():
    config = PolicyConfig(init_weight_std=0.3)
    policy = GaussianPolicy.random(3, 2, config, [np.random.default_rng(4)])
    expected = np.random.default_rng(4).normal(0.0, 0.3, size=(3, 2))
    np.testing.assert_array_equal(policy.weights[0], expected)
    assert not policy.deterministic
    zero = GaussianPolicy.random(
        3, 2, PolicyConfig(init_weight_std=0.0), [np.random.default_rng(4)]
    )
    np.testing.assert_array_equal(zero.weights, 0.0)
    fixed = GaussianPolicy.random(3, 2, config, [np.random.default_rng(4)], deterministic=True)
    assert fixed.deterministic
    assert (
        GaussianPolicy(np.zeros((1, 2, 2), dtype=int), config, deterministic=True).weights.dtype
        == np.float64
    )


def test_output_noise_is_added_and_held_for_two_steps():
    config = dataclasses.replace(PAPER_POLICY, exploration_std=0.25, noise_hold_steps=2)
    policy = GaussianPolicy(np.full((1, 2, 3), 0.1), config, [np.random.default_rng(9)])
    reference = np.random.default_rng(9)
    draws = [reference.standard_normal(3), reference.standard_normal(3)]
    lams = [policy.act(np.ones((1, 2)))[2][0] for _ in range(4)]
    y = np.tanh(0.2)
    for t, lam in enumerate(lams):
        np.testing.assert_allclose(lam, y + 0.25 * draws[t // 2], rtol=1e-15)


def test_parameter_perturbation_is_sigma_times_a_standard_draw():
    config = PolicyConfig(exploration="parameter", exploration_std=0.5)
    policy = GaussianPolicy(np.zeros((1, 3, 2)), config, [np.random.default_rng(2)])
    policy.reset()
    expected = np.random.default_rng(2).standard_normal((3, 2)) * 0.5
    np.testing.assert_allclose(policy.perturbation[0], expected, rtol=1e-15)


# ---------------------------------------------------------------------------------------------
# the high levels
# ---------------------------------------------------------------------------------------------
def _reflex_by_hand(pads):
    n = len(pads) - 1
    lam = []
    for i in range(n):  # joint i + 1 between pads i and i + 1 (0-based)
        free = not pads[i] and not pads[i + 1]
        ahead = any(pads[:i])
        behind = any(pads[i + 2 :])
        lam.append(float(free and ahead and behind))
    return lam


def test_reflex_matches_its_rule_on_every_contact_pattern():
    patterns = np.array([[(k >> j) & 1 for j in range(7)] for k in range(2**7)], dtype=float)
    x, y, lam = TouchReflex(6).respond(patterns, patterns)
    np.testing.assert_array_equal(x, patterns)
    assert lam.dtype == np.float64
    for row, pads in enumerate(patterns):
        assert lam[row].tolist() == _reflex_by_hand(pads.astype(bool).tolist()), pads
    np.testing.assert_array_equal(y, lam)


def test_open_loop_reads_the_states_and_outputs_zeros():
    state = np.ones((2, 7))
    x, y, lam = OpenLoop(6).respond(np.zeros((2, 7)), state)
    assert x is state
    np.testing.assert_array_equal(y, np.zeros((2, 6)))
    np.testing.assert_array_equal(lam, np.zeros((2, 6)))


# ---------------------------------------------------------------------------------------------
# eq. 9: the learner, by its parts and through the EpisodicLearner interface
# ---------------------------------------------------------------------------------------------
def test_accumulate_sums_steps_and_masks_rows_that_left_the_track():
    learner = EpisodicReinforce(PAPER_LEARNER, (2, 1, 1))
    x, y, lam = np.ones((2, 1)), np.zeros((2, 1)), np.full((2, 1), 2.0)  # e = 2 a step
    learner.accumulate(x, y, lam, active=np.array([True, False]))
    learner.accumulate(x, y, lam, active=np.array([True, False]))
    learner.add_eligibility(np.full((2, 1, 1), 0.5))
    np.testing.assert_array_equal(learner.eligibility[:, 0, 0], [4.5, 0.5])
    assert learner.steps == 2


def test_mean_eligibility_divides_by_each_episodes_own_step_count():
    config = dataclasses.replace(PAPER_LEARNER, eligibility="mean", learning_rate=1.0)
    learner = EpisodicReinforce(config, (1, 1, 1))
    one = (np.ones((1, 1)), np.zeros((1, 1)), np.ones((1, 1)))  # e = 1 per step
    for steps in (4, 1):
        for _ in range(steps):
            learner.accumulate(*one)
        learner.end_episode(np.array([1.0]))
    assert learner.steps == 0
    # both episodes' mean eligibility is 1: Δw = mean(1 * 1, 1 * 1) = 1
    assert learner.apply(np.zeros((1, 1, 1)))[0, 0, 0] == pytest.approx(1.0, rel=1e-15)


def test_end_episode_checks_the_rewards():
    learner = EpisodicReinforce(LearnerConfig(), (2, 3, 4))
    with pytest.raises(ValueError, match=r"^reward must be 2 finite values"):
        learner.end_episode(np.array([1.0, 2.0, 3.0]))
    with pytest.raises(ValueError, match=r"^reward must be 2 finite values"):
        learner.end_episode(np.array([1.0, NAN]))
    learner.end_episode([[1, 2]])  # any shape of B numbers
    with pytest.raises(ValueError, match=r"^the learner's state is taken between updates only$"):
        learner.state_dict()
    fresh = EpisodicReinforce(LearnerConfig(), (2, 3, 4))
    with pytest.raises(ValueError, match=r"^no finished episode to learn from$"):
        fresh.apply(np.zeros((2, 3, 4)))


def test_moving_average_baseline_decays_from_the_second_update_on():
    config = dataclasses.replace(PAPER_LEARNER, baseline="moving_average", baseline_decay=0.25)
    learner = EpisodicReinforce(config, (1, 1, 1))
    for reward in (1.0, 3.0, 5.0):
        learner.end_episode(np.array([reward]))
        learner.apply(np.zeros((1, 1, 1)))
    # b1 = 1 (no decay at first); b2 = .25 * 1 + .75 * 3 = 2.5; b3 = .25 * 2.5 + .75 * 5
    assert learner.baseline[0] == pytest.approx(0.25 * 2.5 + 0.75 * 5.0, rel=1e-15)
    assert learner.episodes == 3


def test_std_update_averages_recorded_episodes_and_skips_unrecorded_ones():
    config = dataclasses.replace(
        PAPER_LEARNER, baseline="moving_average", std_learning_rate=1.0, std_min=0.01
    )
    learner = EpisodicReinforce(config, (1, 1, 1))
    std = np.full((1, 1, 1), 0.5)
    learner.end_episode(np.array([9.0]))  # no exploration recorded: not in the σ step
    for eps, reward in ((0.25, 1.0), (-1.0, 2.0)):
        learner.add_exploration(np.full((1, 1, 1), eps), std)
        learner.end_episode(np.array([reward]))
    new = learner.apply_std(std)
    # α_σ mean_k r_k (ε_k² - σ²)/σ = ((0.0625 - .25) / .5 * 1 + (1 - .25) / .5 * 2) / 2
    expected = 0.5 + ((0.0625 - 0.25) / 0.5 * 1.0 + (1.0 - 0.25) / 0.5 * 2.0) / 2
    assert new[0, 0, 0] == pytest.approx(expected, rel=1e-15)
    learner.apply(np.zeros((1, 1, 1)))
    learner.add_exploration(np.full((1, 1, 1), 0.25), std)
    learner.end_episode(np.array([1.0]))
    learner.end_episode(np.array([5.0]))  # this one recorded none: it must not count
    one = (0.0625 - 0.25) / 0.5 * (1.0 - learner.baseline[0])
    assert learner.apply_std(std)[0, 0, 0] == pytest.approx(0.5 + one, rel=1e-15)
    plain = EpisodicReinforce(config, (1, 1, 1))
    plain.end_episode(np.array([1.0]))
    assert plain.apply_std(std) is std  # nothing recorded: σ untouched


def _policy_and_steps(exploration):
    config = PolicyConfig(exploration=exploration, exploration_std=0.3)
    rngs = [np.random.default_rng(s) for s in (0, 1)]
    policy = GaussianPolicy(np.random.default_rng(5).normal(0, 0.5, (2, 7, 6)), config, rngs)
    controller = Controller(ControllerConfig(), 6, 7, NeuralFeedback(policy), 2)
    controller.reset()
    forces = np.random.default_rng(6).choice([0.0, 3.0], size=(12, 2, 7))
    steps = []
    for force in forces:
        controller.step(force)
        steps.append(controller.last)
    return policy, steps


@pytest.mark.parametrize("exploration", ["output", "parameter"])
def test_the_learner_interface_equals_its_parts(exploration):
    policy, steps = _policy_and_steps(exploration)
    config = dataclasses.replace(PAPER_LEARNER, baseline="moving_average", std_learning_rate=0.2)
    config = config if exploration == "parameter" else PAPER_LEARNER
    active = np.array([True, False])
    reward = np.array([0.7, 0.2])
    via = EpisodicReinforce(config, policy.weights.shape)
    by_hand = EpisodicReinforce(config, policy.weights.shape)
    for step in steps:
        via.observe_step(step, active)
        by_hand.accumulate(step.network_input, step.mean, step.sensory_input, active)
    weights, std = policy.weights.copy(), policy.std.copy()
    via.finish_episode(policy, reward)
    if exploration == "parameter":
        by_hand.add_eligibility(policy.perturbation)
        by_hand.add_exploration(policy.perturbation, policy.std)
    by_hand.end_episode(reward)
    assert via.pending_episodes == 1
    via.update_policy(policy)
    expected_std = by_hand.apply_std(std)
    np.testing.assert_array_equal(policy.std, expected_std)
    np.testing.assert_array_equal(policy.weights, by_hand.apply(weights))
    assert not np.array_equal(policy.weights, weights)
    if exploration == "parameter":
        assert not np.array_equal(policy.std, std)


def test_learner_state_round_trip_continues_identically():
    config = dataclasses.replace(PAPER_LEARNER, baseline="moving_average")
    learner = EpisodicReinforce(config, (1, 2, 1))
    learner.accumulate(np.ones((1, 2)), np.zeros((1, 1)), np.ones((1, 1)))
    learner.end_episode(np.array([2.0]))
    learner.apply(np.zeros((1, 2, 1)))
    learner.accumulate(np.ones((1, 2)), np.full((1, 1), 0.5), np.ones((1, 1)))  # mid-episode
    state = learner.state_dict()
    assert set(state) == {"eligibility", "steps", "baseline", "episodes"}
    assert state["steps"] == 1 and state["episodes"] == 1
    restored = EpisodicReinforce(config, (1, 2, 1))
    restored.load_state_dict(state)
    assert restored.steps == 1 and restored.episodes == 1
    assert restored.eligibility.dtype == restored.baseline.dtype == np.float64
    np.testing.assert_array_equal(restored.eligibility, learner.eligibility)
    np.testing.assert_array_equal(restored.baseline, learner.baseline)
    for each in (learner, restored):
        each.end_episode(np.array([1.0]))
    np.testing.assert_array_equal(
        restored.apply(np.zeros((1, 2, 1))), learner.apply(np.zeros((1, 2, 1)))
    )
    np.testing.assert_array_equal(restored.baseline, learner.baseline)
    restored.load_state_dict(
        {"eligibility": [[[1], [2]]], "steps": 3, "baseline": [1], "episodes": 2}
    )
    assert restored.eligibility.dtype == restored.baseline.dtype == np.float64


# ---------------------------------------------------------------------------------------------
# policy files
# ---------------------------------------------------------------------------------------------
def _document(tmp_path, **changes):
    path = save_policy(tmp_path / "p.json", PolicyFile(np.zeros((7, 6))))
    document = json.loads(path.read_text())
    for key, value in changes.items():
        if value is None:
            del document[key]
        else:
            document[key] = value
    (tmp_path / "d.json").write_text(json.dumps(document))
    return tmp_path / "d.json"


def test_policy_file_round_trips_non_default_sections_into_a_new_folder(tmp_path):
    policy, controller = (
        PolicyConfig(use_bias=True, exploration_std=0.2),
        ControllerConfig(period_steps=10),
    )
    weights = np.arange(16.0).reshape(8, 2)
    path = save_policy(tmp_path / "a" / "b" / "p.json", PolicyFile(weights, policy, controller))
    loaded = load_policy(path)
    assert loaded.policy == policy and loaded.controller == controller
    assert loaded.n_inputs == 7 and loaded.metadata == {}
    np.testing.assert_array_equal(loaded.weights, weights)
    assert not (path.parent / "p.json.tmp").exists()
    with pytest.raises(
        ValueError, match=r"^weights must have shape \(inputs, outputs\), got \(3,\)$"
    ):
        save_policy(tmp_path / "q.json", PolicyFile(np.zeros(3)))


def test_policy_file_sections_and_weights_are_checked(tmp_path):
    defaults = load_policy(_document(tmp_path, policy=None, controller=None, metadata=None))
    assert defaults.policy == PolicyConfig() and defaults.controller == ControllerConfig()
    assert defaults.metadata == {}
    ints = load_policy(_document(tmp_path, weights=[[1] * 6] * 7))
    assert ints.weights.dtype == np.float64
    cases = [
        ({"policy": [1]}, r"d\.json: 'policy' must be a table$"),
        ({"controller": {"bogus": 1}}, r"d\.json: unknown key 'controller\.bogus'$"),
        ({"policy": {"exploration_std": 0}}, r"d\.json: policy\.exploration_std must be > 0"),
        ({"weights": None}, r"d\.json: weights missing or malformed"),
        (
            {"weights": [[NAN] * 6] * 7},
            r"d\.json: weights contain NaN or infinite values \(weights\[0\]\[0\] = nan\)$",
        ),
        ({"metadata": [1]}, r"d\.json: 'metadata' must be a table$"),
    ]
    for changes, message in cases:
        with pytest.raises(PolicyFileError, match=message):
            load_policy(_document(tmp_path, **changes))
    (tmp_path / "list.json").write_text("[1, 2]")
    with pytest.raises(PolicyFileError, match=r"list\.json: not a proleg policy file"):
        load_policy(tmp_path / "list.json")


# ---------------------------------------------------------------------------------------------
# world/task.py: eq. 10's accounting on a stand-in simulation (no MuJoCo needed)
# ---------------------------------------------------------------------------------------------
class _Sim:
    """What Task and StepKernel read of a Simulation, set by hand."""

    def __init__(self, batch):
        self.batch_size = batch
        self.tail_x_view = np.zeros(batch)
        self.com_view = np.zeros((batch, 3))
        self.calls = []

    def reset(self, shift):
        self.calls.append(("reset", shift))

    def pad_forces_n(self):
        return np.full((self.batch_size, 7), 2.0)

    def step(self, target, active):
        self.calls.append(("step", None if active is None else active.copy()))


def _task(batch=2, success_x_m=1.0, terrain=None):
    return Task(terrain or TerrainConfig(), 0.8, 0.1, success_x_m, 10, 7, 0.05, batch)


def test_success_line_and_the_track_edges():
    terrain = TerrainConfig()
    assert success_line_m(0.0, terrain) == 0.0
    assert success_line_m(-1.0, terrain) == obstacle_end_x_m(terrain)
    half = terrain.width_m / 2
    com = np.array(
        [[0, 0, -FALL_DEPTH_M], [0, half, 0.1], [0, -half, 0.1], [0, 0.9 * half, 0.1], [0, 0, -0.3]]
    )
    assert off_track(terrain, com).tolist() == [False, False, False, False, True]
    flat = TerrainConfig(kind="flat")
    assert off_track(flat, np.array([[0, 5.0, 0.1], [0, 0, -0.3]])).tolist() == [False, True]


def test_task_marks_crossings_and_falls_once_with_their_step():
    task = _task(batch=3)
    assert task.crossed_at.tolist() == [-1] * 3 and task.fell_at.tolist() == [-1] * 3
    sim = _Sim(3)
    task.reset(sim.com_view)
    state = np.ones((3, 7))
    assert task.after_step(sim, state) is None  # no terms unless asked
    sim.tail_x_view[:] = [1.0, 1.5, 0.0]  # world 0 exactly on the line: not past it
    sim.com_view[2, 2] = -1.0  # world 2 falls in step 2
    terms = task.after_step(sim, state, terms=True)
    assert terms.crossed_now.tolist() == [False, True, False]
    assert terms.fell_now.tolist() == [False, False, True]
    sim.com_view[2, 2] = 0.1
    sim.com_view[0, 2] = -1.0  # world 0 falls in step 3; world 2 stays out
    terms = task.after_step(sim, state, terms=True)
    assert terms.crossed_now.tolist() == [False, False, False]  # crossing counts once
    assert task.active.tolist() == [False, True, False]
    results = task.results(sim.com_view)
    assert [r.crossed for r in results] == [False, True, False]
    assert [r.steps_to_cross for r in results] == [None, 2, None]
    assert [r.steps_to_fall for r in results] == [3, None, 2]


def test_a_crossing_and_a_fall_in_the_first_step_count():
    task = _task(batch=2)
    sim = _Sim(2)
    task.reset(sim.com_view)
    sim.tail_x_view[:] = [2.0, 0.0]
    sim.com_view[1, 2] = -1.0
    task.after_step(sim, np.ones((2, 7)))
    results = task.results(np.ones((2, 3)))
    assert results[0].crossed and results[0].steps_to_cross == 1
    assert results[1].steps_to_fall == 1 and not results[1].crossed
    other = Task(TerrainConfig(), 0.5, 0.1, 1.0, 10, 7, 0.05, 1)
    other.reset(np.zeros((1, 3)))
    other.after_step(_Sim(1), np.ones((1, 7)))
    assert other.results(np.zeros((1, 3)))[0].eta == 0.5  # η of this task, not the default


def test_observation_scales_the_offset_by_a_and_reads_the_clock():
    controller = Controller(ControllerConfig(), 6, 7, OpenLoop(6), 1)
    controller.act(np.full((1, 6), 0.5))
    for _ in range(4):
        controller.act(np.full((1, 6), 0.5))
    task = _task(batch=1)
    contact, state = np.zeros((1, 7)), np.ones((1, 7))
    obs = task.observation(controller, contact, state)
    np.testing.assert_array_equal(obs[0, :7], 1.0)
    np.testing.assert_array_equal(obs[0, 7:14], 0.0)
    a = controller.generator.amplitude_rad
    np.testing.assert_allclose(obs[0, 14:20], controller.adapter.offset_rad[0] / a, rtol=1e-15)
    np.testing.assert_allclose(obs[0, 20:], [1.0, 0.0], atol=1e-15)  # t = 5 of T = 20: π/2
    still = Controller(ControllerConfig(amplitude_deg=0.0), 6, 7, OpenLoop(6), 1)
    still.act(np.ones((1, 6)))
    np.testing.assert_array_equal(task.observation(still, contact, state)[0, 14:20], 0.0)


def test_step_kernel_passes_shift_terms_and_the_active_mask():
    sim = _Sim(2)
    controller = Controller(ControllerConfig(), 6, 7, OpenLoop(6), 2)
    task = _task(batch=2)
    with pytest.raises(ValueError, match=r"^the controller has batch size 2, the simulation 3$"):
        StepKernel(_Sim(3), controller, task)
    kernel = StepKernel(sim, controller, task)
    shift = np.array([0.1, 0.2])
    kernel.reset(shift)
    assert sim.calls[0][0] == "reset" and sim.calls[0][1] is shift
    task.active[1] = False
    assert isinstance(kernel.step(terms=True), type(kernel.act(np.zeros((2, 6)), np.ones((2, 7)))))
    assert kernel.step() is None
    for name, active in sim.calls[1:]:
        assert name == "step" and active.tolist() == [True, False]


def test_a_new_parameter_policy_acts_with_w_and_output_noise_starts_after_reset():
    weights = np.full((1, 2, 3), 0.2)
    config = PolicyConfig(exploration="parameter", exploration_std=0.5)
    fresh = GaussianPolicy(weights, config, [np.random.default_rng(1)])
    np.testing.assert_array_equal(fresh.perturbation, 0.0)
    np.testing.assert_array_equal(fresh.act(np.ones((1, 2)))[2], np.tanh([[0.4] * 3]))
    # output exploration: reset draws nothing, the first act draws the first noise
    output = dataclasses.replace(PAPER_POLICY, exploration_std=0.5)
    noisy = GaussianPolicy(weights, output, [np.random.default_rng(1)])
    noisy.reset()
    first = np.random.default_rng(1).standard_normal(3)
    np.testing.assert_allclose(noisy.act(np.ones((1, 2)))[2][0], np.tanh(0.4) + 0.5 * first)
