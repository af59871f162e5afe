"""The deterministic controller of a policy file, as the constants that an export carries.

An export (C, MicroPython, JSON) is ``proleg.control``'s ``Controller`` around the policy's
``NeuralFeedback`` with the Gaussian units removed (λ = y, the paper's "Gaussian units are
removed after training"), one control step at a time:

    s_i = 1 if R_i > Θ else 0                                       (eq. 2)
    c_i = 0 if s_i else c_i + 1;  S_i = 1 if c_i <= kT else 0        (eq. 3, c: steps since
                                                                     the last touch)
    x = S, s or 1 - S (``policy.inputs``), plus a constant 1 (``policy.use_bias``)
    y_j = tanh(Σ_i x_i w_ij);  λ_j = clip(y_j, -1, 1)                (eqs. 5 and 7, λ = y)
    Ω_j += g (A λ_j - Ω_j),  g = 1 - e^(-1/τ)                        (eq. 4, zero-order hold)
    φ_j = A sin(p · 2π/T + ψ_j) + Ω_j,  then p = (p + 1) mod T       (eq. 1)

with the step counter reduced to the generator phase p = t mod T (T is an integer number
of control steps, so the reduction is exact) and the joint phase ψ_j = (j θ) mod 2π: the
sine's argument stays below 4π. ``proleg.control`` evaluates sin(t · 2π/T + j θ) with the
unreduced t, which is the same angle up to rounding (below 1e-13 rad over 4000 steps in
double); in float the unreduced argument would reach ~1270 rad at t = 4000, where float32's
spacing alone is ~1e-4 rad. The counter c saturates at kT + 1, which gives the same S.

What an export covers is listed option by option (``COVERED_CONTROLLER``,
``COVERED_POLICY``); any other option, or another value of a listed one, is refused with
one line naming it, so that an option added to ``ControllerConfig`` or ``PolicyConfig``
later is refused (unless left at its default) until the export learns it.
"""

from __future__ import annotations

from dataclasses import MISSING, dataclass, field, fields
from typing import Any

import numpy as np

from proleg.control import (
    BehaviourAdapter,
    Controller,
    GaussianPolicy,
    NeuralFeedback,
    SensorFilter,
    SinusoidalGenerator,
)
from proleg.formats.policy_file import PolicyFile

#: A covered option whose every valid value the export carries (a number it writes as a
#: constant, or an option of training that the deterministic controller does not read).
ANY_VALUE = "any value"

#: ``ControllerConfig``: Table II and the sensor filter, all numbers the export writes.
COVERED_CONTROLLER: dict[str, Any] = {
    "amplitude_deg": ANY_VALUE,
    "period_steps": ANY_VALUE,
    "phase_difference_deg": ANY_VALUE,
    "tau_steps": ANY_VALUE,
    "touch_threshold_n": ANY_VALUE,
    "filter_k": ANY_VALUE,
}

#: ``PolicyConfig``: the network's inputs and bias unit; the rest shapes exploration in
#: training only (the exported policy is deterministic: no Gaussian units, λ = y).
COVERED_POLICY: dict[str, Any] = {
    "use_bias": (False, True),
    "inputs": ("module_state", "contact", "loss_of_touch"),
    "exploration": ("output", "parameter"),
    "exploration_std": ANY_VALUE,
    "init_weight_std": ANY_VALUE,
    "noise_hold_steps": ANY_VALUE,
    "antithetic": (False, True),
}


class ExportRefused(ValueError):
    """A policy that uses an option the export does not cover (one line naming it)."""


def check_covered(section: str, config: Any, covered: dict[str, Any]) -> None:
    """Refuse a configuration that uses an option (or a value) the export does not cover.

    Args:
        section: the option's section in the policy file ("controller", "policy").
        config: a dataclass instance (``ControllerConfig``, ``PolicyConfig``).
        covered: option → ``ANY_VALUE`` or the tuple of values covered. An option missing
            here is covered at its dataclass default only.

    Raises:
        ExportRefused: naming the first option whose value is not covered.
    """
    for option in fields(config):
        value = getattr(config, option.name)
        allowed = covered.get(option.name)
        if allowed == ANY_VALUE:
            continue
        if allowed is None:  # an option the export has not learnt: its default only
            allowed = (option.default,) if option.default is not MISSING else ()
        if value not in allowed:
            shown = ", ".join(repr(a) for a in allowed) or "none"
            raise ExportRefused(
                f"{section}.{option.name} = {value!r} is not covered by the export "
                f"(it covers {shown}); export this policy once the export learns it"
            )


@dataclass(frozen=True)
class ExportModel:
    """Every constant of the deterministic controller, as the exports write them.

    Attributes:
        weights: w, shape (I [+1 bias], J).
        inputs: ``policy.inputs``: what the network reads ("module_state" S,
            "contact" s, "loss_of_touch" 1 - S).
        use_bias: the network has a constant input unit 1 (the last row of ``weights``).
        amplitude_rad: A per joint, (J,).
        period_steps: T, control steps per gait period.
        angular_rate_rad_per_step: 2π/T.
        joint_phase_rad: ψ_j = (j θ) mod 2π for j = 1..J, (J,).
        touch_threshold_n: Θ of eq. 2.
        window_steps: kT of eq. 3.
        adapter_gain: g = 1 - e^(-1/τ) of eq. 4.
        control_step_s: the control step the policy was trained at (seconds), or None.
        source: the policy file's path, its SHA-256 and its metadata.
        trained_with: the policy file's ``policy`` and ``controller`` sections.
    """

    weights: np.ndarray
    inputs: str
    use_bias: bool
    amplitude_rad: np.ndarray
    period_steps: int
    angular_rate_rad_per_step: float
    joint_phase_rad: np.ndarray
    touch_threshold_n: float
    window_steps: int
    adapter_gain: float
    control_step_s: float | None = None
    source: dict[str, Any] = field(default_factory=dict)
    trained_with: dict[str, Any] = field(default_factory=dict)

    @property
    def n_pads(self) -> int:
        """Touch pads I (the network's module-state inputs)."""
        return int(self.weights.shape[0]) - int(self.use_bias)

    @property
    def n_joints(self) -> int:
        """Joints J (the network's outputs)."""
        return int(self.weights.shape[1])

    @property
    def n_inputs(self) -> int:
        """The network's input units I' (the bias unit counted)."""
        return int(self.weights.shape[0])


def export_model(
    policy_file: PolicyFile, control_step_s: float | None = None, source: dict | None = None
) -> ExportModel:
    """The constants of ``policy_file``'s deterministic controller (refusing what it can't).

    The constants are read from ``proleg.control``'s own objects (eq. 1's sinusoidal
    generator, the sensor filter, the behaviour adapter), so that they are the same numbers.

    Raises:
        ExportRefused: the policy uses an option the export does not cover, or a weight
            is NaN or infinite (no target can write it as a number).
    """
    weights = np.array(policy_file.weights, dtype=np.float64)
    if not np.all(np.isfinite(weights)):
        i, j = np.argwhere(~np.isfinite(weights))[0]
        raise ExportRefused(
            f"weights[{i}][{j}] = {weights[i, j]} is not a finite number; an export "
            "writes finite weights only"
        )
    check_covered("controller", policy_file.controller, COVERED_CONTROLLER)
    check_covered("policy", policy_file.policy, COVERED_POLICY)
    n_joints, n_pads = policy_file.n_outputs, policy_file.n_inputs
    config = policy_file.controller
    generator = SinusoidalGenerator.uniform(
        n_joints, config.amplitude_deg, config.period_steps, config.phase_difference_deg
    )
    sensor_filter = SensorFilter(
        n_pads, config.touch_threshold_n, config.period_steps, config.filter_k
    )
    adapter = BehaviourAdapter(generator.amplitude_rad, config.tau_steps)
    joint_number = np.arange(1, n_joints + 1)
    joint_phase = np.mod(joint_number * float(generator.phase_difference_rad), 2.0 * np.pi)
    period = int(config.period_steps)
    return ExportModel(
        weights=weights,
        inputs=policy_file.policy.inputs,
        use_bias=bool(policy_file.policy.use_bias),
        amplitude_rad=generator.amplitude_rad.copy(),
        period_steps=period,
        angular_rate_rad_per_step=float(2.0 * np.pi / generator.period_steps[0]),
        joint_phase_rad=joint_phase,
        touch_threshold_n=sensor_filter.threshold_n,
        window_steps=sensor_filter.window_steps,
        adapter_gain=adapter.gain,
        control_step_s=control_step_s,
        source=dict(source or {}),
        trained_with={
            "policy": _plain(policy_file.policy),
            "controller": _plain(policy_file.controller),
        },
    )


def _plain(config: Any) -> dict[str, Any]:
    return {f.name: getattr(config, f.name) for f in fields(config)}


def reference_joint_targets(policy_file: PolicyFile, force_n: np.ndarray) -> np.ndarray:
    """``proleg.control``'s joint targets for a sequence of pad forces, from step 0.

    Args:
        policy_file: the policy (run deterministically: no Gaussian units).
        force_n: raw pad forces R per control step, shape (steps, I).

    Returns:
        φ per control step, shape (steps, J), in radians.
    """
    policy = GaussianPolicy(policy_file.weights[None], policy_file.policy, None, deterministic=True)
    controller = Controller(
        policy_file.controller, policy_file.n_outputs, policy_file.n_inputs, NeuralFeedback(policy)
    )
    controller.reset()
    force = np.asarray(force_n, dtype=np.float64)
    return np.stack([controller.step(row[None])[0] for row in force])


def synthetic_pad_forces(
    steps: int, n_pads: int, threshold_n: float, window_steps: int, rng: np.random.Generator
) -> np.ndarray:
    """Pad forces that exercise every branch of eqs. 2-3, shape (steps, n_pads), newtons.

    Each pad alternates touching spells (forces above Θ) and free spells (0, below Θ or
    exactly Θ), some shorter and some longer than the filter's window kT, so that S goes
    through "loss of touch" and back.
    """
    force = np.zeros((steps, n_pads))
    scale = max(threshold_n, 0.1)
    for pad in range(n_pads):
        t, touching = 0, bool(rng.integers(2))
        while t < steps:
            length = int(rng.integers(1, 2 * window_steps + 3))
            end = min(steps, t + length)
            if touching:
                force[t:end, pad] = threshold_n + scale * rng.uniform(0.01, 4.0, end - t)
            else:  # nothing, below Θ, or exactly Θ (eq. 2's ">" is strict: no touch)
                kind = int(rng.integers(3))
                below = threshold_n * rng.uniform(0.0, 0.99, end - t)
                force[t:end, pad] = (0.0, below, threshold_n)[kind]
            t, touching = end, not touching
    return force
