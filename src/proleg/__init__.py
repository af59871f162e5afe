"""proleg: CPG locomotion with sensory feedback for caterpillar-like modular robots.

The package follows Fig. 1 of the paper: ``proleg.control`` is the controller stack
(sinusoidal generator, sensor filter, behaviour adapter, policy; numpy only, no simulator),
``proleg.world`` the MuJoCo simulation of the robot, its terrains and the task,
``proleg.config`` the configuration that composes them, ``proleg.learning`` the episodic
policy-gradient trainer, ``proleg.envs`` the Gymnasium environment, and ``proleg.shell`` the
command line, plots and video. Each layer imports only those before it in this list (a test
walks the imports); this root module only registers the Gymnasium id.
"""

__version__ = "0.1.0"

#: The Gymnasium id of the climbing task (``proleg.envs.caterpillar_climb``).
GYM_ENV_ID = "proleg/CaterpillarClimb-v0"
#: The paper's episode length in control steps: ``EpisodeConfig.steps``'s default, which
#: every shipped scenario but ``flat`` keeps.
DEFAULT_EPISODE_STEPS = 4000


def register_gym_env() -> None:
    """Register ``proleg/CaterpillarClimb-v0`` with gymnasium, if gymnasium is installed.

    Gymnasium 1.x reads no plugin entry points, so ``import proleg`` registers the id (the
    environment itself, and MuJoCo, are imported only by ``gymnasium.make``). Without an
    import, ``gymnasium.make("proleg:proleg/CaterpillarClimb-v0")`` imports proleg first.
    """
    try:
        import gymnasium
    except ImportError:  # pragma: no cover - gymnasium is a dependency
        return
    if GYM_ENV_ID not in gymnasium.registry:
        gymnasium.register(
            id=GYM_ENV_ID,
            entry_point="proleg.envs.caterpillar_climb:CaterpillarClimbEnv",
        )


register_gym_env()
