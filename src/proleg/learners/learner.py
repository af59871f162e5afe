"""The policy's episodic update, the second half of the paper's Section III-D: eq. 9.

    Δw_ij = α' (r - b) Σ_t (λ_j,t - y_j,t)(1 - y_j,t²) x_i,t                    (eq. 9)

after each episode, with r the episode's reward (eq. 10) and b a baseline (the paper: 0).
``EpisodicLearner`` is the interface the trainer drives; ``EpisodicReinforce`` is the
paper's learner, with the options of parameter-based exploration (Sehnke et al. 2010):
the perturbation w̃ - w as eligibility, a per-weight σ adapted by the reward, several
episodes averaged per update. Every array carries the leading batch axis B of the policy.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import Literal

import numpy as np

from proleg.control._checks import in_range, positive
from proleg.control.controller import ControlStep
from proleg.control.policy import GaussianPolicy
from proleg.learners.names import KINDS, kind_choices

BaselineKind = Literal["zero", "moving_average"]
EligibilityKind = Literal["sum", "mean"]
#: ``proleg.learners.names.KINDS``, spelled out for type checkers (a test keeps them equal)
LearnerKind = Literal["reinforce", "pgpe", "ars", "cmaes"]
FitnessShaping = Literal["none", "std", "centered_rank"]


def eligibility_increment(
    network_input: np.ndarray, mean: np.ndarray, sensory_input: np.ndarray
) -> np.ndarray:
    """Eq. 9's characteristic eligibility of one step: (λ_j - y_j)(1 - y_j²) x_i.

    This is σ² · ∂ ln g / ∂w_ij (tested against finite differences of ``log_density``).

    Args:
        network_input: x, shape (B, I).
        mean: y, shape (B, J).
        sensory_input: λ, shape (B, J).

    Returns:
        Shape (B, I, J).
    """
    delta = (sensory_input - mean) * (1.0 - mean**2)
    return network_input[:, :, None] * delta[:, None, :]


@dataclass(frozen=True)
class LearnerConfig:
    """The learner: the episodic update of eq. 9, or a population learner.

    Attributes:
        kind: "ars" (the default since the learners' comparison, docs/learners.md:
            augmented random search, Mania et al. 2018, V1-t), "pgpe" (symmetric PGPE,
            Sehnke et al. 2010) or "cmaes" (CMA-ES through the ``cma`` package): the
            population learners of ``proleg.learners.population``, which draw their own
            weight perturbations and run ``population`` deterministic episodes per update,
            side by side in one batch; or "reinforce", the paper's eq. 9 (the learner of
            ``--learner reinforce`` and ``--learner adaptive``), whose options
            ``policy.exploration``, ``policy.antithetic`` and
            ``training.episodes_per_update`` must stay at their defaults with the others.
        learning_rate: α of ARS's and PGPE's mean update (default 0.05, ARS's); α' of
            eq. 9 with "reinforce" (the adaptive learner's 1.0; the paper's 0.1).
        baseline: "zero" for the paper's b = 0, or "moving_average" of past rewards (the
            default).
        baseline_decay: weight of the old baseline in the moving average.
        eligibility: "sum" over the episode's steps (the paper's Σ_t) or their "mean".
        std_learning_rate: α_σ of the parameter-exploration σ update (Sehnke et al.
            2010) Δσ = α_σ (r - b)(ε² - σ²)/σ per weight, ε = w̃ - w; 0 keeps σ fixed
            (default 0; the adaptive learner's 0.5; the paper's has no σ to adapt). Needs
            ``policy.exploration = "parameter"`` and a moving-average baseline with
            "reinforce".
        std_min: the least σ the update may leave (PGPE, reinforce), and the floor of
            ARS's ν under ``std_decay``.
        std_decay: ARS's ν schedule: after update k the noise is
            max(std_min, ν₀ · std_decay^k) (ν₀ = ``policy.exploration_std``); 1 keeps ν
            fixed at ν₀ (the default, Mania et al.'s). Shrinking ν brings the candidates,
            whose episodes are the training reward, toward the policy being learned.
        population: candidates per update of the population learners (PGPE's and ARS's
            must be even: ± pairs); unused by "reinforce".
        fitness_shaping: how PGPE shapes a population's rewards before its update:
            "std" (divided by their standard deviation), "centered_rank" or "none".
        top_directions: ARS's b, the best directions an update uses (0: all of them;
            default 2 of the 4 ± directions).
    """

    kind: LearnerKind = "ars"
    learning_rate: float = 0.05
    baseline: BaselineKind = "moving_average"
    baseline_decay: float = 0.9
    eligibility: EligibilityKind = "sum"
    std_learning_rate: float = 0.0
    std_min: float = 0.05
    population: int = 8
    fitness_shaping: FitnessShaping = "std"
    top_directions: int = 2
    std_decay: float = 1.0

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"learner.kind must be {kind_choices()}, got {self.kind!r}")
        positive("learner.learning_rate", self.learning_rate)
        in_range("learner.population", self.population, 2, 4096)
        if self.kind in ("pgpe", "ars") and self.population % 2:
            raise ValueError(
                f"learner.population must be even for learner.kind = '{self.kind}' "
                f"(symmetric ± pairs), got {self.population}"
            )
        if self.fitness_shaping not in ("none", "std", "centered_rank"):
            raise ValueError(
                "learner.fitness_shaping must be 'none', 'std' or 'centered_rank', "
                f"got {self.fitness_shaping!r}"
            )
        if self.kind == "ars":  # (unused by the others, whatever its value)
            in_range("learner.top_directions", self.top_directions, 0, self.population // 2)
        if self.baseline not in ("zero", "moving_average"):
            raise ValueError(
                f"learner.baseline must be 'zero' or 'moving_average', got {self.baseline!r}"
            )
        if not 0.0 <= self.baseline_decay < 1.0:
            raise ValueError(f"learner.baseline_decay must be in [0, 1), got {self.baseline_decay}")
        if self.eligibility not in ("sum", "mean"):
            raise ValueError(
                f"learner.eligibility must be 'sum' or 'mean', got {self.eligibility!r}"
            )
        if not np.isfinite(self.std_learning_rate) or self.std_learning_rate < 0:
            raise ValueError(
                f"learner.std_learning_rate must be >= 0, got {self.std_learning_rate}"
            )
        positive("learner.std_min", self.std_min)
        if not 0.0 < self.std_decay <= 1.0:
            raise ValueError(f"learner.std_decay must be in (0, 1], got {self.std_decay}")
        if (
            self.std_learning_rate > 0
            and not KINDS[self.kind].population
            and (self.baseline != "moving_average")
        ):
            raise ValueError(
                "learner.std_learning_rate > 0 needs learner.baseline = 'moving_average'"
            )


class EpisodicLearner(abc.ABC):
    """What the trainer asks of a learner of the policy's weights, one episode at a time.

    Per control step the learner sees the controller's quantities (``observe_step``); at
    the end of each episode, the policy that ran it and the rewards (``finish_episode``);
    when the trainer says an update is due (``training.episodes_per_update`` episodes, or
    the last episode), it changes the policy in place (``update_policy``). Between updates
    its whole state is ``state_dict()``: arrays with the batch axis first and plain
    integers, which checkpoints store per seed.
    """

    @property
    @abc.abstractmethod
    def pending_episodes(self) -> int:
        """Episodes finished since the last update."""

    @abc.abstractmethod
    def observe_step(self, step: ControlStep, active: np.ndarray) -> None:
        """One control step of every world; ``active`` (B,) marks those still on the track."""

    @abc.abstractmethod
    def finish_episode(self, policy: GaussianPolicy, reward: np.ndarray) -> None:
        """The episode that ``policy`` ran ended with ``reward`` (B,)."""

    @abc.abstractmethod
    def update_policy(self, policy: GaussianPolicy) -> None:
        """Update ``policy`` (its weights, and its σ if the learner adapts it) in place."""

    @abc.abstractmethod
    def state_dict(self) -> dict[str, np.ndarray | int]:
        """The state between updates (batch axis first in every array)."""

    @abc.abstractmethod
    def load_state_dict(self, state: dict[str, np.ndarray | int]) -> None:
        """Restore a state written by ``state_dict``."""


class EpisodicReinforce(EpisodicLearner):
    """Episodic REINFORCE (eq. 9): Δw = α'(r - b) Σ_t (λ_t - y_t)(1 - y_t²) x_t.

    Through ``EpisodicLearner``; or by hand: ``accumulate`` once per control step,
    ``end_episode`` once per episode and ``apply`` once per update (``update`` for both).

    Args:
        config: learning rate, baseline and eligibility normalisation.
        weight_shape: (B, I, J).
    """

    def __init__(self, config: LearnerConfig, weight_shape: tuple[int, int, int]) -> None:
        self.config = config
        self.eligibility = np.zeros(weight_shape)
        self.steps = 0
        self.baseline = np.zeros(weight_shape[0])
        self.episodes = 0
        self._std_eligibility: np.ndarray | None = None
        self._pending: list[tuple[np.ndarray, np.ndarray, np.ndarray | None]] = []

    @property
    def pending_episodes(self) -> int:
        """Episodes finished since the last update."""
        return len(self._pending)

    def accumulate(
        self,
        network_input: np.ndarray,
        mean: np.ndarray,
        sensory_input: np.ndarray,
        active: np.ndarray | None = None,
    ) -> None:
        """Add one step's eligibility (λ - y)(1 - y²) x.

        Args:
            network_input: x, (B, I).
            mean: y, (B, J).
            sensory_input: λ, (B, J).
            active: (B,) bool, the rows whose step counts (None: all); a robot that left
                the track adds nothing.
        """
        increment = eligibility_increment(network_input, mean, sensory_input)
        if active is not None:
            increment *= active[:, None, None]
        self.eligibility += increment
        self.steps += 1

    # -- the EpisodicLearner interface --------------------------------------------------------
    def observe_step(self, step: ControlStep, active: np.ndarray) -> None:
        """Accumulate the step's eligibility (``accumulate``)."""
        self.accumulate(step.network_input, step.mean, step.sensory_input, active)

    def finish_episode(self, policy: GaussianPolicy, reward: np.ndarray) -> None:
        """Close the episode; under parameter exploration its eligibility is ε = w̃ - w."""
        if policy.config.exploration == "parameter":
            self.add_eligibility(policy.perturbation)
            self.add_exploration(policy.perturbation, policy.std)
        self.end_episode(reward)

    def update_policy(self, policy: GaussianPolicy) -> None:
        """σ (``apply_std``), then the weights (``apply``, eq. 9)."""
        policy.std = self.apply_std(policy.std)
        policy.weights = self.apply(policy.weights)

    # -- the parts -----------------------------------------------------------------------------
    def add_eligibility(self, eligibility: np.ndarray) -> None:
        """Add an episode-level eligibility, such as the weight perturbation w̃ - w."""
        self.eligibility += eligibility

    def add_exploration(self, perturbation: np.ndarray, std: np.ndarray) -> None:
        """Record this episode's weight perturbation ε = w̃ - w under σ, for ``apply_std``.

        Args:
            perturbation: ε, shape (B, I, J).
            std: σ, shape (B, I, J).
        """
        self._std_eligibility = (perturbation**2 - std**2) / std

    def end_episode(self, reward: np.ndarray) -> None:
        """Close the episode: keep its eligibility and reward r (B,) for the next update."""
        reward = np.asarray(reward, dtype=np.float64).reshape(-1)
        if reward.shape[0] != self.eligibility.shape[0] or not np.all(np.isfinite(reward)):
            raise ValueError(
                f"reward must be {self.eligibility.shape[0]} finite values, got {reward}"
            )
        eligibility = self.eligibility
        if self.config.eligibility == "mean":
            eligibility = eligibility / max(self.steps, 1)
        self._pending.append((eligibility, reward, self._std_eligibility))
        self.eligibility = np.zeros_like(self.eligibility)
        self._std_eligibility = None
        self.steps = 0

    def apply_std(self, std: np.ndarray) -> np.ndarray:
        """The σ update over the episodes closed since the last update; call before ``apply``.

        Δσ = α_σ mean_k (r_k - b)(ε_k² - σ²)/σ with the baseline b of ``apply``; for an
        antithetic pair (ε, -ε) this is Sehnke et al.'s symmetric ((r⁺ + r⁻)/2 - b) term.

        Args:
            std: σ, shape (B, I, J); not modified.

        Returns:
            The new σ, at least ``std_min``; ``std`` itself when α_σ = 0.
        """
        rate = self.config.std_learning_rate
        recorded = [(r, e) for _, r, e in self._pending if e is not None]
        if rate == 0 or not recorded:
            return std
        step = np.zeros_like(std)
        for reward, std_eligibility in recorded:
            step += (reward - self.baseline)[:, None, None] * std_eligibility
        return np.maximum(std + rate * step / len(recorded), self.config.std_min)

    def apply(self, weights: np.ndarray) -> np.ndarray:
        """Eq. 9 over the episodes closed since the last update, their Δw averaged.

        With one episode per update this is the paper's Δw = α'(r - b) e.

        Args:
            weights: w, shape (B, I, J); not modified.

        Returns:
            The new weights, shape (B, I, J).
        """
        if not self._pending:
            raise ValueError("no finished episode to learn from")
        step = np.zeros_like(weights)
        for eligibility, reward, _ in self._pending:
            step += (reward - self.baseline)[:, None, None] * eligibility
        new_weights = weights + self.config.learning_rate * step / len(self._pending)
        for _, reward, _ in self._pending:
            if self.config.baseline == "moving_average":
                decay = self.config.baseline_decay if self.episodes > 0 else 0.0
                self.baseline = decay * self.baseline + (1.0 - decay) * reward
            self.episodes += 1
        self._pending = []
        return new_weights

    def update(self, weights: np.ndarray, reward: np.ndarray) -> np.ndarray:
        """Close the episode and apply eq. 9 at once (one episode per update).

        Args:
            weights: w, shape (B, I, J); not modified.
            reward: r per batch row, shape (B,).

        Returns:
            The new weights, shape (B, I, J).
        """
        self.end_episode(reward)
        return self.apply(weights)

    def state_dict(self) -> dict[str, np.ndarray | int]:
        """The learner's state, for checkpoints (taken between updates only)."""
        if self._pending:
            raise ValueError("the learner's state is taken between updates only")
        return {
            "eligibility": self.eligibility.copy(),
            "steps": self.steps,
            "baseline": self.baseline.copy(),
            "episodes": self.episodes,
        }

    def load_state_dict(self, state: dict[str, np.ndarray | int]) -> None:
        """Restore a state written by ``state_dict``."""
        self.eligibility = np.array(state["eligibility"], dtype=np.float64)
        self.steps = int(state["steps"])
        self.baseline = np.array(state["baseline"], dtype=np.float64)
        self.episodes = int(state["episodes"])
