"""The one interface the trainer drives every learner through: ask, observe, tell.

An update of any learner is a round of episodes: the trainer **asks** for the policy of
the round's worlds (``members`` episodes per seed, side by side), runs them while the
learner **observes** each control step, and **tells** it the episodes' rewards (eq. 10).

- ``ReinforceLearner``: the paper's eq. 9, one stochastic episode per seed a round; it is
  the learner whose update needs the steps, the per-step eligibility
  (λ_j,t - y_j,t)(1 - y_j,t²) x_i,t of the Gaussian units of eqs. 5-8, summed into eq. 9.
  Its update comes every ``training.episodes_per_update`` rounds (and after the last).
- ``PopulationSearch``: a population learner (``proleg.learners.population``), its P
  deterministic candidates a round; it updates at every round and ignores the steps.

Between updates each seed's whole state is a ``SeedState``, which checkpoints store.
"""

from __future__ import annotations

import abc
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from proleg.control.controller import ControlStep
from proleg.control.policy import GaussianPolicy, PolicyConfig
from proleg.learners.learner import EpisodicReinforce, LearnerConfig
from proleg.learners.names import KINDS
from proleg.learners.population import PopulationLearner, make_population_learner


@dataclass(frozen=True)
class SeedState:
    """One seed's learner between updates, as its checkpoint holds it.

    Attributes:
        weights: w, shape (I', J): the policy's weights, or a population learner's θ.
        learner: the learner's own state of this seed (arrays and plain numbers).
        exploration_std: the per-weight σ of eq. 9's parameter exploration, (I', J); None
            for a learner that keeps its σ in ``learner`` (or for checkpoints written
            before σ could adapt: the configured σ applies).
    """

    weights: np.ndarray
    learner: dict[str, Any]
    exploration_std: np.ndarray | None = None


class Learner(abc.ABC):
    """What the trainer asks of every learner: one round of episodes after another.

    Args:
        policy: the policy of the S x ``members`` worlds of a round (seed-major: the
            ``members`` worlds of seed 0 first).
        members: episodes per seed in one round.
    """

    #: True for a learner whose update needs every control step (``observe_step``): its
    #: round runs on one batched stochastic controller. False: the round's policy is
    #: deterministic, and each world may be run (and rerun) on its own.
    observes_steps: bool = False

    def __init__(self, policy: GaussianPolicy, members: int) -> None:
        self.policy = policy
        self.members = members

    @abc.abstractmethod
    def ask(self) -> GaussianPolicy:
        """The policy of the next round's worlds (``policy``, its weights set)."""

    def observe_step(self, step: ControlStep, active: np.ndarray) -> None:
        """One control step of every world; ``active`` marks those still on the track."""
        del step, active

    @abc.abstractmethod
    def tell(self, reward: np.ndarray, final: bool) -> None:
        """The round's rewards r (eq. 10), shape (S, members); ``final``: the run's last."""

    @property
    @abc.abstractmethod
    def between_updates(self) -> bool:
        """True right after an update: a state to checkpoint and resume from."""

    @property
    @abc.abstractmethod
    def exploration_std(self) -> np.ndarray:
        """Each seed's exploration scale for the next round (mean σ), shape (S,)."""

    @property
    @abc.abstractmethod
    def weights(self) -> np.ndarray:
        """Each seed's trained weights w, shape (S, I', J)."""

    @abc.abstractmethod
    def seed_state(self, seed_index: int) -> SeedState:
        """One seed's state, copied; taken between updates only."""

    @abc.abstractmethod
    def load_seed_states(self, states: Sequence[SeedState]) -> None:
        """Restore every seed (one state per seed, in order) from ``seed_state``'s."""


class ReinforceLearner(Learner):
    """The paper's episodic REINFORCE (eq. 9) through ``Learner``: ``EpisodicReinforce``.

    A round is one episode per seed of the stochastic policy (eqs. 5-8, noise from each
    seed's generator); every step's eligibility is accumulated (``observe_step``), and
    eq. 9 updates w (and σ, if it adapts) every ``episodes_per_update`` rounds.

    Args:
        config: the learner's settings.
        policy: the stochastic policy of the S seeds.
        episodes_per_update: rounds per update (``training.episodes_per_update``).
    """

    observes_steps = True

    def __init__(
        self, config: LearnerConfig, policy: GaussianPolicy, episodes_per_update: int
    ) -> None:
        super().__init__(policy, 1)
        self.reinforce = EpisodicReinforce(config, policy.weights.shape)
        self.episodes_per_update = episodes_per_update

    def ask(self) -> GaussianPolicy:
        """The policy itself: it draws its own exploration as it runs."""
        return self.policy

    def observe_step(self, step: ControlStep, active: np.ndarray) -> None:
        """Accumulate the step's eligibility of eq. 9."""
        self.reinforce.observe_step(step, active)

    def tell(self, reward: np.ndarray, final: bool) -> None:
        """Close the episode; apply eq. 9 if an update is due (or the run ends)."""
        self.reinforce.finish_episode(self.policy, np.asarray(reward)[:, 0])
        if self.reinforce.pending_episodes == self.episodes_per_update or final:
            self.reinforce.update_policy(self.policy)

    @property
    def between_updates(self) -> bool:
        """No episode waits for an update."""
        return self.reinforce.pending_episodes == 0

    @property
    def exploration_std(self) -> np.ndarray:
        """The mean σ over the weights (or outputs), per seed."""
        return self.policy.std.mean(axis=(1, 2))

    @property
    def weights(self) -> np.ndarray:
        """The policy's weights."""
        return self.policy.weights

    def seed_state(self, seed_index: int) -> SeedState:
        """w, the learner's state sliced to the seed's row, and σ."""
        b = seed_index
        state = self.reinforce.state_dict()
        return SeedState(
            weights=self.policy.weights[b].copy(),
            learner={
                key: value[b : b + 1].copy() if isinstance(value, np.ndarray) else value
                for key, value in state.items()
            },
            exploration_std=self.policy.std[b].copy(),
        )

    def load_seed_states(self, states: Sequence[SeedState]) -> None:
        """w, the learner's rows and (where every state has it) σ."""
        self.policy.weights = np.stack([s.weights for s in states])
        self.reinforce.load_state_dict(
            {
                key: np.concatenate([s.learner[key] for s in states])
                if isinstance(value, np.ndarray)
                else value
                for key, value in states[0].learner.items()
            }
        )
        stds = [s.exploration_std for s in states]
        if all(std is not None for std in stds):
            self.policy.std = np.stack(stds)


class PopulationSearch(Learner):
    """A population learner through ``Learner``: a round is one update of P candidates.

    Args:
        learner: the population learner (its θ of shape (S, n)).
        policy: the deterministic policy of the S x P candidates.
    """

    def __init__(self, learner: PopulationLearner, policy: GaussianPolicy) -> None:
        super().__init__(policy, learner.population)
        self.learner = learner
        self._shape = policy.weights.shape[1:]

    def ask(self) -> GaussianPolicy:
        """The policy whose weights are the learner's next candidates θ_k."""
        candidates = self.learner.ask()
        self.policy.weights = candidates.reshape(-1, *self._shape)
        return self.policy

    def tell(self, reward: np.ndarray, final: bool) -> None:
        """The learner's update from the candidates' rewards."""
        del final
        self.learner.tell(reward)

    @property
    def between_updates(self) -> bool:
        """Always: every round is an update."""
        return True

    @property
    def exploration_std(self) -> np.ndarray:
        """The learner's exploration scale."""
        return self.learner.exploration_std

    @property
    def weights(self) -> np.ndarray:
        """The learner's mean θ, as weights."""
        return self.learner.mean.reshape(self.learner.seeds, *self._shape)

    def seed_state(self, seed_index: int) -> SeedState:
        """θ as weights, and the learner's ``seed_state``."""
        return SeedState(
            weights=self.learner.mean[seed_index].reshape(self._shape).copy(),
            learner=self.learner.seed_state(seed_index),
        )

    def load_seed_states(self, states: Sequence[SeedState]) -> None:
        """The learner's states (θ is among them)."""
        self.learner.load_seed_states([s.learner for s in states])


def make_learner(
    config: LearnerConfig,
    policy_config: PolicyConfig,
    weights: np.ndarray,
    rngs: Sequence[np.random.Generator],
    episodes_per_update: int = 1,
) -> Learner:
    """The learner of ``config.kind``, starting from ``weights``.

    Args:
        config: the learner's settings.
        policy_config: the policy's (``exploration_std``: the initial σ of either kind).
        weights: the initial w of every seed, (S, I', J).
        rngs: one exploration generator per seed.
        episodes_per_update: REINFORCE's rounds per update.
    """
    if not KINDS[config.kind].population:
        policy = GaussianPolicy(weights, policy_config, list(rngs))
        return ReinforceLearner(config, policy, episodes_per_update)
    members = config.population
    policy = GaussianPolicy(np.repeat(weights, members, axis=0), policy_config, deterministic=True)
    population = make_population_learner(
        config, weights.reshape(len(weights), -1), policy_config.exploration_std, list(rngs)
    )
    return PopulationSearch(population, policy)
