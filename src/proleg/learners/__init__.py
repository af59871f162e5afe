"""The learners that train the policy's weights, above ``proleg.control`` in the layers.

- ``learner``: eq. 9 (the ``EpisodicLearner`` interface, the paper's episodic REINFORCE,
  ``LearnerConfig`` of every learner);
- ``population``: the population learners (symmetric PGPE, ARS, CMA-ES);
- ``interface``: ``Learner``, the one interface the trainer drives them all through (ask
  for a round's policy, observe its steps, tell its rewards), and ``make_learner``;
- ``names``: the one registry of their names, the kinds of ``learner.kind`` and the
  presets of ``--learner``.

Numpy only, like the controller (``cma`` is imported when CMA-ES is asked for).
"""

from proleg.learners.interface import Learner, make_learner
from proleg.learners.learner import EpisodicLearner, EpisodicReinforce, LearnerConfig
from proleg.learners.population import PopulationLearner, make_population_learner

__all__ = [
    "EpisodicLearner",
    "EpisodicReinforce",
    "Learner",
    "LearnerConfig",
    "PopulationLearner",
    "make_learner",
    "make_population_learner",
]
