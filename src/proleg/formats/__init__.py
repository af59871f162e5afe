"""The files proleg writes, above ``proleg.control`` in the layers (numpy only).

- ``policy_file``: a trained controller on disk (weights and the settings they were
  trained with), read by the export, the robot, the world and the trainer alike;
- ``atomic_write``: every output written whole or not at all (a temporary file, then one
  rename), for every layer above and the scripts.

Neither belongs to a learner: a policy file is what the export and ``proleg drive`` read
without any learner, so it sits below the learners, the export and the robot.
"""
