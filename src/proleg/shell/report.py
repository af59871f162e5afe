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
            "yes" if r.crossed else "no",
            "-" if r.steps_to_cross is None else str(r.steps_to_cross),
            f"{r.reward:.3f}",
            f"{r.speed_ratio:.3f}",
            f"{r.touch_ratio:.3f}",
            f"{r.distance_m:.3f}",
            f"{1000 * r.speed_m_per_s:.2f}",
        )
    console = Console()
    if console.width < 110:
        console = Console(width=110)
    console.print(table)
