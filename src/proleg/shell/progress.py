"""The live display of a training run (rich)."""

from __future__ import annotations

from collections import deque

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
    """

    def __init__(self, total: int, start: int = 0, window: int = 20) -> None:
        self._progress = Progress(
            TextColumn("episode"),
            MofNCompleteColumn(),
            BarColumn(),
            TextColumn("{task.fields[status]}"),
            TimeElapsedColumn(),
            TextColumn("left"),
            TimeRemainingColumn(),
        )
        self._task = self._progress.add_task(
            "train", total=total, completed=start, status="starting"
        )
        self._recent: deque[float] = deque(maxlen=window)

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
