"""The simulated world of the paper's Section IV, on MuJoCo.

- ``robot``: the caterpillar (Table I) built with ``mujoco.MjSpec``;
- ``terrain``: flat, sine, slope, steps and random grounds as chains of tilted boxes;
- ``physics``: timestep, control step, solver;
- ``model``: the compiled model and named access to its elements (``RobotIndex``);
- ``simulation``: B worlds stepped in lockstep on ``mujoco.batch.Batch``;
- ``episode``: episodes of controller + simulation, recording, v0 of eq. 10;
- ``reward``: eq. 10 and the episode's result;
- ``gym_env``: the Gymnasium environment ``proleg/CaterpillarClimb-v0``.
"""
