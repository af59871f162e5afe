"""What a display of training (``proleg train --watch``) is told: the worlds of each round.

The trainer knows nothing of viewers: at the start of every round it hands its ``watch``
callback (set by the shell) a ``RoundView``, the live poses of the round's worlds, and goes
on. The display reads those poses from its own thread at its own pace; it writes nothing
the training reads, so watching changes no bit of the results (``tests/test_train_watch.py``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from proleg.learning.trainer import Trainer


@dataclass(frozen=True)
class RoundView:
    """The worlds of the round that is starting, seed-major (B seeds x ``members`` each).

    Attributes:
        first_episode: the run's number (1-based) of the round's first episode.
        total: episodes of the run.
        members: episodes per seed in the round (a population learner's P, else 1).
        seeds: the seeds, in the order of the worlds.
        learner: ``learner.kind``.
        poses: ``(rows, qpos)`` pairs: the generalised positions of worlds ``rows`` (a slice
            of the round's worlds), a live view (len(rows), nq) that the stepping threads
            write while the round runs. Read it, never write it.
    """

    first_episode: int
    total: int
    members: int
    seeds: tuple[int, ...]
    learner: str
    poses: tuple[tuple[slice, np.ndarray], ...]

    @property
    def n_worlds(self) -> int:
        """The round's worlds, B x ``members``."""
        return len(self.seeds) * self.members

    def copy_poses(self, out: np.ndarray) -> None:
        """The first ``len(out)`` worlds' poses now, into ``out`` (n, nq)."""
        for rows, qpos in self.poses:
            low, high = rows.start, min(rows.stop, len(out))
            if low < high:
                out[low:high] = qpos[: high - low]


#: The trainer's ``watch`` callback: told each round's worlds as the round starts.
WatchCallback = Callable[[RoundView], None]


def round_view(trainer: Trainer) -> RoundView:
    """The round about to run on ``trainer``'s worlds (its lanes, for a population learner)."""
    runner = trainer.runner
    if trainer.learner.observes_steps:  # the one batched stochastic controller
        lanes = [(slice(0, runner.batch_size), runner)]
    else:  # the lanes that ``run_lanes`` steps (built once, kept by the runner)
        lanes = runner.lanes
    return RoundView(
        first_episode=trainer.episode + 1,
        total=trainer.config.training.episodes,
        members=trainer.members,
        seeds=tuple(trainer.worlds),
        learner=trainer.config.learner.kind,
        poses=tuple((rows, lane.simulation.batch.bind("qpos")) for rows, lane in lanes),
    )
