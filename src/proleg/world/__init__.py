"""The simulated world of the paper's Section IV, on MuJoCo.

- ``robot``: the caterpillar (Table I) built with ``mujoco.MjSpec``;
- ``terrain``: flat, sine, slope, steps and random grounds as chains of tilted boxes;
- ``physics``: timestep, control step, solver;
- ``model``: the compiled model and named access to its elements (``RobotIndex``);
- ``simulation``: B worlds stepped in lockstep on ``mujoco.batch.Batch``;
- ``episode``: episodes of controller + simulation, recording, v0 of eq. 10;
- ``reward``: eq. 10 and the episode's result;
- ``task``: what an episode means (eq. 10's terms, success line, leaving the track, the
  observation; the episode and reward sections) and the one step kernel.

The Gymnasium environment, which loads scenarios, is one layer up: ``proleg.envs``.
"""
