"""A sweep's summary: each cell over its seeds, in summary.csv and summary.json."""

from __future__ import annotations

import dataclasses
import json
import math
import statistics
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from proleg.formats.atomic_write import atomic_output, write_text_atomically
from proleg.learning.run_folder import RunFolder, read_metrics
from proleg.learning.sweep.status import SweepStatus
from proleg.learning.sweep.sweep_file import Cell, Unit, toml_literal
from proleg.learning.sweep.training import describe
from proleg.world.episode import evaluate_policy_files

#: Episodes at the end of training whose mean reward is the "final reward".
FINAL_EPISODES = 20


@dataclass(frozen=True)
class SeedSummary:
    """One (cell, seed) at the end of a sweep invocation.

    Attributes:
        seed: the seed.
        status: "finished", "failed", "pending" or "interrupted" (as in sweep.json).
        run_dir: the run folder, relative to the sweep's output folder.
        error: the error of a failed run.
        episodes_done: episodes in its metrics.csv.
        crossed: whether any training episode crossed the terrain.
        first_crossing: the first episode that crossed, or None.
        final_reward: mean reward of the last ``FINAL_EPISODES`` episodes.
        wall_s: the training's wall time (the sum of metrics.csv's ``wall_s``).
        policy_reward: reward of one episode of the final deterministic policy.
        policy_steps_to_cross: the control step at which that episode crossed, or None.
    """

    seed: int
    status: str
    run_dir: str
    error: str | None = None
    episodes_done: int = 0
    crossed: bool | None = None
    first_crossing: int | None = None
    final_reward: float | None = None
    wall_s: float | None = None
    policy_reward: float | None = None
    policy_steps_to_cross: int | None = None


def _median(values: Iterable[float | int | None]) -> float | None:
    present = [v for v in values if v is not None]
    return float(statistics.median(present)) if present else None


@dataclass(frozen=True)
class CellSummary:
    """One cell over its seeds (the statistics are over the finished seeds).

    Attributes:
        name: the cell's name.
        values: its grid values.
        seeds: one summary per seed.
    """

    name: str
    values: dict[str, Any]
    seeds: list[SeedSummary] = field(default_factory=list)

    @property
    def finished(self) -> list[SeedSummary]:
        """The finished seeds."""
        return [s for s in self.seeds if s.status == "finished"]

    @property
    def failed(self) -> list[SeedSummary]:
        """The seeds that failed."""
        return [s for s in self.seeds if s.status == "failed"]

    @property
    def crossing_rate(self) -> float | None:
        """Fraction of finished seeds whose training crossed at least once."""
        done = self.finished
        return sum(bool(s.crossed) for s in done) / len(done) if done else None

    @property
    def median_first_crossing(self) -> float | None:
        """Median first-crossing episode of the seeds that crossed (None if none did)."""
        return _median(s.first_crossing for s in self.finished)

    @property
    def first_crossing_quartiles(self) -> tuple[float | None, float | None]:
        """(Q1, Q3) of the first-crossing episodes of the seeds that crossed."""
        present = [s.first_crossing for s in self.finished if s.first_crossing is not None]
        if not present:
            return None, None
        q1, q3 = np.percentile(present, [25, 75])
        return float(q1), float(q3)

    @property
    def median_wall_s(self) -> float | None:
        """Median over finished seeds of their training's wall time."""
        return _median(s.wall_s for s in self.finished)

    @property
    def policy_crossing_rate(self) -> float | None:
        """Fraction of finished, evaluated seeds whose deterministic policy crossed."""
        done = [s for s in self.finished if s.policy_reward is not None]
        if not done:
            return None
        return sum(s.policy_steps_to_cross is not None for s in done) / len(done)

    @property
    def policy_median_steps_to_cross(self) -> float | None:
        """Median crossing step of the finished seeds' deterministic policies that cross."""
        return _median(s.policy_steps_to_cross for s in self.finished)

    @property
    def final_reward(self) -> float | None:
        """Median over finished seeds of the mean reward of their last episodes."""
        return _median(s.final_reward for s in self.finished)

    @property
    def policy_reward(self) -> float | None:
        """Median over finished seeds of their deterministic policy's reward."""
        return _median(s.policy_reward for s in self.finished)

    def row(self) -> dict[str, Any]:
        """The cell's line of summary.csv (grid values under their dotted keys).

        A string value is written as it is (``zero``, not the TOML literal ``"zero"``,
        which the CSV would quote once more); other values as TOML literals (``20``,
        ``true``, ``[1, 2]``).
        """
        return {
            "cell": self.name,
            **{key: _csv_value(value) for key, value in self.values.items()},
            "seeds": len(self.seeds),
            "finished": len(self.finished),
            "failed": len(self.failed),
            "crossing_rate": self.crossing_rate,
            "median_first_crossing_episode": self.median_first_crossing,
            "first_crossing_q1": self.first_crossing_quartiles[0],
            "first_crossing_q3": self.first_crossing_quartiles[1],
            "final_reward": self.final_reward,
            "policy_reward": self.policy_reward,
            "policy_crossing_rate": self.policy_crossing_rate,
            "policy_median_steps_to_cross": self.policy_median_steps_to_cross,
            "median_wall_s": self.median_wall_s,
            "errors": "; ".join(f"seed {s.seed}: {s.error}" for s in self.failed),
        }

    def as_dict(self) -> dict[str, Any]:
        """The cell for summary.json, every seed included."""
        row = self.row()
        for key in self.values:
            del row[key]
        row["values"] = dict(self.values)
        row["errors"] = {str(s.seed): s.error for s in self.failed}
        row["seed_results"] = [dataclasses.asdict(s) for s in self.seeds]
        return row


def _csv_value(value: Any) -> str:
    return value if isinstance(value, str) else toml_literal(value)


def training_numbers(run_dir: Path) -> dict[str, Any]:
    """Episodes done, crossing, first crossing and final reward from a run's metrics.csv."""
    metrics = RunFolder(run_dir).metrics
    rows = read_metrics(metrics) if metrics.is_file() else []
    if not rows:
        return {"episodes_done": 0}
    crossing = [int(r["episode"]) for r in rows if r["crossed"] == "True"]
    rewards = [float(r["reward"]) for r in rows[-FINAL_EPISODES:]]
    return {
        "episodes_done": len(rows),
        "crossed": bool(crossing),
        "first_crossing": crossing[0] if crossing else None,
        "final_reward": float(np.mean(rewards)),
        "wall_s": float(sum(float(r.get("wall_s") or 0.0) for r in rows)),
    }


def summarise_cell(
    cell: Cell,
    units: Sequence[Unit],
    status: SweepStatus,
    evaluate: bool = True,
    warn: Callable[[str], None] = lambda message: None,
) -> CellSummary:
    """The summary of one cell from its run folders and the sweep's status."""
    numbers = {u.seed: training_numbers(u.run_dir) for u in units}
    done = [u for u in units if status.get(cell.name, u.seed)["status"] == "finished"]
    rewards: dict[int, float] = {}
    steps: dict[int, int | None] = {}
    if evaluate and done:
        try:
            results = evaluate_policy_files(
                cell.config, [RunFolder(u.run_dir).policy for u in done]
            )
            rewards = {u.seed: r.reward for u, r in zip(done, results, strict=True)}
            steps = {u.seed: r.steps_to_cross for u, r in zip(done, results, strict=True)}
        except Exception as error:  # noqa: BLE001  (the summary is still written)
            warn(f"{cell.name}: evaluating the final policies failed ({describe(error)})")
    seeds = []
    for unit in units:
        entry = status.get(cell.name, unit.seed)
        seeds.append(
            SeedSummary(
                seed=unit.seed,
                status=entry["status"],
                run_dir=entry["run_dir"],
                error=entry.get("error"),
                policy_reward=rewards.get(unit.seed),
                policy_steps_to_cross=steps.get(unit.seed),
                **numbers[unit.seed],
            )
        )
    return CellSummary(cell.name, cell.values, seeds)


def write_summary(out: Path, cells: Sequence[CellSummary]) -> None:
    """Write summary.csv (one row per cell) and summary.json (every seed too)."""
    import csv

    rows = [cell.row() for cell in cells]
    fields = list(dict.fromkeys(key for row in rows for key in row))
    with (
        atomic_output(Path(out) / "summary.csv") as temporary,
        open(temporary, "w", newline="") as handle,
    ):
        writer = csv.DictWriter(handle, fields, lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
    document = {"final_episodes": FINAL_EPISODES, "cells": [cell.as_dict() for cell in cells]}
    text = json.dumps(document, indent=1, default=_plain) + "\n"
    write_text_atomically(Path(out) / "summary.json", text)


def _plain(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, tuple):
        return list(value)
    raise TypeError(f"not JSON serialisable: {value!r}")
