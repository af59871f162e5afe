"""proleg: CPG locomotion with sensory feedback for caterpillar-like modular robots.

The package follows Fig. 1 of the paper: ``proleg.control`` is the controller stack
(sinusoidal generator, sensor filter, behaviour adapter, policy; numpy only, no simulator),
``proleg.world`` the MuJoCo simulation of the robot, its terrains and the task,
``proleg.config`` the configuration that composes them, ``proleg.learning`` the episodic
policy-gradient trainer, ``proleg.envs`` the Gymnasium environment, and ``proleg.shell`` the
command line, plots and video. Each layer imports only those before it in this list (a test
walks the imports); this root module only registers the Gymnasium id (and ends the
``proleg`` command with one line when a Ctrl-C comes while that loads gymnasium and numpy).
"""

import os
import sys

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


def _is_the_command() -> bool:
    """Whether this process is the ``proleg`` command: its console script or ``-m proleg``."""
    if sys.argv and os.path.basename(sys.argv[0]) in {"proleg", "proleg.exe", "proleg-script.py"}:
        return True
    if sys.argv[:1] != ["-m"]:  # while -m imports the package, sys.argv[0] is "-m"
        return False
    argv = getattr(sys, "orig_argv", [])
    pairs = zip(argv, [*argv[1:], ""], strict=True)
    return "-mproleg" in argv or ("-m", "proleg") in pairs


try:
    register_gym_env()
except KeyboardInterrupt:  # the first second of every command: one line, not a traceback
    if not _is_the_command():
        raise
    print("proleg: interrupted", file=sys.stderr)
    raise SystemExit(130) from None
