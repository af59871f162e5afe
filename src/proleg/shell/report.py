"""Tables of episode results for the terminal (rich)."""

from __future__ import annotations

from collections.abc import Mapping

from rich.console import Console
from rich.table import Table

from proleg.world.reward import EpisodeResult


def print_results(scenario: str, results: Mapping[str, EpisodeResult]) -> None:
    """One row per controller: crossed, steps to cross, reward and its terms."""
    table = Table(title=f"scenario {scenario}")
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


def print_evaluation(scenario: str, results: Mapping[str, list[EpisodeResult]]) -> None:
    """Per controller: crossings, median steps to cross, mean reward and terms."""
    if all(len(r) == 1 for r in results.values()):
        print_results(scenario, {name: r[0] for name, r in results.items()})
        return
    import statistics

    table = Table(title=f"scenario {scenario}, {len(next(iter(results.values())))} episodes each")
    for column in (
        "controller",
        "crossed",
        "median steps to cross",
        "mean reward",
        "mean v/v0",
        "mean touch ratio",
    ):
        table.add_column(column, justify="left" if column == "controller" else "right")
    for name, rs in results.items():
        steps = [r.steps_to_cross for r in rs if r.steps_to_cross is not None]
        table.add_row(
            name,
            f"{sum(r.crossed for r in rs)}/{len(rs)}",
            f"{statistics.median(steps):.0f}" if steps else "-",
            f"{statistics.fmean(r.reward for r in rs):.3f}",
            f"{statistics.fmean(r.speed_ratio for r in rs):.3f}",
            f"{statistics.fmean(r.touch_ratio for r in rs):.3f}",
        )
    _print(table)


def _print(table: Table) -> None:
    """Print a table at least 110 columns wide (rich takes 80 off a terminal)."""
    console = Console()
    if console.width < 110:
        console = Console(width=110)
    console.print(table)
