"""The stochastic policy of the paper's Section III-D, eqs. 5-8 (its update: ``learner``).

A two-layer network maps the module states x (I inputs) to J outputs

    net_j = Σ_i x_i w_ij,      y_j = tanh(net_j),                              (eq. 5)

and a Gaussian unit on each output draws the sensory input λ_j = y_j + σ n, n ~ N(0, 1)
(eqs. 6-7), with joint density g = Π_j g_j (eq. 8).

**Eq. 5 as printed** is y = (1 - e^net) / (1 + e^net) = -tanh(net / 2). Its slope,
dy/dnet = -(1 - y²)/2, has the opposite sign of the (1 - y²) factor of eq. 9, so eq. 9
applied to the printed eq. 5 climbs *down* the reward. With y = tanh(net) the factor is the
exact derivative, and eq. 9 is the exact log-likelihood gradient

    ∂ ln g / ∂w_ij = (λ_j - y_j)(1 - y_j²) x_i / σ²,

whose constant 1/σ² the learning rate α' of eq. 9 absorbs (``proleg.learners.learner``).
We use y = tanh(net).

Every array carries a leading batch axis B: weights are (B, I, J) so that B independent
learners (one per seed) step together; B = 1 is the same code.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from proleg.control._checks import batch_array, positive

ExplorationKind = Literal["output", "parameter"]
InputKind = Literal["module_state", "contact", "loss_of_touch"]
InputName = Literal["module_state", "contact", "loss_of_touch", "gait_phase", "pitch"]

#: The touch inputs (eqs. 2-3), one of which a plain-string ``policy.inputs`` names.
TOUCH_INPUTS = ("module_state", "contact", "loss_of_touch")
#: The inputs that read the inertial sensor (``robot.imu``, ``proleg.control.imu``).
SENSOR_INPUTS = ("pitch",)
#: The inputs that read the controller's gait clock (where in its period eq. 1 is).
CLOCK_INPUTS = ("gait_phase",)
#: Every name ``policy.inputs`` may list; each is I values (one per module).
INPUT_NAMES = TOUCH_INPUTS + CLOCK_INPUTS + SENSOR_INPUTS


def with_bias(module_state: np.ndarray, use_bias: bool) -> np.ndarray:
    """The network's input units x: the module states, plus a constant 1 if ``use_bias``."""
    if not use_bias:
        return module_state
    ones = np.ones(module_state.shape[:-1] + (1,), dtype=module_state.dtype)
    return np.concatenate([module_state, ones], axis=-1)


def mean_output(weights: np.ndarray, inputs: np.ndarray) -> np.ndarray:
    """Eq. 5 (corrected): y_j = tanh(Σ_i x_i w_ij).

    Args:
        weights: w, shape (B, I, J).
        inputs: x, shape (B, I).

    Returns:
        y, shape (B, J).
    """
    return np.tanh(np.einsum("bi,bij->bj", inputs, weights))


def log_density(sensory_input: np.ndarray, mean: np.ndarray, std: float) -> np.ndarray:
    """Eqs. 6 and 8: ln g = Σ_j ln N(λ_j; y_j, σ²), shape (B,)."""
    z = (sensory_input - mean) / std
    return np.sum(-0.5 * z**2 - np.log(np.sqrt(2.0 * np.pi) * std), axis=-1)


@dataclass(frozen=True)
class PolicyConfig:
    """Parameters of the network and its Gaussian units.

    Attributes:
        exploration_std: σ of the Gaussian units (eq. 6; the paper: 0.1), the initial
            σ of the weight perturbations with "parameter" exploration (the adaptive
            learner: 0.5), or the population learners' ν / σ₀ (default 0.3, ARS's).
        use_bias: append a constant input unit (the paper has none).
        init_weight_std: standard deviation of the random initial weights.
        noise_hold_steps: control steps for which each draw of the Gaussian noise n is
            held (1: a new draw every step, as in the paper's eq. 7). Holding it makes the
            exploration survive the behaviour adapter's low-pass filter (a deviation,
            off by default; see docs/reproduction.md).
        exploration: "output" puts the Gaussian units on the outputs (eqs. 6-7, the
            paper: ``--learner reinforce``); "parameter" (the default) draws the
            weights once per episode, w̃ = w + σ ε, and acts deterministically with
            them (policy gradient with parameter-based exploration, Sehnke et al.
            2010), so that eq. 9's (λ - y) becomes (w̃ - w). Each weight
            has its own σ (``GaussianPolicy.std``), which the learner may adapt
            (``learner.std_learning_rate``).
        inputs: "module_state" feeds the filtered S of eq. 3 to the network (the paper);
            "contact" feeds the raw contacts s of eq. 2; "loss_of_touch" feeds 1 - S, so
            that a module in "loss of touch" is the active unit and on flat ground (all
            S = 1, all x = 0) the net outputs y = 0 for any weights: the linear gait of
            the paper's Section III-C, which the feedback only distorts where touch is
            lost (a deviation, off by default; see docs/reproduction.md). A list names
            several inputs, concatenated in its order, each I values (one per module):
            the three above and "pitch", each module's body pitch from its inertial
            sensor (``proleg.control.imu``: clip(θ / θ_max, -1, 1); needs ``robot.imu =
            true``), e.g. ``["module_state", "pitch"]`` (2I inputs), and "gait_phase",
            where the gait is in its period: sin(2π (t mod T)/T + m θ) for m = 1..I, eq.
            1's phase of joint m (the J joints', and one more), which the controller's
            clock gives (``Controller.gait_phase_input``). A list of one touch input is
            that plain string (the same policy, policy file and export).
        antithetic: with "parameter" exploration, every second episode uses the mirrored
            perturbation -σε of the one before (symmetric sampling, Sehnke et al. 2010).
            With ``training.episodes_per_update = 2`` the update averages
            (r⁺ - b) ε + (r⁻ - b)(-ε) = (r⁺ - r⁻) ε: the baseline cancels and the pair's
            reward difference alone sets the step.
    """

    exploration_std: float = 0.3
    use_bias: bool = False
    init_weight_std: float = 0.1
    noise_hold_steps: int = 1
    exploration: ExplorationKind = "parameter"
    inputs: InputKind | tuple[InputName, ...] = "module_state"
    antithetic: bool = False

    def __post_init__(self) -> None:
        positive("policy.exploration_std", self.exploration_std)
        if not np.isfinite(self.init_weight_std) or self.init_weight_std < 0:
            raise ValueError(f"policy.init_weight_std must be >= 0, got {self.init_weight_std}")
        if self.noise_hold_steps < 1:
            raise ValueError(f"policy.noise_hold_steps must be >= 1, got {self.noise_hold_steps}")
        if self.exploration not in ("output", "parameter"):
            raise ValueError(
                f"policy.exploration must be 'output' or 'parameter', got {self.exploration!r}"
            )
        if isinstance(self.inputs, list | tuple):
            names = tuple(self.inputs)
            if (
                not names
                or any(not isinstance(n, str) or n not in INPUT_NAMES for n in names)
                or len(set(names)) != len(names)
            ):
                raise ValueError(
                    f"policy.inputs must list distinct names of {', '.join(INPUT_NAMES)} "
                    f"(at least one), got {list(names)!r}"
                )
            # one touch input is its plain string: the same policy file and export
            canonical = names[0] if len(names) == 1 and names[0] in TOUCH_INPUTS else names
            object.__setattr__(self, "inputs", canonical)
        elif self.inputs not in ("module_state", "contact", "loss_of_touch"):
            raise ValueError(
                "policy.inputs must be 'module_state', 'contact' or 'loss_of_touch', "
                f"got {self.inputs!r}"
            )
        if self.antithetic and self.exploration != "parameter":
            raise ValueError("policy.antithetic needs policy.exploration = 'parameter'")

    @property
    def input_names(self) -> tuple[str, ...]:
        """The network's inputs in order (``policy.inputs`` as a tuple), I values each."""
        return (self.inputs,) if isinstance(self.inputs, str) else tuple(self.inputs)

    @property
    def sensor_inputs(self) -> tuple[str, ...]:
        """The inputs that read the inertial sensor (``robot.imu``), in order."""
        return tuple(n for n in self.input_names if n in SENSOR_INPUTS)

    @property
    def clock_inputs(self) -> tuple[str, ...]:
        """The inputs that read the controller's gait clock ("gait_phase"), in order."""
        return tuple(n for n in self.input_names if n in CLOCK_INPUTS)

    def n_network_inputs(self, n_modules: int) -> int:
        """The network's inputs for I = ``n_modules`` modules, the bias unit not counted."""
        return int(n_modules) * len(self.input_names)


class GaussianPolicy:
    """The network of Fig. 4 with its Gaussian units, for a batch of B weight sets.

    Args:
        weights: w, shape (B, I, J) (I counts the bias unit when ``use_bias``).
        config: σ and the bias flag.
        rngs: one ``numpy.random.Generator`` per batch row for the exploration noise, so
            that row b draws the same numbers whatever else is in the batch.
        deterministic: remove the Gaussian units (λ = y), as after training.
    """

    def __init__(
        self,
        weights: np.ndarray,
        config: PolicyConfig,
        rngs: Sequence[np.random.Generator] | None = None,
        deterministic: bool = False,
    ) -> None:
        weights = np.array(weights, dtype=np.float64)
        if weights.ndim != 3:
            raise ValueError(
                f"weights must have shape (batch, inputs, outputs), got {weights.shape}"
            )
        if not np.all(np.isfinite(weights)):
            raise ValueError("weights contain NaN or infinite values")
        if not deterministic and (rngs is None or len(rngs) != weights.shape[0]):
            raise ValueError("rngs must hold one numpy.random.Generator per batch row")
        self.weights = weights
        self.config = config
        self.rngs = list(rngs) if rngs is not None else []
        self.deterministic = bool(deterministic)
        self._noise = np.zeros((weights.shape[0], weights.shape[2]))
        self._step = 0
        self.perturbation = np.zeros_like(weights)
        # the live σ: one per weight (parameter exploration) or, under output exploration,
        # one per output unit j (read from row 0 of each (I, J) table); it starts at
        # ``config.exploration_std`` and only the learner changes it
        self.std = np.full(weights.shape, config.exploration_std)
        self._mirror_next = False

    def reset(self) -> None:
        """Start an episode: fresh output noise next step, or fresh weight perturbations.

        With ``antithetic``, every second call mirrors the previous perturbation instead
        of drawing one; a new policy (or one restored at an update) starts with a draw.
        """
        self._step = 0
        if self.config.exploration == "parameter" and not self.deterministic:
            if self._mirror_next:
                self.perturbation = -self.perturbation
            else:
                self.perturbation = (
                    np.stack([rng.standard_normal(self.weights.shape[1:]) for rng in self.rngs])
                    * self.std
                )
            self._mirror_next = self.config.antithetic and not self._mirror_next

    @classmethod
    def random(
        cls,
        n_inputs: int,
        n_outputs: int,
        config: PolicyConfig,
        rngs: Sequence[np.random.Generator],
        deterministic: bool = False,
    ) -> GaussianPolicy:
        """Initial weights w ~ N(0, init_weight_std²), drawn from each row's own generator."""
        rows = n_inputs + int(config.use_bias)
        weights = np.stack(
            [rng.normal(0.0, config.init_weight_std, size=(rows, n_outputs)) for rng in rngs]
        )
        return cls(weights, config, rngs, deterministic)

    @property
    def batch_size(self) -> int:
        """Number of weight sets B."""
        return int(self.weights.shape[0])

    @property
    def n_inputs(self) -> int:
        """Number of module-state inputs (the bias unit not counted)."""
        return int(self.weights.shape[1]) - int(self.config.use_bias)

    @property
    def n_outputs(self) -> int:
        """Number of outputs J."""
        return int(self.weights.shape[2])

    def network_input(self, module_state: np.ndarray) -> np.ndarray:
        """The input units x for module states S of shape (B, I) (plus the bias unit)."""
        state = batch_array("module_state", module_state, self.n_inputs, self.batch_size)
        return with_bias(state, self.config.use_bias)

    def act(self, module_state: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Eqs. 5 and 7 for one control step.

        Args:
            module_state: S, shape (B, I).

        Returns:
            (x, y, λ), shapes (B, I'), (B, J), (B, J); λ = y when deterministic.
        """
        x = self.network_input(module_state)
        if self.config.exploration == "parameter" and not self.deterministic:
            y = mean_output(self.weights + self.perturbation, x)
            return x, y, y.copy()
        y = mean_output(self.weights, x)
        if self.deterministic:
            return x, y, y.copy()
        if self._step % self.config.noise_hold_steps == 0:
            self._noise = np.stack([rng.standard_normal(self.n_outputs) for rng in self.rngs])
        self._step += 1
        return x, y, y + self.std[:, 0, :] * self._noise  # σ_j: the live σ, one per unit
