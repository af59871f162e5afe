"""The ``sweep`` sub-command: a grid of configurations × seeds, resumable (see docs/sweeps.md).

``proleg.shell.cli`` lists it (``register``).
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import sys
from collections.abc import Sequence
from pathlib import Path

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
)
from rich.table import Table

from proleg.learning.run_folder import LOCK_NAME, RunFolder
from proleg.learning.sweep import (
    BACKENDS,
    FINAL_EPISODES,
    CellSummary,
    Outcome,
    Sweep,
    SweepListener,
    SweepResult,
    choose_backend,
    load_sweep,
    run_sweep,
)
from proleg.learning.trainer import EpisodeReport
from proleg.shell import arguments
from proleg.shell.arguments import UsageError


class SweepProgress(SweepListener):
    """A line per finished run above two bars: runs done, and the running batch's episodes.

    Args:
        console: where to draw (standard error by default).
    """

    def __init__(self, console: Console | None = None) -> None:
        self.console = console or Console(stderr=True)
        self._progress = Progress(
            TextColumn("{task.description}"),
            MofNCompleteColumn(),
            BarColumn(),
            TextColumn("{task.fields[status]}"),
            TimeElapsedColumn(),
            console=self.console,
        )
        self._runs: TaskID | None = None
        self._episodes: TaskID | None = None

    def __enter__(self) -> SweepProgress:
        self._progress.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._progress.stop()

    def begin(self, total: int, done: int) -> None:
        """Add the runs bar; say how many runs are finished already."""
        if done:
            self.console.print(f"{done} of {total} runs finished before: skipped")
        self._runs = self._progress.add_task("runs", total=total, completed=done, status="")

    def batch_started(self, cell: str, seeds: Sequence[int], start: int, episodes: int) -> None:
        """Show (or reset) the episodes bar of the batch that starts."""
        label = f"{cell} seeds {_seeds(seeds)}"
        if self._episodes is None:
            self._episodes = self._progress.add_task(
                "episodes", total=episodes, completed=start, status=label
            )
        else:
            self._progress.reset(self._episodes, total=episodes, completed=start, status=label)

    def episode(self, report: EpisodeReport) -> None:
        """Advance the episodes bar."""
        if self._episodes is not None:
            self._progress.update(self._episodes, completed=report.episode)

    def finished(self, outcome: Outcome) -> None:
        """Print the run's line and advance the runs bar."""
        if outcome.status == "failed":
            self.console.print(
                f"[red]failed[/red]   {outcome.cell} seed {outcome.seed}: {outcome.error}",
                highlight=False,
            )
        else:
            self.console.print(
                f"[green]finished[/green] {outcome.cell} seed {outcome.seed} "
                f"({outcome.wall_s:.1f} s)",
                highlight=False,
            )
        if self._runs is not None:
            self._progress.advance(self._runs)

    def warn(self, message: str) -> None:
        """Print a warning line."""
        self.console.print(f"[yellow]warning[/yellow]: {message}", highlight=False)


class _Warnings(SweepListener):
    """The quiet display: warnings only, on standard error."""

    def warn(self, message: str) -> None:
        print(f"proleg sweep: warning: {message}", file=sys.stderr)


def _seeds(seeds: Sequence[int]) -> str:
    seeds = list(seeds)
    if len(seeds) > 2 and seeds == list(range(seeds[0], seeds[-1] + 1)):
        return f"{seeds[0]}-{seeds[-1]}"
    return ",".join(str(s) for s in seeds)


def _number(value: float | None, digits: int = 3) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def summary_table(cells: Sequence[CellSummary]) -> Table:
    """The summary as a rich table, one row per cell."""
    table = Table(
        title="sweep summary",
        caption="over finished seeds. crossed: fraction whose training crossed; first: median "
        "first-crossing episode [IQR]; final: median of the "
        f"last-{FINAL_EPISODES}-episode mean reward; policy: median reward of the final "
        "deterministic policy; p.cross: the fraction of those that cross @ the median "
        "step; wall: median training time",
    )
    table.add_column("cell", overflow="fold")  # long grid names fold; numbers never do
    columns = ("done", "failed", "crossed", "first", "final", "policy", "p.cross", "wall")
    for column in columns:
        table.add_column(column, justify="right", no_wrap=True, min_width=len(column))
    for cell in cells:
        first = cell.median_first_crossing
        q1, q3 = cell.first_crossing_quartiles
        steps = cell.policy_median_steps_to_cross
        rate = cell.policy_crossing_rate
        wall = cell.median_wall_s
        table.add_row(
            cell.name,
            f"{len(cell.finished)}/{len(cell.seeds)}",
            str(len(cell.failed)) if cell.failed else "-",
            _number(cell.crossing_rate, 2),
            "-" if first is None else f"{first:g} [{q1:g}, {q3:g}]",
            _number(cell.final_reward),
            _number(cell.policy_reward),
            "-" if rate is None else f"{rate:.2f}" + (f" @ {steps:g}" if steps else ""),
            "-" if wall is None else (f"{wall / 60:.0f}m" if wall >= 60 else f"{wall:.0f}s"),
        )
    return table


def write_learning_curves(result: SweepResult, warn: SweepListener) -> list[Path]:
    """Fig. 6 of every cell with a finished seed, and the cells side by side.

    ``OUT/<cell>/learning_curve.png`` per cell; ``OUT/comparison.png`` of all cells
    (against episodes and against wall time) when two or more have finished seeds.
    """
    from proleg.shell.plots import plot_cell_comparison, plot_learning_curves

    written = []
    for cell in result.cells:
        dirs = [result.out / s.run_dir for s in cell.finished]
        if not dirs:
            continue
        try:
            written.append(
                plot_learning_curves(dirs, result.out / cell.name / "learning_curve.png")
            )
        except ValueError as error:
            warn.warn(f"{cell.name}: no learning curve ({error})")
    finished = {
        cell.name: [result.out / s.run_dir for s in cell.finished]
        for cell in result.cells
        if cell.finished
    }
    if len(finished) > 1:
        try:
            written.append(plot_cell_comparison(finished, result.out / "comparison.png"))
        except ValueError as error:
            warn.warn(f"no comparison figure ({error})")
    return written


#: What a sweep writes into its folder besides its cells' folders (``proleg.learning.sweep``).
SWEEP_FOLDER_FILES = (
    LOCK_NAME,
    "sweep.toml",
    "cells.json",
    "sweep.json",
    "summary.csv",
    "summary.json",
    "comparison.png",
)


def check_sweep_folder(sweep: Sweep, out: Path) -> None:
    """Refuse, before anything is written, an ``--out`` that cannot be this sweep's folder.

    As ``train --out``: a file, a path through a file or one that cannot be created (under
    /proc), a run folder, or a folder holding other files than a sweep's is refused. A
    sweep's folder (it has sweep.json or cells.json) is taken as it is, to go on with: its
    run folders are checked against the cells later (``prepare``).

    Raises:
        UsageError: naming ``out`` and why.
    """
    if RunFolder(out).is_run():
        raise UsageError(
            f"--out {out}: a run folder; a sweep writes its run folders into a folder of "
            "its own (give a new or empty folder)"
        )
    if not ((out / "sweep.json").is_file() or (out / "cells.json").is_file()):
        arguments.refuse_other_files(out, {*SWEEP_FOLDER_FILES, *(c.name for c in sweep.cells)})
    made = arguments.make_run_folders([out], "sweep folder")
    arguments.remove_folders(made)  # run_sweep makes it: a sweep that cannot start leaves none


def cmd_sweep(args: argparse.Namespace) -> int:
    """Run or continue a sweep; print its summary."""
    arguments.check_threads(args.threads)
    arguments.refuse_empty_path("--out", args.out)
    sweep = load_sweep(args.file)
    backend = choose_backend(sweep, args.backend, args.address).name  # refuses before output
    out = Path(args.out) if args.out else sweep.default_out()
    check_sweep_folder(sweep, out)
    listener: SweepListener = _Warnings() if args.quiet else SweepProgress()
    if not args.quiet:
        print(
            f"sweep '{sweep.name}': {len(sweep.cells)} cell(s) x {len(sweep.seeds)} seed(s) "
            f"on '{sweep.scenario}', backend {backend} -> {out}",
            file=sys.stderr,
        )
    display = listener if isinstance(listener, SweepProgress) else contextlib.nullcontext()
    try:
        with display:
            result = run_sweep(
                sweep,
                out,
                backend=backend,
                address=args.address,
                listener=listener,
                evaluate=not args.no_evaluate,
                nthread=args.threads,
                ray_init={"logging_level": logging.WARNING} if args.quiet else None,
            )
    except KeyboardInterrupt as interrupt:
        from proleg.shell.interrupts import how_stopped

        how, status = how_stopped(interrupt)
        print(
            f"proleg sweep: {how}; continue with: proleg sweep {args.file} --out {out}",
            file=sys.stderr,
        )
        return status
    write_learning_curves(result, listener)
    Console().print(summary_table(result.cells))
    if not args.quiet:
        print(f"summary: {out / 'summary.csv'}, {out / 'summary.json'}", file=sys.stderr)
    failed = [s for cell in result.cells for s in cell.seeds if s.status != "finished"]
    if failed:
        print(
            f"proleg sweep: {len(failed)} run(s) not finished (see {out / 'sweep.json'}); "
            f"rerun the same command to retry them",
            file=sys.stderr,
        )
        return arguments.EXIT_FAILURE
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``sweep``."""
    parser = sub.add_parser(
        "sweep",
        help="train a grid of configurations x seeds (resumable; local or Ray)",
        description="Train every cell of a sweep file's grid for its seeds, one proleg run "
        "folder per (cell, seed), and summarise. Rerunning skips finished runs and resumes "
        "the others. See docs/sweeps.md.",
    )
    parser.add_argument("file", metavar="FILE", help="the sweep file (TOML)")
    parser.add_argument(
        "--backend",
        choices=BACKENDS,
        help="local: each cell's seeds in one lockstep batch; ray: one Ray task per "
        "(cell, seed) (default: the sweep file's, else local)",
    )
    parser.add_argument(
        "--address",
        metavar="ADDR",
        help="join a running Ray cluster (auto: the one started with ray start on this "
        "machine); default: start a local Ray instance",
    )
    parser.add_argument(
        "--out", metavar="DIR", help="output folder (default: runs/sweeps/<sweep.name>)"
    )
    parser.add_argument("--threads", type=int, help=f"local backend: {arguments.THREADS_HELP}")
    parser.add_argument(
        "--no-evaluate",
        action="store_true",
        help="skip the episode of each final deterministic policy in the summary",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress display")
    parser.set_defaults(func=cmd_sweep)
