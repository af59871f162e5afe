"""proleg: CPG locomotion with sensory feedback for caterpillar-like modular robots.

The package follows Fig. 1 of the paper: ``proleg.control`` is the controller stack
(sinusoidal generator, sensor filter, behaviour adapter, policy; numpy only, no simulator),
``proleg.world`` the MuJoCo simulation of the robot and its terrains, ``proleg.learning``
the episodic policy-gradient trainer, and ``proleg.shell`` the command line, plots and video.
"""

__version__ = "0.1.0"

#: The Gymnasium id of the climbing task (``proleg.world.gym_env``).
GYM_ENV_ID = "proleg/CaterpillarClimb-v0"
#: Its time limit: ``episode.steps`` of the default scenario (a test checks they agree).
GYM_MAX_EPISODE_STEPS = 4000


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
            entry_point="proleg.world.gym_env:CaterpillarClimbEnv",
            max_episode_steps=GYM_MAX_EPISODE_STEPS,
        )


register_gym_env()
