"""Where each cell's policies end up over the perturbed worlds: distance per world, by cell.

Run:  python scripts/plot_perturbed_cells.py LABEL=WORLDS.csv [LABEL=WORLDS.csv ...] \
          -o cells.png [--mark-m 1.0 --mark-m 2.5] [--past-m 1.5] [--title TITLE]

Each ``WORLDS.csv`` is a per-world CSV of ``scripts/perturbed_study.py`` (its ``controller``
column names the seed's run folder, ``distance_m`` and ``crossed`` the world's outcome).
One row of points per cell (top to bottom in the order given): every world's distance,
the worlds the policy crossed filled, the others hollow, the seeds one above the other in
the row; the label gives the crossed worlds' count. ``--mark-m`` draws vertical lines at
distances worth seeing (a crest of the terrain). Prints one line per cell: the crossed
worlds, the median distance and, with ``--past-m``, the worlds that got farther than it.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from proleg.formats.atomic_write import atomic_output
from proleg.shell.interrupts import run_script


def read_worlds(path: Path) -> dict[str, list[tuple[float, bool]]]:
    """(distance, crossed) of each world, by seed (the run folder's name), in file order.

    Raises:
        ValueError: the file lacks a column the plot needs, or has no rows.
    """
    with open(path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    if not rows or not {"controller", "distance_m", "crossed"} <= set(rows[0]):
        raise ValueError(f"{path}: not a perturbed_study.py CSV (controller, distance_m, crossed)")
    seeds: dict[str, list[tuple[float, bool]]] = {}
    for row in rows:
        seed = Path(row["controller"]).name
        seeds.setdefault(seed, []).append((float(row["distance_m"]), row["crossed"] == "True"))
    return seeds


def plot_cells(
    cells: list[tuple[str, dict[str, list[tuple[float, bool]]]]],
    out_png: Path,
    marks_m: list[float],
    title: str,
) -> Path:
    """The figure: one row per cell, one line of points per seed inside it."""
    figure = Figure(figsize=(7.5, 0.55 * len(cells) + 1.2))
    FigureCanvasAgg(figure)
    axes = figure.add_subplot()
    labels = []
    for row, (label, seeds) in enumerate(cells):
        n_seeds = len(seeds)
        crossed = total = 0
        for k, worlds in enumerate(seeds.values()):
            y = row + (k - (n_seeds - 1) / 2) * 0.6 / max(n_seeds, 1)
            distance = np.array([d for d, _ in worlds])
            done = np.array([c for _, c in worlds])
            axes.scatter(distance[~done], np.full((~done).sum(), y), s=10, facecolors="none",
                         edgecolors="tab:gray", linewidths=0.7)  # fmt: skip
            axes.scatter(distance[done], np.full(done.sum(), y), s=12, color="tab:green")
            crossed += int(done.sum())
            total += len(worlds)
        labels.append(f"{label}\n{crossed} / {total} crossed")
    for mark in marks_m:
        axes.axvline(mark, color="tab:blue", linestyle=":", linewidth=0.8)
    axes.set_yticks(range(len(cells)), labels, fontsize=7)
    axes.set_ylim(len(cells) - 0.5, -0.5)
    axes.set_xlabel("distance the head travelled (m); filled: the world was crossed")
    axes.set_title(title, fontsize=9)
    axes.grid(axis="x", alpha=0.3)
    figure.tight_layout()
    out_png.parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(out_png) as temporary:
        figure.savefig(temporary, dpi=120)
    return out_png


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("cells", nargs="+", metavar="LABEL=WORLDS.csv")
    parser.add_argument("-o", "--output", type=Path, required=True, help="the PNG to write")
    parser.add_argument("--mark-m", type=float, action="append", default=[],
                        help="a distance to mark with a vertical line (repeatable)")  # fmt: skip
    parser.add_argument("--past-m", type=float, help="also count the worlds farther than this")
    parser.add_argument("--title", default="perturbed worlds per cell")
    args = parser.parse_args()
    cells = []
    for item in args.cells:
        label, separator, path = item.partition("=")
        if not separator or not label or not path:
            parser.error(f"{item!r}: expected LABEL=WORLDS.csv")
        try:
            cells.append((label, read_worlds(Path(path))))
        except (OSError, ValueError) as error:
            parser.error(str(error))
    for label, seeds in cells:
        worlds = [w for ws in seeds.values() for w in ws]
        median = float(np.median([d for d, _ in worlds]))
        past = "" if args.past_m is None else (
            f", {sum(d > args.past_m for d, _ in worlds)} past {args.past_m:g} m")  # fmt: skip
        print(f"{label}: {sum(c for _, c in worlds)} / {len(worlds)} crossed, "
              f"median distance {median:.2f} m{past}, {len(seeds)} seeds")  # fmt: skip
    print(f"wrote {plot_cells(cells, args.output, args.mark_m, args.title)}")


if __name__ == "__main__":
    run_script(main)
