"""The run folder of a training run, and what it records.

runs/<scenario>__<seed>__<time>/
    config.toml       the resolved configuration
    run.json          seed, package versions, v0, status, episodes done
    metrics.csv       one row per episode
    policy.json       the final deterministic policy (a policy file)
    checkpoints/      episode_000025.npz, ... (see ``checkpoint``)
    .lock             who trains in the folder now (see ``RunLock``)
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import platform
import socket
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

from proleg.formats.atomic_write import atomic_output, write_text_atomically

if TYPE_CHECKING:
    from proleg.config import Config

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


#: The packages whose versions decide the bits of a result (the golden runs check them).
DECIDING_PACKAGES = ("numpy", "mujoco")


def version_drift(run_dir: Path) -> str | None:
    """One line if ``run_dir`` was recorded under other numpy or MuJoCo versions, else None.

    Another numpy or MuJoCo may round differently, so a continuation or evaluation of such a
    run is not bit-identical to what the run recorded (``requirements/lock.txt`` pins the
    versions that reproduce this project's documented results). A run folder without
    ``run.json``, or one whose versions cannot be read, gives None: nothing to compare.
    """
    try:
        recorded = json.loads(RunFolder(run_dir).run_json.read_text())["versions"]
        recorded = {name: str(recorded[name]) for name in DECIDING_PACKAGES}
    except (OSError, ValueError, KeyError, TypeError):
        return None
    now = {name: versions()[name] for name in DECIDING_PACKAGES}
    if recorded == now:
        return None
    then = ", ".join(f"{name} {recorded[name]}" for name in DECIDING_PACKAGES)
    this = ", ".join(f"{name} {now[name]}" for name in DECIDING_PACKAGES)
    return (
        f"note: {run_dir} was recorded under {then}; this is {this}, so what follows is "
        "not bit-identical to the recorded run"
    )


def default_run_dir(root: Path, scenario: str, seed: int) -> Path:
    """``root/<scenario>__<seed>__<time>``, unique."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    path = Path(root) / f"{scenario}__{seed}__{stamp}"
    n = 1
    while path.exists():
        n += 1
        path = Path(root) / f"{scenario}__{seed}__{stamp}-{n}"
    return path


LOCK_NAME = ".lock"


class RunFolder:
    """The layout of one run folder: where each of its files lies, and their reads and writes.

    Every module and script names a run folder's files through this type, never by a
    literal: ``RunFolder(path).metrics`` is ``path/metrics.csv``.

    Args:
        path: the run folder (need not exist).
    """

    CONFIG = "config.toml"
    RUN_JSON = "run.json"
    METRICS = "metrics.csv"
    POLICY = "policy.json"
    CHECKPOINTS = "checkpoints"
    FIGURES = "figures"
    LOCK = LOCK_NAME

    #: Every name a run folder (or a start that failed) may hold.
    NAMES = (LOCK, CONFIG, RUN_JSON, METRICS, POLICY, CHECKPOINTS, FIGURES)

    #: The files a run writes (``checkpoints/`` and ``.lock`` aside), in the order it writes.
    FILES = (RUN_JSON, CONFIG, METRICS, POLICY)

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)

    def __repr__(self) -> str:
        return f"RunFolder({str(self.path)!r})"

    @property
    def config(self) -> Path:
        """``config.toml``: the resolved configuration."""
        return self.path / self.CONFIG

    @property
    def run_json(self) -> Path:
        """``run.json``: seed, package versions, v0, status, episodes done."""
        return self.path / self.RUN_JSON

    @property
    def metrics(self) -> Path:
        """``metrics.csv``: one row per episode."""
        return self.path / self.METRICS

    @property
    def policy(self) -> Path:
        """``policy.json``: the final deterministic policy (a policy file)."""
        return self.path / self.POLICY

    @property
    def checkpoints(self) -> Path:
        """``checkpoints/``: the checkpoints of the run."""
        return self.path / self.CHECKPOINTS

    @property
    def figures(self) -> Path:
        """``figures/``: the default folder of a run's figures."""
        return self.path / self.FIGURES

    @property
    def lock(self) -> Path:
        """``.lock``: who trains in the folder now (see ``RunLock``)."""
        return self.path / self.LOCK

    def is_run(self) -> bool:
        """Whether the folder holds ``run.json`` (a run was started in it)."""
        return self.run_json.exists()

    def has_policy(self) -> bool:
        """Whether the folder holds a final ``policy.json``."""
        return self.policy.is_file()

    def has_config(self) -> bool:
        """Whether the folder holds a ``config.toml``."""
        return self.config.is_file()

    def read_config(self, overrides: Sequence[str] = ()) -> Config:
        """The run's configuration (``config.toml``) with ``overrides`` applied."""
        from proleg.config import read_config

        return read_config(self.config, overrides)

    def read_metrics(self) -> list[dict[str, str]]:
        """The complete rows of ``metrics.csv``."""
        return read_metrics(self.metrics)

    def read_run_json(self) -> dict[str, Any]:
        """``run.json``, naming the file if it is missing or broken."""
        return read_json(self.run_json)

    def write_run_json(self, document: dict[str, Any]) -> None:
        """Write ``run.json`` atomically."""
        write_json(self.run_json, document)

    def write_config(self, text: str) -> None:
        """Write ``config.toml`` atomically."""
        write_text_atomically(self.config, text)


def _same_file(handle: TextIO, path: Path) -> bool:
    """Whether the open ``handle`` is still the file at ``path`` (not removed or replaced)."""
    try:
        return os.path.samestat(os.fstat(handle.fileno()), os.stat(path))
    except OSError:
        return False


class RunFolderLocked(ValueError):
    """Another live process trains in the run folder; the message says which."""


class RunLock:
    """An exclusive lock on a run folder (or a sweep's folder) while a process writes to it.

    The lock is ``fcntl.flock`` on ``FOLDER/.lock``, which also holds the owner's pid, host
    and command line, so a second process can say who holds it. The operating system drops
    the lock when its process ends, however it ends (kill -9 included): a lock file left by
    a dead process is taken over at once, it never blocks. An owner whose start stopped
    before it wrote anything removes the file (``release(remove_if_alone=True)``); a file
    removed between this process's open and its lock is opened again, so two processes never
    hold locks on two files of one folder. Where ``fcntl`` does not exist (Windows) the
    folder is not locked.

    Args:
        folder: the folder to lock (created if missing).

    Raises:
        RunFolderLocked: a live process holds the lock.
        OSError: the folder cannot be created or written.
    """

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)
        self.path = self.folder / LOCK_NAME
        self._handle: TextIO | None = None
        try:
            import fcntl
        except ImportError:  # pragma: no cover  (not on POSIX)
            return
        self.folder.mkdir(parents=True, exist_ok=True)
        while True:  # a lock file its owner removed while we opened it is opened again
            handle = open(self.path, "a+")  # noqa: SIM115  (kept open while locked)
            try:
                fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                handle.seek(0)
                owner = handle.read().strip()
                handle.close()
                raise RunFolderLocked(
                    f"{self.folder}: in use by {_describe_owner(owner)}"
                ) from None
            except BaseException:
                handle.close()
                raise
            if _same_file(handle, self.path):
                break
            handle.close()
        handle.seek(0)
        handle.truncate()
        owner = {
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "since": time.strftime("%Y-%m-%dT%H:%M:%S"),
            "command": " ".join([Path(sys.argv[0]).name, *sys.argv[1:]]) if sys.argv else "",
        }
        handle.write(json.dumps(owner) + "\n")
        handle.flush()
        self._handle = handle

    @property
    def held(self) -> bool:
        """Whether this object holds the lock now."""
        return self._handle is not None

    def release(self, remove_if_alone: bool = False) -> None:
        """Drop the lock; the file stays, emptied (a killed owner's record is never read).

        Args:
            remove_if_alone: delete the lock file instead, while the lock is still held, when
                the folder holds nothing else (a start stopped before it wrote anything
                leaves no folder holding only ``.lock``).
        """
        if self._handle is not None:
            with contextlib.suppress(OSError):
                if remove_if_alone and {p.name for p in self.folder.iterdir()} <= {LOCK_NAME}:
                    self.path.unlink()
                else:
                    self._handle.truncate(0)
            self._handle.close()
            self._handle = None

    def __enter__(self) -> RunLock:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def _describe_owner(text: str) -> str:
    try:
        owner = json.loads(text)
        who = f"process {owner['pid']} on {owner['host']} since {owner['since']}"
        command = owner.get("command")
    except (ValueError, KeyError, TypeError):
        return "another process (its lock file names none)"
    return f"{who} ({command}); wait for it to end or stop it" if command else who


def write_json(path: Path, document: dict[str, Any]) -> None:
    """Write JSON atomically."""
    write_text_atomically(path, json.dumps(document, indent=1) + "\n")


def read_json(path: Path) -> dict[str, Any]:
    """Read a JSON document, naming the file if it is missing or broken."""
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ValueError(f"{path}: missing (is this a proleg run folder?)") from None
    except json.JSONDecodeError as error:
        raise ValueError(f"{path}: broken JSON ({error})") from None


class MetricsLog:
    """``metrics.csv``, appended one row per episode and flushed at once.

    Args:
        path: the file (created, or rewritten with the rows kept).
        keep_episodes: keep the rows of episodes 1..keep_episodes only, exactly one row per
            episode, in episode order: of an episode logged more than once (after a crash,
            a rerun logs it again) the last row is kept, the one of the training that went
            on. None keeps every row as it is.
    """

    def __init__(self, path: Path, keep_episodes: int | None = None) -> None:
        self.path = Path(path)
        rows = read_metrics(self.path) if self.path.exists() else []
        if keep_episodes is not None:
            rows = one_row_per_episode(rows, keep_episodes)
        with atomic_output(self.path) as temporary, open(temporary, "w", newline="") as handle:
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


def one_row_per_episode(rows: list[dict[str, str]], last_episode: int) -> list[dict[str, str]]:
    """The rows of episodes 1..``last_episode``, one per episode (its last), by episode."""
    kept: dict[int, dict[str, str]] = {}
    for row in rows:
        episode = int(row["episode"])
        if episode <= last_episode:
            kept[episode] = row  # a later row of the episode replaces an earlier one
    return [kept[episode] for episode in sorted(kept)]


def read_metrics(path: Path) -> list[dict[str, str]]:
    """The rows of a ``metrics.csv`` (complete lines only)."""
    with open(path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    return [row for row in rows if row.get("wall_s") not in (None, "")]
