"""The adhesion x friction frontier: where each controller crosses the literal hills.

Run:  python scripts/plot_frontier.py F:A=WORLDS.csv [F:A=WORLDS.csv ...] --csv CELLS.csv \
          -o frontier.png
      python scripts/plot_frontier.py CELLS.csv -o frontier.png [--title TITLE]

Each ``WORLDS.csv`` holds the per-world rows of ``scripts/perturbed_study.py`` for one cell,
run with ``--set robot.friction=F --set robot.pad_adhesion_per_contact_n=A``; ``--csv``
writes them as one file with two columns in front naming the cell, ``friction_nominal`` and
``adhesion_n``, which the second form reads back. One panel per controller: a grid of
cells (adhesion across, friction up), each coloured by the share of its worlds crossed and
labelled with the count crossed and, below it, the median steps to cross (or the median
distance reached, in m, where none crossed). Prints one line per cell and controller.
"""

from __future__ import annotations

import argparse
import csv
import statistics
from collections import defaultdict
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from _csv_rows import write_rows
from proleg.formats.atomic_write import atomic_output
from proleg.shell.interrupts import run_script

COLUMNS = {
    "friction_nominal",
    "adhesion_n",
    "controller",
    "crossed",
    "steps_to_cross",
    "distance_m",
}


class Cell:
    """The worlds of one (controller, friction, adhesion) cell."""

    def __init__(self) -> None:
        self.crossed: list[bool] = []
        self.steps: list[int] = []
        self.distance_m: list[float] = []

    def summary(self) -> str:
        """ "k/n, median steps" or "0/n, median distance m"."""
        count = f"{sum(self.crossed)}/{len(self.crossed)}"
        if self.steps:
            return f"{count}\n{statistics.median(self.steps):g}"
        return f"{count}\n{statistics.median(self.distance_m):.2f} m"


def read_cells(path: Path) -> dict[str, dict[tuple[float, float], Cell]]:
    """Cells by controller, keyed (friction, adhesion).

    Raises:
        ValueError: a column is missing or the file has no rows.
    """
    with open(path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    if not rows or not COLUMNS <= set(rows[0]):
        raise ValueError(f"{path}: needs the columns {', '.join(sorted(COLUMNS))}")
    cells: dict[str, dict[tuple[float, float], Cell]] = defaultdict(lambda: defaultdict(Cell))
    for row in rows:
        cell = cells[row["controller"]][float(row["friction_nominal"]), float(row["adhesion_n"])]
        crossed = row["crossed"] == "True"
        cell.crossed.append(crossed)
        cell.distance_m.append(float(row["distance_m"]))
        if crossed:
            cell.steps.append(int(row["steps_to_cross"]))
    return cells


def combine(items: list[str]) -> list[dict[str, str]]:
    """The rows of ``F:A=WORLDS.csv`` items, each with its cell's two columns in front.

    Raises:
        ValueError: an item is not ``F:A=FILE`` with numbers F and A.
    """
    rows: list[dict[str, str]] = []
    for item in items:
        cell, separator, name = item.partition("=")
        friction, colon, adhesion = cell.partition(":")
        try:
            float(friction), float(adhesion)
        except ValueError:
            colon = ""
        if not separator or not colon:
            raise ValueError(f"{item!r}: expected FRICTION:ADHESION=WORLDS.csv")
        with open(name, newline="") as handle:
            for row in csv.DictReader(handle):
                rows.append({"friction_nominal": friction, "adhesion_n": adhesion, **row})
    return rows


def plot(cells: dict[str, dict[tuple[float, float], Cell]], title: str, line_m: float) -> Figure:
    """One heat map per controller: median distance over (adhesion, friction)."""
    names = list(cells)
    figure = Figure(figsize=(4.6 * len(names), 4.2), layout="constrained")
    axes = figure.subplots(1, len(names), squeeze=False)[0]
    image = None
    for axis, name in zip(axes, names, strict=True):
        frictions = sorted({f for f, _ in cells[name]})
        adhesions = sorted({a for _, a in cells[name]})
        reached = np.full((len(frictions), len(adhesions)), np.nan)
        for (friction, adhesion), cell in cells[name].items():
            i, j = frictions.index(friction), adhesions.index(adhesion)
            reached[i, j] = statistics.median(cell.distance_m)
            colour = "white" if reached[i, j] > 0.6 * line_m else "black"
            axis.text(j, i, cell.summary(), ha="center", va="center", fontsize=7, color=colour)
        image = axis.imshow(
            reached, origin="lower", vmin=0, vmax=line_m, cmap="Greens", aspect="auto"
        )
        axis.set_xticks(range(len(adhesions)), [f"{a:g}" for a in adhesions])
        axis.set_yticks(range(len(frictions)), [f"{f:g}" for f in frictions])
        axis.set_xlabel("pad adhesion per contact (N; x4 per pad)")
        axis.set_ylabel("friction μ")
        axis.set_title(name)
    if image is not None:
        figure.colorbar(image, ax=list(axes), label="median distance reached (m)", shrink=0.8)
    figure.suptitle(title)
    return figure


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("cells", nargs="+", help="F:A=WORLDS.csv items, or one CELLS.csv")
    parser.add_argument("--csv", type=Path, help="write the items' rows as one CELLS.csv")
    parser.add_argument("-o", "--output", type=Path, required=True, help="the PNG to write")
    parser.add_argument("--title", default="the literal hills (paper): crossings per cell")
    parser.add_argument(
        "--line-m",
        type=float,
        default=4.0,
        help="the colour scale's top (m; default 4.0, about the crossing)",
    )
    args = parser.parse_args()
    try:
        if "=" in args.cells[0]:
            rows = combine(args.cells)
            if not args.csv:
                parser.error("F:A=WORLDS.csv items need --csv CELLS.csv to write them to")
            write_rows(str(args.csv), rows)
            cells = read_cells(args.csv)
        else:
            cells = read_cells(Path(args.cells[0]))
    except (OSError, ValueError) as error:
        parser.error(str(error))
    for name, grid in cells.items():
        for (friction, adhesion), cell in sorted(grid.items()):
            line = cell.summary().replace("\n", ", ")
            print(f"{name}: friction {friction:g}, adhesion {adhesion:g} N: {line}")
    figure = plot(cells, args.title, args.line_m)
    with atomic_output(args.output) as temporary:
        FigureCanvasAgg(figure).print_png(str(temporary))
    print(f"wrote {args.output}")


if __name__ == "__main__":
    run_script(main)
