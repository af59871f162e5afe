"""Training one (cell, seed) or one lockstep batch of a cell's seeds to the end."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from proleg.config import Config
from proleg.learning.sweep.run_state import clear_folder, folder_state
from proleg.learning.trainer import EpisodeReport, Trainer


@dataclass(frozen=True)
class Outcome:
    """What happened to one (cell, seed) in this invocation.

    Attributes:
        cell: the cell's name.
        seed: the seed.
        status: "finished" (trained now), "skipped" (finished before), "failed".
        error: the error of a failed run, one line.
        wall_s: seconds spent on it (for a lockstep batch: the batch's).
    """

    cell: str
    seed: int
    status: str
    error: str | None = None
    wall_s: float = 0.0


def describe(error: BaseException) -> str:
    """An exception as one line: its type and its message's first line."""
    lines = str(error).strip().splitlines()
    return f"{type(error).__name__}: {lines[0] if lines else ''}".rstrip(": ")


def train_batch(
    config: Config,
    seeds: Sequence[int],
    run_dirs: Sequence[Path],
    state: str,
    nthread: int | None = None,
    progress: Callable[[EpisodeReport], None] | None = None,
    warn: Callable[[str], None] = lambda message: None,
) -> None:
    """Start ("new") or continue ("resume") the runs of one lockstep batch to the end."""
    if state == "new":
        for directory in run_dirs:
            clear_folder(directory)
        trainer = Trainer.create(config, list(seeds), list(run_dirs), nthread)
    else:
        trainer = Trainer.resume(list(run_dirs), nthread, warn=warn)
    trainer.train(progress)


def train_unit(config: Config, seed: int, run_dir: str | Path, nthread: int | None = 1) -> Outcome:
    """Bring one (cell, seed) run folder to the end; never raises (a Ray task's body).

    Args:
        config: the cell's configuration.
        seed: the seed.
        run_dir: its run folder (on a filesystem shared with the driver).
        nthread: simulation threads.

    Returns:
        The outcome; ``cell`` is the run folder's parent's name.
    """
    run_dir = Path(run_dir)
    cell = run_dir.parent.name
    tick = time.perf_counter()
    try:
        state = folder_state(run_dir, config.training.episodes)
        if state == "finished":
            return Outcome(cell, seed, "skipped")
        train_batch(config, [seed], [run_dir], state, nthread)
    except Exception as error:  # noqa: BLE001  (recorded; the sweep goes on)
        return Outcome(cell, seed, "failed", describe(error), time.perf_counter() - tick)
    return Outcome(cell, seed, "finished", None, time.perf_counter() - tick)
