"""A sweep's progress: ``sweep.json`` and what the display is told."""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from proleg.learning.run_folder import write_json
from proleg.learning.sweep.sweep_file import Sweep
from proleg.learning.sweep.training import Outcome
from proleg.learning.trainer import EpisodeReport


class SweepListener:
    """What a sweep tells its display; every method does nothing here."""

    def begin(self, total: int, done: int) -> None:
        """The sweep starts: ``total`` runs, ``done`` of them finished before."""

    def batch_started(self, cell: str, seeds: Sequence[int], start: int, episodes: int) -> None:
        """A lockstep batch (local) starts at episode ``start`` of ``episodes``."""

    def episode(self, report: EpisodeReport) -> None:
        """An episode of the running batch finished (local backend only)."""

    def finished(self, outcome: Outcome) -> None:
        """A (cell, seed) finished, failed or was skipped."""

    def warn(self, message: str) -> None:
        """Something the user should know (e.g. a corrupt checkpoint was skipped)."""


class SweepStatus:
    """``sweep.json``: the status of every (cell, seed), rewritten after each change."""

    def __init__(self, out: Path, sweep: Sweep, backend: str) -> None:
        self.path = Path(out) / "sweep.json"
        self._folders = {
            (u.cell.name, u.seed): str(u.run_dir.relative_to(out)) for u in sweep.units(out)
        }
        self.document: dict[str, Any] = {
            "name": sweep.name,
            "file": str(sweep.path),
            "backend": backend,
            "started": time.strftime("%Y-%m-%dT%H:%M:%S"),
            "cells": {cell.name: {"values": cell.values, "seeds": {}} for cell in sweep.cells},
        }
        for cell, seed in self._folders:
            self.set(cell, seed, "pending", save=False)

    def set(
        self, cell: str, seed: int, status: str, error: str | None = None, save: bool = True
    ) -> None:
        """Record one run's status (and error)."""
        entry: dict[str, Any] = {"status": status, "run_dir": self._folders[(cell, seed)]}
        if error:
            entry["error"] = error
        self.document["cells"][cell]["seeds"][str(seed)] = entry
        if save:
            self.save()

    def get(self, cell: str, seed: int) -> dict[str, Any]:
        """One run's entry: status, run_dir and error if any."""
        return self.document["cells"][cell]["seeds"][str(seed)]

    def record(self, outcome: Outcome, save: bool = True) -> None:
        """Record an outcome ("skipped" is stored as "finished")."""
        status = "finished" if outcome.status == "skipped" else outcome.status
        self.set(outcome.cell, outcome.seed, status, outcome.error, save)

    def interrupted(self) -> None:
        """Mark the runs still running or pending as interrupted."""
        for cell in self.document["cells"].values():
            for entry in cell["seeds"].values():
                if entry["status"] in ("running", "pending"):
                    entry["status"] = "interrupted"
        self.save()

    def save(self) -> None:
        """Write the file atomically."""
        self.document["updated"] = time.strftime("%Y-%m-%dT%H:%M:%S")
        write_json(self.path, self.document)
