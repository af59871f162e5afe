"""The live display of a training run (rich)."""

from __future__ import annotations

import sys
import time
from collections import deque

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from proleg.learning.trainer import EpisodeReport


class TrainingProgress:
    """Episode, reward, its moving average, crossing of the last episode, time left.

    Args:
        total: episodes of the run.
        start: episodes already done (when resuming).
        window: episodes of the moving average.
        earlier: the mean rewards of the episodes before ``start`` (from metrics.csv when
            resuming), so that the moving average goes on where it was.
    """

    def __init__(
        self, total: int, start: int = 0, window: int = 20, earlier: list[float] | None = None
    ) -> None:
        self._console = Console(stderr=True)
        # off a terminal (a batch job's log) a plain line every 10 s instead of a live bar
        self._plain = not self._console.is_terminal
        self._started = time.monotonic()
        self._last_line = 0.0
        self._start, self._total = start, total
        self._progress = Progress(
            TextColumn("episode"),
            MofNCompleteColumn(),
            BarColumn(),
            TextColumn("{task.fields[status]}"),
            TimeElapsedColumn(),
            TextColumn("left"),
            TimeRemainingColumn(),
            console=self._console,
            disable=self._plain,
        )
        self._task = self._progress.add_task(
            "train", total=total, completed=start, status="starting"
        )
        self._recent: deque[float] = deque(earlier or [], maxlen=window)

    def __enter__(self) -> TrainingProgress:
        self._progress.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._progress.stop()

    def update(self, report: EpisodeReport) -> None:
        """Show one finished episode (the mean over seeds when there are several)."""
        rewards = [r.reward for r in report.results]
        mean = sum(rewards) / len(rewards)
        self._recent.append(mean)
        crossed = sum(r.crossed for r in report.results)
        cross_text = (
            ("yes" if crossed else "no") if len(rewards) == 1 else f"{crossed}/{len(rewards)}"
        )
        status = (
            f"reward {mean:.3f}  avg{len(self._recent)} "
            f"{sum(self._recent) / len(self._recent):.3f}  crossed {cross_text}"
        )
        self._progress.update(self._task, completed=report.episode, status=status)
        now = time.monotonic()
        if self._plain and (now - self._last_line >= 10 or report.episode == self._total):
            self._last_line = now
            done = report.episode - self._start
            left = (now - self._started) / max(done, 1) * (self._total - report.episode)
            print(
                f"episode {report.episode}/{self._total}  {status}  {left / 60:.1f} min left",
                file=sys.stderr,
                flush=True,
            )
