"""scripts/plot_perturbed_cells.py: the per-world distances of each cell, plotted and counted."""

import csv
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "plot_perturbed_cells.py"
HEADER = ["controller", "world", "crossed", "steps_to_cross", "distance_m", "reward"]


def _worlds(path: Path, rows: list[tuple[str, bool, float]]) -> Path:
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(HEADER)
        for world, (run, crossed, distance) in enumerate(rows):
            writer.writerow([run, world, crossed, 3000 if crossed else "", distance, 0.5])
    return path


def _run(*args: str) -> subprocess.CompletedProcess:
    command = [sys.executable, str(SCRIPT), *args]
    return subprocess.run(command, capture_output=True, text=True, timeout=120)


def test_each_cell_is_counted_and_the_figure_written(tmp_path):
    a = _worlds(tmp_path / "a.csv", [("runs/s/a/paper__0", True, 4.0),
                                     ("runs/s/a/paper__0", False, 1.0),
                                     ("runs/s/a/paper__1", False, 3.0)])  # fmt: skip
    b = _worlds(tmp_path / "b.csv", [("runs/s/b/paper__0", False, 0.5)])
    out = tmp_path / "figs" / "cells.png"
    done = _run(f"first={a}", f"second={b}", "-o", str(out), "--mark-m", "1.0")
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0] == "first: 1 / 3 crossed, median distance 3.00 m, 2 seeds"
    assert lines[1] == "second: 0 / 1 crossed, median distance 0.50 m, 1 seeds"
    past = _run(f"first={a}", "-o", str(out), "--past-m", "2.5").stdout.splitlines()
    assert past[0] == "first: 1 / 3 crossed, median distance 3.00 m, 2 past 2.5 m, 2 seeds"
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 5000


def test_bad_cells_are_usage_errors_without_a_traceback(tmp_path):
    other = tmp_path / "other.csv"
    other.write_text("run,reward\nx,0.5\n")
    for cell in ("no-label.csv", f"x={tmp_path / 'missing.csv'}", f"x={other}"):
        done = _run(cell, "-o", str(tmp_path / "c.png"))
        assert done.returncode == 2, cell
        assert "Traceback" not in done.stderr and "error:" in done.stderr
