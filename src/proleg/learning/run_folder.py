"""The run folder of a training run, and what it records.

runs/<scenario>__<seed>__<time>/
    config.toml       the resolved configuration
    run.json          seed, package versions, v0, status, episodes done
    metrics.csv       one row per episode
    policy.json       the final deterministic policy (a policy file)
    checkpoints/      episode_000025.npz, ... (see ``checkpoint``)
"""

from __future__ import annotations

import csv
import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

METRIC_FIELDS = (
    "episode",
    "reward",
    "speed_ratio",
    "touch_ratio",
    "distance_m",
    "crossed",
    "steps_to_cross",
    "wall_s",
    "steps_to_fall",
    "exploration_std",
)


def versions() -> dict[str, str]:
    """Versions of Python, numpy, MuJoCo and proleg, and the machine."""
    import mujoco
    import numpy

    from proleg import __version__

    return {
        "python": sys.version.split()[0],
        "numpy": numpy.__version__,
        "mujoco": mujoco.__version__,
        "proleg": __version__,
        "platform": platform.platform(),
    }


def default_run_dir(root: Path, scenario: str, seed: int) -> Path:
    """``root/<scenario>__<seed>__<time>``, unique."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    path = Path(root) / f"{scenario}__{seed}__{stamp}"
    n = 1
    while path.exists():
        n += 1
        path = Path(root) / f"{scenario}__{seed}__{stamp}-{n}"
    return path


def write_json(path: Path, document: dict[str, Any]) -> None:
    """Write JSON atomically."""
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_text(json.dumps(document, indent=1) + "\n")
    os.replace(temporary, path)


def read_json(path: Path) -> dict[str, Any]:
    """Read a JSON document, naming the file if it is missing or broken."""
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ValueError(f"{path}: missing (is this a proleg run folder?)") from None
    except json.JSONDecodeError as error:
        raise ValueError(f"{path}: broken JSON ({error})") from None


class MetricsLog:
    """``metrics.csv``, appended one row per episode and flushed at once."""

    def __init__(self, path: Path, keep_episodes: int | None = None) -> None:
        self.path = Path(path)
        rows = read_metrics(self.path) if self.path.exists() else []
        if keep_episodes is not None:
            rows = [row for row in rows if int(row["episode"]) <= keep_episodes]
        with open(self.path, "w", newline="") as handle:
            writer = csv.DictWriter(handle, METRIC_FIELDS, lineterminator="\n")
            writer.writeheader()
            writer.writerows(rows)
        self._handle = open(self.path, "a", newline="")  # noqa: SIM115
        self._writer = csv.DictWriter(self._handle, METRIC_FIELDS, lineterminator="\n")

    def append(self, row: dict[str, Any]) -> None:
        """Write one episode's row."""
        self._writer.writerow(row)
        self._handle.flush()

    def close(self) -> None:
        """Close the file."""
        self._handle.close()


def read_metrics(path: Path) -> list[dict[str, str]]:
    """The rows of a ``metrics.csv`` (complete lines only)."""
    with open(path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    return [row for row in rows if row.get("wall_s") not in (None, "")]
