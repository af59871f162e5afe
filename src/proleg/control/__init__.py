"""The controller stack of the paper's Fig. 1, in numpy only (no simulator is imported).

- ``sinusoidal_generator``: eq. 1;
- ``generators``: the generator interface, eq. 1's sine and the phase-oscillator, Hopf and
  Matsuoka CPGs (``controller.generator``);
- ``sensor_filter``: eqs. 2-3;
- ``behaviour_adapter``: eq. 4;
- ``policy``: eqs. 5-8 (network, Gaussian units);
- ``feedback``: open loop, touch reflex and the learned policy as sources of λ;
- ``imu``: the inertial sensor's noise and pitch filter;
- ``controller``: all of it, one control step at a time.

The learners that train the policy are ``proleg.learners``, its file ``proleg.formats``,
the serial robot that runs it ``proleg.robot``.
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
from proleg.control.policy import GaussianPolicy, PolicyConfig
from proleg.control.sensor_filter import SensorFilter, instantaneous_contact
from proleg.control.sinusoidal_generator import SinusoidalGenerator

__all__ = [
    "GENERATOR_NAMES",
    "BehaviourAdapter",
    "ControlStep",
    "Controller",
    "ControllerConfig",
    "FeedbackOutput",
    "Generator",
    "HopfChain",
    "GaussianPolicy",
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
