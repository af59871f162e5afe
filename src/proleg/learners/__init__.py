"""The learners that train the policy's weights, above ``proleg.control`` in the layers.

- ``learner``: eq. 9 (the ``EpisodicLearner`` interface, the paper's episodic REINFORCE,
  ``LearnerConfig`` of every learner);
- ``population``: the population learners (symmetric PGPE, ARS, CMA-ES).

Numpy only, like the controller (``cma`` is imported when CMA-ES is asked for).
"""

from proleg.learners.learner import EpisodicLearner, EpisodicReinforce, LearnerConfig
from proleg.learners.population import PopulationLearner, make_population_learner

__all__ = [
    "EpisodicLearner",
    "EpisodicReinforce",
    "LearnerConfig",
    "PopulationLearner",
    "make_population_learner",
]
