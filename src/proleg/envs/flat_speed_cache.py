"""v0 of eq. 10 cached on disk, so that new processes (vector-env workers) do not measure it.

``proleg.world.episode.flat_speed`` measures v0 with an open-loop run on flat ground
(``reward.flat_steps`` control steps, ~0.3 s) and caches it for the process. Each worker of
a Gymnasium vector env is a new process; here the value is also kept in a small JSON file
per configuration, keyed by a SHA-256 of everything it depends on (robot, physics, Table II,
the number of steps, and the versions of MuJoCo, numpy and proleg), under
``$PROLEG_CACHE_DIR`` or ``$XDG_CACHE_HOME/proleg`` (default ``~/.cache/proleg``). The value
read back is the float written, bit for bit (JSON keeps a float's shortest repr). A cache
that cannot be read or written is ignored: v0 is then measured as without it.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from pathlib import Path

import mujoco
import numpy as np

from proleg import __version__
from proleg.control import ControllerConfig
from proleg.formats.atomic_write import write_text_atomically
from proleg.world.episode import flat_speed
from proleg.world.physics import PhysicsConfig
from proleg.world.robot import RobotConfig


def cache_dir() -> Path:
    """Where the cache files go (``$PROLEG_CACHE_DIR``, else ``$XDG_CACHE_HOME/proleg``)."""
    if os.environ.get("PROLEG_CACHE_DIR"):
        return Path(os.environ["PROLEG_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "proleg"


def cache_key(
    robot: RobotConfig, physics: PhysicsConfig, controller: ControllerConfig, steps: int
) -> str:
    """A SHA-256 of what v0 depends on."""
    document = {
        "robot": dataclasses.asdict(robot),
        "physics": dataclasses.asdict(physics),
        "controller": dataclasses.asdict(controller),
        "steps": steps,
        "versions": [mujoco.__version__, np.__version__, __version__],
    }
    return hashlib.sha256(json.dumps(document, sort_keys=True).encode()).hexdigest()


def cached_flat_speed(
    robot: RobotConfig, physics: PhysicsConfig, controller: ControllerConfig, steps: int
) -> float:
    """``flat_speed`` of the configuration, from the disk cache when it holds it."""
    path = cache_dir() / "flat_speed" / f"{cache_key(robot, physics, controller, steps)}.json"
    try:
        return float(json.loads(path.read_text())["flat_speed_m_per_s"])
    except (OSError, ValueError, KeyError, TypeError):
        pass
    speed = flat_speed(robot, physics, controller, steps)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_text_atomically(path, json.dumps({"flat_speed_m_per_s": speed}) + "\n")
    except OSError:
        pass
    return speed
