"""The live display of a training run (rich).

One line: the episode count, a bar, the reward, the time elapsed and the time left. It fits
the terminal's width: on a narrow one the less important parts go first (the bar, then the
last episode's reward, then the crossing), never the count or the times (``progress_line``).
The time left is the trainer's own mean wall time per episode of this process times the
episodes left (``TimeLeft``), not rich's estimate, whose 30 s speed window an update of
a population learner (8 episodes reported at once) outlasts.
"""

from __future__ import annotations

import sys
from collections import deque
from collections.abc import Sequence

from rich.console import Console, ConsoleOptions, RenderResult
from rich.live import Live
from rich.progress_bar import ProgressBar
from rich.table import Table
from rich.text import Text

from proleg.learning.trainer import EpisodeReport

#: The narrowest bar shown, and the widest (rich's default width).
BAR_MIN, BAR_MAX = 6, 40


class TimeLeft:
    """Seconds left of a run: the mean wall time per episode done in this process x episodes left.

    The wall times are the trainer's own (``EpisodeReport.elapsed_s``). A population
    learner reports the episodes of an update together, after the update, each with the
    wall time at its end: its first report already stands for the whole update.

    Args:
        per_update: episodes reported together at the end of an update (a population
            learner's ``learner.population``; 1 for ``reinforce``).
    """

    def __init__(self, per_update: int = 1) -> None:
        self._per_update = max(per_update, 1)
        self._left_s: float | None = None

    def update(self, report: EpisodeReport) -> None:
        """Take the wall time of one more finished episode."""
        start = report.episode - report.done_here
        done = -(-report.done_here // self._per_update) * self._per_update
        done = min(done, report.total - start)
        if done > 0 and report.elapsed_s > 0:
            self._left_s = report.elapsed_s / done * (report.total - start - done)

    def seconds(self, since_s: float = 0.0) -> float | None:
        """Seconds left ``since_s`` after the last report (None before the first)."""
        if self._left_s is None:
            return None
        return max(self._left_s - since_s, 0.0)


def clock_text(seconds: float | None) -> str:
    """``H:MM:SS`` to the nearest second (hours beyond 24 too), ``-:--:--`` for no estimate."""
    if seconds is None:
        return "-:--:--"
    minutes, secs = divmod(round(seconds), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}:{minutes:02d}:{secs:02d}"


def progress_line(
    width: int,
    episode: int,
    total: int,
    elapsed_s: float,
    left_s: float | None,
    statuses: Sequence[str],
) -> Table:
    """The display's line in ``width`` columns.

    The count (``episode 8/1000``) and the times (``0:00:24, 0:49:36 left``) are always
    whole; the longest of ``statuses`` (longest first) that fits goes between them, and a
    bar takes what is left when that is at least ``BAR_MIN``. Below about 40 columns the
    words "episode" and "left" go too.

    Args:
        width: the terminal's columns.
        episode: episodes finished.
        total: episodes of the run.
        elapsed_s: wall time of this process so far.
        left_s: the estimate of the time left (``TimeLeft``), or None for none yet.
        statuses: the reward texts, longest first.
    """
    count = f"{episode:>{len(str(total))}}/{total}"
    elapsed, left = clock_text(elapsed_s), clock_text(left_s)
    head, tail = f"episode {count}", f"{elapsed}, {left} left"
    if len(head) + 1 + len(tail) > width:
        head, tail = count, f"{elapsed} {left}"
    room = width - len(head) - len(tail) - 1
    status = next((s for s in statuses if s and len(s) + 1 <= room), "")
    room -= len(status) + 1 if status else 0
    bar = min(room - 1, BAR_MAX) if room - 1 >= BAR_MIN else 0
    cells: list[Text | ProgressBar] = [Text(head)]
    if bar:
        cells.append(ProgressBar(total=max(total, 1), completed=episode, width=bar))
    if status:
        cells.append(Text(status))
    cells.append(Text(tail))
    grid = Table.grid(padding=(0, 1))
    for cell in cells:
        grid.add_column(no_wrap=True, width=bar if isinstance(cell, ProgressBar) else cell.cell_len)
    grid.add_row(*cells)
    return grid


class TrainingProgress:
    """Episode, reward, its moving average, crossing of the last episode, time left.

    Args:
        total: episodes of the run.
        start: episodes already done (when resuming).
        window: episodes of the moving average.
        earlier: the mean rewards of the episodes before ``start`` (from metrics.csv when
            resuming), so that the moving average goes on where it was.
        per_update: episodes the trainer reports together at the end of an update (its
            ``members``: a population learner's P, else 1), for the time left.
    """

    def __init__(
        self,
        total: int,
        start: int = 0,
        window: int = 20,
        earlier: list[float] | None = None,
        per_update: int = 1,
    ) -> None:
        self._console = Console(stderr=True)
        self._clock = self._console.get_time
        # off a terminal (a batch job's log) a plain line every 10 s instead of a live bar
        self._plain = not self._console.is_terminal
        self._started = self._clock()
        self._last_line = self._reported = self._started
        self._printed = False
        self._total, self._episode = total, start
        self._left = TimeLeft(per_update)
        self._statuses: list[str] = ["starting"]
        self._recent: deque[float] = deque(earlier or [], maxlen=window)
        self._live = Live(
            console=self._console,
            get_renderable=lambda: _Line(self),
            refresh_per_second=4,
        )

    def __enter__(self) -> TrainingProgress:
        if not self._plain:
            self._live.start()
        return self

    def __exit__(self, *exc: object) -> None:
        if not self._plain:
            self._live.stop()

    def line(self, width: int) -> Table:
        """The display's line now, in ``width`` columns (``progress_line``)."""
        now = self._clock()
        return progress_line(
            width,
            self._episode,
            self._total,
            now - self._started,
            self._left.seconds(now - self._reported),
            self._statuses,
        )

    def update(self, report: EpisodeReport) -> None:
        """Show one finished episode (the mean over seeds when there are several)."""
        rewards = [r.reward for r in report.results]
        mean = sum(rewards) / len(rewards)
        self._recent.append(mean)
        average = f"avg{len(self._recent)} {sum(self._recent) / len(self._recent):.3f}"
        crossed = sum(r.crossed for r in report.results)
        cross_text = (
            ("yes" if crossed else "no") if len(rewards) == 1 else f"{crossed}/{len(rewards)}"
        )
        self._statuses = [  # longest first: what a narrower terminal still shows
            f"reward {mean:.3f}  {average}  crossed {cross_text}",
            f"reward {mean:.3f} {average} crossed {cross_text}",
            f"{average} crossed {cross_text}",
            average,
        ]
        self._left.update(report)
        self._episode = report.episode
        now = self._reported = self._clock()
        if self._plain and (
            not self._printed or now - self._last_line >= 10 or report.episode == self._total
        ):
            self._last_line, self._printed = now, True
            left = self._left.seconds()
            left_text = "?" if left is None else f"{left / 60:.1f}"
            print(
                f"episode {report.episode}/{self._total}  {self._statuses[0]}  "
                f"{left_text} min left",
                file=sys.stderr,
                flush=True,
            )


class _Line:
    """The display's line, laid out for the width it is rendered in."""

    def __init__(self, display: TrainingProgress) -> None:
        self._display = display

    def __rich_console__(self, console: Console, options: ConsoleOptions) -> RenderResult:
        yield self._display.line(options.max_width)
