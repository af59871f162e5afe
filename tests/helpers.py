"""Helpers shared by test modules (pytest puts this folder on ``sys.path``)."""

import hashlib
from pathlib import Path

from proleg.learning.run_folder import read_metrics


def folder_digest(folder: Path) -> str:
    """A hash of every file (names and contents) under ``folder``."""
    digest = hashlib.sha256()
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        digest.update(str(path.relative_to(folder)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def metrics_without_wall_time(run: Path) -> list[dict]:
    """A run's metrics.csv rows without ``wall_s`` (the one column that differs between
    two bit-identical runs)."""
    rows = read_metrics(Path(run) / "metrics.csv")
    for row in rows:
        row.pop("wall_s")
    return rows
