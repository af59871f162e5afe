"""proleg: CPG locomotion with sensory feedback for caterpillar-like modular robots.

The package follows Fig. 1 of the paper, in layers; each imports only those before it in
this list (``tests/test_layers.py`` walks the imports and checks this list against the
README's Layout):

- ``proleg.control``: the controller stack (sinusoidal generator and CPGs, sensor filter,
  IMU, behaviour adapter, policy, feedback, controller; numpy only, no simulator);
- ``proleg.learners``: the learners of the policy's weights (eq. 9, PGPE, ARS, CMA-ES);
- ``proleg.formats``: the policy file and the atomic writes of every output;
- ``proleg.export``: the controller as C99, MicroPython and JSON;
- ``proleg.robot``: a robot on a serial line and the real-time drive loop;
- ``proleg.world``: the MuJoCo simulation of the robot, its terrains and the task;
- ``proleg.config``: the configuration that composes them;
- ``proleg.learning``: the trainer, checkpoints, run folders and sweeps;
- ``proleg.envs``: the Gymnasium environment (``import proleg.envs`` registers its id);
- ``proleg.shell``: the command line, plots and video.

This root module holds the version only: importing any layer loads no layer above it,
no simulator and no gymnasium.
"""

__version__ = "0.1.0"
