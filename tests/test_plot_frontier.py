"""scripts/plot_frontier.py: cells combined, counted per controller, and plotted."""

import csv
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "plot_frontier.py"
HEADER = ["controller", "world", "crossed", "steps_to_cross", "distance_m", "reward"]


def _worlds(path: Path, rows: list[tuple[str, bool, int, float]]) -> Path:
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(HEADER)
        for world, (name, crossed, steps, distance) in enumerate(rows):
            writer.writerow([name, world, crossed, steps if crossed else "", distance, 0.5])
    return path


def _run(*args: str) -> subprocess.CompletedProcess:
    command = [sys.executable, str(SCRIPT), *args]
    return subprocess.run(command, capture_output=True, text=True, timeout=120)


def test_cells_are_combined_counted_and_plotted(tmp_path):
    low = _worlds(tmp_path / "low.csv", [("reflex", False, 0, 0.5), ("reflex", False, 0, 0.7),
                                         ("open-loop", False, 0, 0.3)])  # fmt: skip
    high = _worlds(tmp_path / "high.csv", [("reflex", True, 3100, 4.0), ("reflex", True, 2900, 4.1),
                                           ("reflex", False, 0, 1.0)])  # fmt: skip
    cells, out = tmp_path / "cells.csv", tmp_path / "frontier.png"
    done = _run(f"0.6:0={low}", f"1.0:6={high}", "--csv", str(cells), "-o", str(out))
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[:3] == [
        "reflex: friction 0.6, adhesion 0 N: 0/2, 0.60 m",
        "reflex: friction 1, adhesion 6 N: 2/3, 3000",
        "open-loop: friction 0.6, adhesion 0 N: 0/1, 0.30 m",
    ]
    with open(cells, newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert [(r["friction_nominal"], r["adhesion_n"]) for r in rows] == [("0.6", "0")] * 3 + [
        ("1.0", "6")
    ] * 3
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 5000
    again = _run(str(cells), "-o", str(tmp_path / "again.png"))
    assert again.returncode == 0 and again.stdout.splitlines()[:3] == done.stdout.splitlines()[:3]


def test_a_malformed_item_or_file_is_one_line_and_exit_2(tmp_path):
    for args in (["0.6=x.csv"], ["a:b=x.csv"], [str(tmp_path / "none.csv")], ["0.6:1=nowhere.csv"]):
        done = _run(*args, "--csv", str(tmp_path / "c.csv"), "-o", str(tmp_path / "f.png"))
        assert done.returncode == 2, args
        assert "Traceback" not in done.stderr
        assert "error:" in done.stderr.strip().splitlines()[-1]
