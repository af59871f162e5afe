"""proleg: CPG locomotion with sensory feedback for caterpillar-like modular robots.

The package follows Fig. 1 of the paper: ``proleg.control`` is the controller stack
(sinusoidal generator, sensor filter, behaviour adapter, policy; numpy only, no simulator),
``proleg.world`` the MuJoCo simulation of the robot and its terrains, ``proleg.learning``
the episodic policy-gradient trainer, and ``proleg.shell`` the command line, plots and video.
"""

__version__ = "0.1.0"
