"""The controller stack of the paper's Fig. 1, in numpy only (no simulator is imported).

- ``sinusoidal_generator``: eq. 1;
- ``generators``: the generator interface, eq. 1's sine and the phase-oscillator, Hopf and
  Matsuoka CPGs (``controller.generator``);
- ``sensor_filter``: eqs. 2-3;
- ``behaviour_adapter``: eq. 4;
- ``policy``: eqs. 5-8 (network, Gaussian units);
- ``learner``: eq. 9 (the ``EpisodicLearner`` interface, episodic REINFORCE);
- ``feedback``: open loop, touch reflex and the learned policy as sources of λ;
- ``controller``: all of it, one control step at a time;
- ``policy_file``: trained weights on disk.
"""

from proleg.control.behaviour_adapter import BehaviourAdapter
from proleg.control.controller import Controller, ControllerConfig, ControlStep
from proleg.control.feedback import (
    FeedbackOutput,
    NeuralFeedback,
    OpenLoop,
    SensoryFeedback,
    TouchReflex,
)
from proleg.control.generators import (
    GENERATOR_NAMES,
    Generator,
    HopfChain,
    MatsuokaOscillators,
    PhaseOscillatorChain,
    make_generator,
)
from proleg.control.learner import EpisodicLearner, EpisodicReinforce, LearnerConfig
from proleg.control.policy import GaussianPolicy, PolicyConfig
from proleg.control.sensor_filter import SensorFilter, instantaneous_contact
from proleg.control.sinusoidal_generator import SinusoidalGenerator

__all__ = [
    "GENERATOR_NAMES",
    "BehaviourAdapter",
    "ControlStep",
    "Controller",
    "ControllerConfig",
    "EpisodicLearner",
    "FeedbackOutput",
    "EpisodicReinforce",
    "Generator",
    "HopfChain",
    "GaussianPolicy",
    "LearnerConfig",
    "MatsuokaOscillators",
    "NeuralFeedback",
    "OpenLoop",
    "PhaseOscillatorChain",
    "PolicyConfig",
    "SensorFilter",
    "SensoryFeedback",
    "SinusoidalGenerator",
    "TouchReflex",
    "instantaneous_contact",
    "make_generator",
]
