"""Population learners: black-box search over the policy's weights, a population per update.

Where ``EpisodicReinforce`` (eq. 9) follows the log-likelihood gradient of one episode at a
time, these learners treat the network's weights w (the I' x J of eq. 5, flattened to n
numbers) as a point θ to search: each update asks for a population of P candidates θ_k,
one deterministic episode each (no Gaussian units on the outputs), and is told their
rewards r_k (eq. 10). The trainer runs the P episodes of every seed as one lockstep batch.

- ``SymmetricPGPE`` (Sehnke et al. 2010, symmetric sampling): P/2 pairs θ = μ ± ε_k,
  ε_k ~ N(0, diag σ²),

      Δμ = α mean_k ε_k (r_k⁺ - r_k⁻) / 2
      Δσ = α_σ mean_k ((r_k⁺ + r_k⁻)/2 - b)(ε_k² - σ²)/σ        (b: moving average)

  with the rewards shaped first (``learner.fitness_shaping``).
- ``AugmentedRandomSearch`` (Mania et al. 2018, ARS V1-t): P/2 directions δ_k ~ N(0, I),
  θ = μ ± ν δ_k; of the b best directions (by max(r⁺, r⁻))

      Δμ = α / (b σ_R) Σ_k (r_k⁺ - r_k⁻) δ_k,      σ_R the std of those 2b rewards.
- ``CovarianceMatrixAdaptation``: CMA-ES (Hansen) through the ``cma`` package's ask/tell,
  one ``CMAEvolutionStrategy`` per seed, minimising -r. ``cma`` would seed and sample
  numpy's global generator: here it gets no seed (``seed = nan``) and draws every normal
  number from the seed's own ``Generator`` (its ``randn`` option), and its whole state
  goes into the checkpoint (pickled: a checkpoint is the user's own trusted file).

Every array carries the leading seed axis S; each seed's row depends on its own
``Generator`` only, so a seed trained alone or beside others gives the same bits.
"""

from __future__ import annotations

import abc
import io
import math
import pickle
from collections.abc import Sequence
from typing import Any

import numpy as np

from proleg.control._checks import MissingOptionalPackage
from proleg.learners.learner import LearnerConfig
from proleg.learners.names import POPULATION_KINDS


def shape_fitness(reward: np.ndarray, kind: str) -> np.ndarray:
    """Fitness shaping of one population's rewards, per seed row.

    Args:
        reward: r, shape (S, P).
        kind: "none" (r itself), "std" (r divided by the row's standard deviation; a row
            of equal rewards stays as it is), or "centered_rank" (ranks mapped to
            [-0.5, 0.5], ties broken by order: invariant to any monotone change of r).

    Returns:
        Shape (S, P).
    """
    reward = np.asarray(reward, dtype=np.float64)
    if kind == "none":
        return reward
    if kind == "std":
        std = reward.std(axis=1, keepdims=True)
        return reward / np.where(std > 0, std, 1.0)
    if kind == "centered_rank":
        ranks = np.argsort(np.argsort(reward, axis=1, kind="stable"), axis=1, kind="stable")
        size = reward.shape[1]
        return ranks / max(size - 1, 1) - 0.5
    raise ValueError(f"unknown fitness shaping {kind!r}")


class PopulationLearner(abc.ABC):
    """What the trainer asks of a population learner.

    Args:
        config: the learner's settings (``learner.*``).
        mean: the initial weights θ, shape (S, n).
        std: the initial exploration scale (``policy.exploration_std``): σ of PGPE, ν of
            ARS, σ₀ of CMA-ES.
        rngs: one ``numpy.random.Generator`` per seed; every draw of seed s comes from
            ``rngs[s]``.
    """

    def __init__(
        self,
        config: LearnerConfig,
        mean: np.ndarray,
        std: float,
        rngs: Sequence[np.random.Generator],
    ) -> None:
        mean = np.array(mean, dtype=np.float64)
        if mean.ndim != 2 or len(rngs) != mean.shape[0]:
            raise ValueError("mean must be (seeds, parameters) with one generator per seed")
        self.config = config
        self.population = config.population
        self.rngs = list(rngs)
        self._mean = mean
        self._std0 = float(std)
        self.updates = 0

    @property
    def seeds(self) -> int:
        """S, the seeds stepped together."""
        return int(self._mean.shape[0])

    @property
    def mean(self) -> np.ndarray:
        """The current solution θ of each seed, shape (S, n): the policy after training."""
        return self._mean

    @property
    @abc.abstractmethod
    def exploration_std(self) -> np.ndarray:
        """Each seed's exploration scale now (the mean σ over the weights), shape (S,)."""

    @abc.abstractmethod
    def ask(self) -> np.ndarray:
        """The next population: candidates θ_k, shape (S, P, n)."""

    @abc.abstractmethod
    def tell(self, reward: np.ndarray) -> None:
        """The rewards of the last ``ask``'s candidates, shape (S, P): update θ."""

    def seed_state(self, seed_index: int) -> dict[str, np.ndarray | int]:
        """One seed's whole state between updates, for its checkpoint."""
        return {
            "mean": self._mean[seed_index].copy(),
            "updates": self.updates,
            **self._extra_state(seed_index),
        }

    def load_seed_states(self, states: Sequence[dict[str, Any]]) -> None:
        """Restore every seed from ``seed_state`` dictionaries (one per seed, in order)."""
        if len(states) != self.seeds:
            raise ValueError(f"{len(states)} states for {self.seeds} seeds")
        self._mean = np.stack([np.asarray(s["mean"], dtype=np.float64) for s in states])
        self.updates = int(states[0]["updates"])
        self._load_extra(states)

    def _extra_state(self, seed_index: int) -> dict[str, np.ndarray | int]:
        return {}

    def _load_extra(self, states: Sequence[dict[str, Any]]) -> None:
        return None

    def _check_reward(self, reward: np.ndarray) -> np.ndarray:
        reward = np.asarray(reward, dtype=np.float64)
        if reward.shape != (self.seeds, self.population) or not np.all(np.isfinite(reward)):
            raise ValueError(
                f"reward must be {self.seeds} x {self.population} finite values, "
                f"got shape {reward.shape}"
            )
        return reward


class _Symmetric(PopulationLearner):
    """Shared by PGPE and ARS: P/2 perturbations, each tried with + and - sign."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        if self.population % 2:
            raise ValueError(
                f"learner.population must be even for learner.kind = '{self.config.kind}' "
                f"(symmetric pairs), got {self.population}"
            )
        self._epsilon: np.ndarray | None = None

    def _draw(self, scale: np.ndarray) -> np.ndarray:
        """ε (S, P/2, n): standard normals from each seed's generator, times ``scale``."""
        pairs, n = self.population // 2, self._mean.shape[1]
        normal = np.stack([rng.standard_normal((pairs, n)) for rng in self.rngs])
        return normal * scale[:, None, :]

    def ask(self) -> np.ndarray:
        """θ = μ + ε_k for the first half of the population, μ - ε_k for the second."""
        self._epsilon = self._draw(self._scale())
        return np.concatenate(
            [self._mean[:, None, :] + self._epsilon, self._mean[:, None, :] - self._epsilon],
            axis=1,
        )

    def _pairs(self, reward: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(ε, r⁺, r⁻) of the last ask; rewards (S, P)."""
        if self._epsilon is None:
            raise ValueError("tell() before ask()")
        epsilon, self._epsilon = self._epsilon, None
        half = self.population // 2
        return epsilon, reward[:, :half], reward[:, half:]

    @abc.abstractmethod
    def _scale(self) -> np.ndarray:
        """The perturbation scale per parameter, (S, n)."""


class SymmetricPGPE(_Symmetric):
    """Symmetric PGPE (Sehnke et al. 2010): see the module docstring.

    Uses ``learning_rate`` (α), ``std_learning_rate`` (α_σ, 0 keeps σ fixed), ``std_min``,
    ``baseline_decay`` (of the σ update's baseline b) and ``fitness_shaping``.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.std = np.full(self._mean.shape, self._std0)
        self.baseline = np.zeros(self.seeds)

    @property
    def exploration_std(self) -> np.ndarray:
        """Mean σ over the weights, per seed."""
        return self.std.mean(axis=1)

    def _scale(self) -> np.ndarray:
        return self.std

    def tell(self, reward: np.ndarray) -> None:
        """Δμ from each pair's reward difference, Δσ from its mean against b."""
        reward = self._check_reward(reward)
        epsilon, _, _ = self._pairs(reward)
        shaped = shape_fitness(reward, self.config.fitness_shaping)
        half = self.population // 2
        plus, minus = shaped[:, :half], shaped[:, half:]
        step = np.mean(epsilon * ((plus - minus) / 2)[:, :, None], axis=1)
        rate = self.config.std_learning_rate
        if rate > 0:
            decay = self.config.baseline_decay if self.updates > 0 else 0.0
            mean_pair = (plus + minus) / 2
            baseline = decay * self.baseline + (1 - decay) * mean_pair.mean(axis=1)
            self.baseline = baseline
            std_step = np.mean(
                (mean_pair - baseline[:, None])[:, :, None]
                * (epsilon**2 - self.std[:, None, :] ** 2)
                / self.std[:, None, :],
                axis=1,
            )
            self.std = np.maximum(self.std + rate * std_step, self.config.std_min)
        self._mean = self._mean + self.config.learning_rate * step
        self.updates += 1

    def _extra_state(self, seed_index: int) -> dict[str, np.ndarray | int]:
        return {"std": self.std[seed_index].copy(), "baseline": self.baseline[seed_index]}

    def _load_extra(self, states: Sequence[dict[str, Any]]) -> None:
        self.std = np.stack([np.asarray(s["std"], dtype=np.float64) for s in states])
        self.baseline = np.array([float(s["baseline"]) for s in states])


class AugmentedRandomSearch(_Symmetric):
    """ARS V1-t (Mania et al. 2018): see the module docstring.

    Uses ``learning_rate`` (α), ``policy.exploration_std`` (ν₀), ``top_directions``
    (b; 0 uses every direction) and ``std_decay`` with ``std_min`` (ν's schedule).
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._asked_nu = self._std0

    @property
    def nu(self) -> float:
        """ν of the next ``ask``: ν₀, or max(std_min, ν₀ · std_decay^updates)."""
        decay = self.config.std_decay
        if decay == 1.0:
            return self._std0
        return max(self.config.std_min, self._std0 * decay**self.updates)

    @property
    def exploration_std(self) -> np.ndarray:
        """ν, per seed."""
        return np.full(self.seeds, self.nu)

    def _scale(self) -> np.ndarray:
        self._asked_nu = self.nu
        return np.full(self._mean.shape, self._asked_nu)

    def tell(self, reward: np.ndarray) -> None:
        """The b best directions' reward differences, over their rewards' std."""
        reward = self._check_reward(reward)
        epsilon, plus, minus = self._pairs(reward)
        delta = epsilon / self._asked_nu  # the unit directions δ_k
        pairs = plus.shape[1]
        top = self.config.top_directions or pairs
        if top > pairs:
            raise ValueError(
                f"learner.top_directions ({top}) must be <= learner.population / 2 ({pairs})"
            )
        best = np.argsort(-np.maximum(plus, minus), axis=1, kind="stable")[:, :top]
        rows = np.arange(self.seeds)[:, None]
        plus_b, minus_b, delta_b = plus[rows, best], minus[rows, best], delta[rows, best]
        spread = np.concatenate([plus_b, minus_b], axis=1).std(axis=1)
        spread = np.where(spread > 0, spread, 1.0)
        step = np.sum((plus_b - minus_b)[:, :, None] * delta_b, axis=1)
        self._mean = self._mean + self.config.learning_rate / (top * spread)[:, None] * step
        self.updates += 1


class _GeneratorNormals:
    """``cma``'s ``randn(*shape)`` drawn from one ``numpy.random.Generator``.

    Pickled without its generator: the learner re-attaches the seed's own after a restore.
    """

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng: np.random.Generator | None = rng

    def __call__(self, *shape: int) -> np.ndarray:
        if self.rng is None:
            raise RuntimeError("no generator attached")
        return self.rng.standard_normal(shape)

    def __getstate__(self) -> dict[str, Any]:
        return {"rng": None}


class CovarianceMatrixAdaptation(PopulationLearner):
    """CMA-ES through ``cma`` (ask/tell), one strategy per seed: see the module docstring.

    Uses ``population`` (λ) and ``policy.exploration_std`` (σ₀); ``cma``'s own defaults
    for everything else (weights, learning rates of C and σ).
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        if self.population < 2:
            raise ValueError(f"learner.population must be >= 2 for CMA-ES, got {self.population}")
        self._strategies = [
            self._new(row, rng) for row, rng in zip(self._mean, self.rngs, strict=True)
        ]
        self._asked: list[list[np.ndarray]] | None = None

    def _new(self, mean: np.ndarray, rng: np.random.Generator) -> Any:
        cma = import_cma()
        # only what ask and tell read: the trainer never calls ``stop``, ``disp`` or the
        # logger, so cma's termination tolerances and log options change nothing here
        options = {
            "popsize": self.population,
            "randn": _GeneratorNormals(rng),
            "seed": math.nan,  # no seeding of numpy's global generator
            "verbose": -9,  # no banner at construction
        }
        return cma.CMAEvolutionStrategy(mean.tolist(), self._std0, options)

    @property
    def mean(self) -> np.ndarray:
        """Each strategy's distribution mean (the policy after training), (S, n)."""
        return np.stack([np.asarray(es.mean, dtype=np.float64) for es in self._strategies])

    @property
    def exploration_std(self) -> np.ndarray:
        """σ times the mean axis length √diag(C), per seed."""
        return np.array(
            [float(es.sigma * np.mean(np.sqrt(es.sm.variances))) for es in self._strategies]
        )

    def ask(self) -> np.ndarray:
        """λ candidates per seed from its strategy."""
        self._asked = [es.ask() for es in self._strategies]
        return np.stack([np.stack(candidates) for candidates in self._asked])

    def tell(self, reward: np.ndarray) -> None:
        """Each strategy told -r (``cma`` minimises)."""
        reward = self._check_reward(reward)
        if self._asked is None:
            raise ValueError("tell() before ask()")
        for es, candidates, row in zip(self._strategies, self._asked, reward, strict=True):
            es.tell(candidates, (-row).tolist())
        self._asked = None
        self.updates += 1

    def seed_state(self, seed_index: int) -> dict[str, np.ndarray | int]:
        """The strategy pickled (as bytes in a uint8 array), with the mean for reading."""
        blob = pickle.dumps(self._strategies[seed_index], protocol=pickle.HIGHEST_PROTOCOL)
        return {
            "mean": self.mean[seed_index],
            "updates": self.updates,
            "cma_strategy": np.frombuffer(blob, dtype=np.uint8).copy(),
        }

    def load_seed_states(self, states: Sequence[dict[str, Any]]) -> None:
        """Unpickle each strategy and give it its seed's generator again."""
        if len(states) != self.seeds:
            raise ValueError(f"{len(states)} states for {self.seeds} seeds")
        import_cma()
        strategies = []
        for state, rng in zip(states, self.rngs, strict=True):
            es = load_strategy(np.asarray(state["cma_strategy"], dtype=np.uint8).tobytes())
            es.opts["randn"].rng = rng
            strategies.append(es)
        self._strategies = strategies
        self.updates = int(states[0]["updates"])


#: The class of each population kind (``proleg.learners.names.POPULATION_KINDS``, in order).
CLASSES: dict[str, type[PopulationLearner]] = {
    "pgpe": SymmetricPGPE,
    "ars": AugmentedRandomSearch,
    "cmaes": CovarianceMatrixAdaptation,
}


#: Where the classes pickled in older checkpoints live now: module before -> module now.
#: Checkpoints written while the learners were in ``proleg.control`` name
#: ``proleg.control.population._GeneratorNormals`` inside their CMA-ES strategy.
MOVED_MODULES = {"proleg.control.population": "proleg.learners.population"}


class _StrategyUnpickler(pickle.Unpickler):
    """``pickle``'s unpickler, reading the classes of ``MOVED_MODULES`` at their new place."""

    def find_class(self, module: str, name: str) -> Any:
        return super().find_class(MOVED_MODULES.get(module, module), name)


def load_strategy(blob: bytes) -> Any:
    """A CMA-ES strategy from a checkpoint's bytes, older checkpoints' included.

    Args:
        blob: the pickled ``cma.CMAEvolutionStrategy`` (``seed_state``'s ``cma_strategy``).

    Returns:
        The strategy, its ``randn`` option without a generator (``load_seed_states``
        attaches the seed's).
    """
    return _StrategyUnpickler(io.BytesIO(blob)).load()


def import_cma() -> Any:
    """The ``cma`` module, or ``MissingOptionalPackage`` saying how to install it."""
    try:
        import cma
    except ImportError:
        raise MissingOptionalPackage(
            "learner.kind = 'cmaes' needs the cma package: pip install \"proleg[cma]\" "
            "(or pip install cma)"
        ) from None
    return cma


def make_population_learner(
    config: LearnerConfig,
    mean: np.ndarray,
    std: float,
    rngs: Sequence[np.random.Generator],
) -> PopulationLearner:
    """The learner of ``config.kind`` (one of ``POPULATION_KINDS``)."""
    if config.kind not in POPULATION_KINDS:
        raise ValueError(f"learner.kind {config.kind!r} is not a population learner")
    return CLASSES[config.kind](config, mean, std, rngs)
