"""Tables of episode results for the terminal (rich)."""

from __future__ import annotations

from collections.abc import Mapping

from rich.console import Console
from rich.table import Table

from proleg.world.reward import EpisodeResult


def print_results(
    scenario: str, results: Mapping[str, EpisodeResult], caption: str | None = None
) -> None:
    """One row per controller: crossed, steps to cross, reward and its terms.

    ``caption`` goes under the table (``proleg run``: the generator and feedback targets).
    """
    table = Table(title=f"scenario {scenario}", caption=caption)
    for column in (
        "controller",
        "crossed",
        "steps to cross",
        "reward",
        "v/v0",
        "touch ratio",
        "distance m",
        "speed mm/s",
    ):
        table.add_column(column, justify="left" if column == "controller" else "right")
    for name, r in results.items():
        table.add_row(
            name,
            "yes" if r.crossed else ("fell off" if r.fell else "no"),
            "-" if r.steps_to_cross is None else str(r.steps_to_cross),
            f"{r.reward:.3f}",
            f"{r.speed_ratio:.3f}",
            f"{r.touch_ratio:.3f}",
            f"{r.distance_m:.3f}",
            f"{1000 * r.speed_m_per_s:.2f}",
        )
    _print(table)


def print_evaluation(scenario: str, results: Mapping[str, list[EpisodeResult | None]]) -> None:
    """Per controller: the nominal episode, the crossing rate, steps to cross, rewards.

    An episode that is None diverged (a perturbed world); it counts in the episodes, not in
    the crossings or the means.
    """
    if all(len(r) == 1 and r[0] is not None for r in results.values()):
        print_results(scenario, {name: r[0] for name, r in results.items()})
        return
    import statistics

    n = len(next(iter(results.values())))
    table = Table(title=f"scenario {scenario}, {n} episodes each (the first: nominal)")
    for column in (
        "controller",
        "nominal",
        "crossing rate",
        "steps to cross: median (min-max)",
        "mean reward",
        "mean v/v0",
        "mean touch ratio",
        "diverged",
    ):
        table.add_column(column, justify="left" if column == "controller" else "right")
    for name, episodes in results.items():
        rs = [r for r in episodes if r is not None]
        steps = [r.steps_to_cross for r in rs if r.steps_to_cross is not None]
        nominal = episodes[0]
        table.add_row(
            name,
            "diverged"
            if nominal is None
            else (f"crossed at {nominal.steps_to_cross}" if nominal.crossed else "no"),
            f"{len(steps)}/{len(episodes)} ({len(steps) / len(episodes):.0%})",
            f"{statistics.median(steps):.0f} ({min(steps)}-{max(steps)})" if steps else "-",
            f"{statistics.fmean(r.reward for r in rs):.3f}" if rs else "-",
            f"{statistics.fmean(r.speed_ratio for r in rs):.3f}" if rs else "-",
            f"{statistics.fmean(r.touch_ratio for r in rs):.3f}" if rs else "-",
            str(len(episodes) - len(rs)),
        )
    _print(table)


def _print(table: Table) -> None:
    """Print a table at least 110 columns wide (rich takes 80 off a terminal)."""
    console = Console()
    if console.width < 110:
        console = Console(width=110)
    console.print(table)
