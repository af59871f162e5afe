"""Gymnasium environments of proleg, above ``proleg.config`` in the layers (they load scenarios).

- ``caterpillar_climb``: ``proleg/CaterpillarClimb-v0``, the sensory-feedback loop as an MDP
  whose agent gives λ;
- ``flat_speed_cache``: v0 of eq. 10 cached on disk for new processes.
"""

from proleg.envs.caterpillar_climb import (
    ENV_ID,
    CaterpillarClimbEnv,
    env_config,
    make_env,
    register_envs,
)

__all__ = ["ENV_ID", "CaterpillarClimbEnv", "env_config", "make_env", "register_envs"]
