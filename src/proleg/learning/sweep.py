"""Sweeps: a grid of configurations, each trained for several seeds, resumable.

A sweep file (TOML) names a scenario, the seeds, overrides applied to every cell (``[set]``)
and a grid (``[grid]``) whose cartesian product gives the cells. Every (cell, seed) is a
normal proleg run folder written by :class:`~proleg.learning.trainer.Trainer`, so
``proleg evaluate`` and ``proleg plot`` take it as it is::

    OUT/
        sweep.toml          the sweep file as last run
        cells.json          cell name -> its grid values and overrides
        sweep.json          status of every (cell, seed): finished, failed (with the error),
                            pending, running or interrupted
        summary.csv         one row per cell (see ``CellSummary``)
        summary.json        the same with every seed's numbers and errors
        <cell>/<scenario>__<seed>/   the run folders
        <cell>/learning_curve.png    mean and 95 % band over the cell's finished seeds

Cells are named from their grid values, ``key=value`` joined by commas with the last part of
each dotted key (``noise_hold_steps=20,baseline=moving_average``); the full dotted key is
used where two keys end alike, and ``cell_00``, ``cell_01``, ... where names would collide
or grow too long. ``cells.json`` always maps the names to the values. An empty grid is one
cell, ``base``.

Two backends run the (cell, seed) pairs that are not finished yet:

- ``local``: each cell's seeds train as one lockstep batch (one batched MuJoCo simulation,
  one thread per core), cells one after the other;
- ``ray``: one Ray task (one CPU) per (cell, seed), each a single-seed trainer; the run
  folders are bit-identical to the local backend's (lockstep seeds equal single-seed runs).

Rerunning a sweep skips finished runs, resumes unfinished ones from their newest valid
checkpoint and starts missing ones; a run that fails is recorded and does not stop the rest.
"""

from __future__ import annotations

import contextlib
import dataclasses
import difflib
import itertools
import json
import math
import os
import re
import shutil
import statistics
import time
import tomllib
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from proleg.config import (
    DEFAULT_SCENARIO,
    Config,
    ConfigError,
    load_config,
    read_config,
    scenario_path,
)
from proleg.config import parse_seeds as parse_seed_text
from proleg.learning.checkpoint import latest_valid_checkpoint
from proleg.learning.run_folder import read_json, read_metrics, write_json
from proleg.learning.trainer import EpisodeReport, Trainer

#: Keys of the ``[sweep]`` table.
SWEEP_KEYS = ("name", "scenario", "seeds", "backend", "address")
#: Tables of a sweep file.
TABLES = ("sweep", "set", "grid")
BACKENDS = ("local", "ray")
#: Where sweeps go unless ``--out``: ``runs/sweeps/<name>``.
DEFAULT_ROOT = Path("runs") / "sweeps"
#: Episodes at the end of training whose mean reward is the "final reward".
FINAL_EPISODES = 20
#: The longest cell name built from values; longer ones fall back to ``cell_NN``.
MAX_NAME_LENGTH = 120
RAY_HINT = 'the ray backend needs Ray: pip install "proleg[ray]"'

_SAFE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._=,+-]*$")
_UNSAFE = re.compile(r"[^A-Za-z0-9._+-]")


class SweepError(ConfigError):
    """A sweep that cannot run as asked; the message names the key and file."""


# -- the sweep file -----------------------------------------------------------------------------
@dataclass(frozen=True)
class Cell:
    """One point of the grid.

    Attributes:
        name: its folder name under the sweep's output folder.
        values: the grid values of this cell, by dotted key (file order).
        overrides: ``section.key=value`` strings ([set] first, then the grid's).
        config: the resolved configuration (``training.seed`` is set per run).
    """

    name: str
    values: dict[str, Any]
    overrides: tuple[str, ...]
    config: Config

    def seeded(self, seed: int) -> Config:
        """The configuration of this cell's run of ``seed`` (as its config.toml holds it)."""
        training = dataclasses.replace(self.config.training, seed=seed)
        return self.config.replace(training=training)


@dataclass(frozen=True)
class Sweep:
    """A checked sweep file.

    Attributes:
        path: the sweep file.
        name: the sweep's name (its default output folder under ``runs/sweeps``).
        scenario: a shipped scenario name or a scenario file.
        seeds: the seeds every cell is trained with.
        backend: "local" or "ray".
        address: the Ray cluster to join (e.g. "auto"), or None for a local instance.
        fixed: the ``[set]`` overrides, by dotted key.
        grid: the ``[grid]`` values, by dotted key.
        cells: the cartesian product of the grid (one cell for an empty grid).
    """

    path: Path
    name: str
    scenario: str
    seeds: tuple[int, ...]
    backend: str
    address: str | None
    fixed: dict[str, Any]
    grid: dict[str, list[Any]]
    cells: tuple[Cell, ...]

    def default_out(self, root: Path = DEFAULT_ROOT) -> Path:
        """``root/<name>``."""
        return Path(root) / self.name

    def units(self, out: Path) -> list[Unit]:
        """Every (cell, seed) with its run folder, cell by cell."""
        return [
            Unit(cell, seed, run_dir(out, cell, seed)) for cell in self.cells for seed in self.seeds
        ]


def run_dir(out: Path, cell: Cell, seed: int) -> Path:
    """``out/<cell>/<scenario>__<seed>``."""
    return Path(out) / cell.name / f"{cell.config.scenario.name}__{seed}"


def toml_literal(value: Any) -> str:
    """A value as a one-line TOML literal (what ``--set key=VALUE`` reads)."""
    text = tomli_w.dumps({"v": value})[len("v = ") :]
    return " ".join(line.strip() for line in text.splitlines())


def parse_seeds(value: Any, source: str) -> tuple[int, ...]:
    """``"0-9"``, ``"0,3,5"``, ``3`` or ``[0, 1, 2]`` -> distinct seeds >= 0.

    Raises:
        SweepError: naming ``source``.
    """
    message = f'{source}: seeds must be distinct integers >= 0 (e.g. "0-9" or [0, 1, 2])'
    seeds: list[int] = []
    if isinstance(value, bool):
        raise SweepError(f"{message}, got {value!r}")
    if isinstance(value, int):
        seeds = [value]
    elif isinstance(value, list):
        if not all(isinstance(v, int) and not isinstance(v, bool) for v in value):
            raise SweepError(f"{message}, got {value!r}")
        seeds = list(value)
    elif isinstance(value, str):
        try:
            seeds = parse_seed_text(value)
        except ConfigError:
            raise SweepError(f"{message}, got {value!r}") from None
    else:
        raise SweepError(f"{message}, got {value!r}")
    if not seeds or min(seeds) < 0 or len(set(seeds)) != len(seeds):
        raise SweepError(f"{message}, got {value!r}")
    return tuple(seeds)


def _read_file(path: Path) -> dict[str, Any]:
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise SweepError(f"{path}: no such sweep file") from None
    except IsADirectoryError:
        raise SweepError(f"{path}: a folder, not a sweep file") from None
    except tomllib.TOMLDecodeError as error:
        raise SweepError(f"{path}: not valid TOML ({error})") from None


def _unknown(key: str, known: Sequence[str], what: str, source: str) -> SweepError:
    close = difflib.get_close_matches(key, known, n=1)
    hint = f" (did you mean '{close[0]}'?)" if close else f"; known: {', '.join(known)}"
    return SweepError(f"{source}: unknown {what} '{key}'{hint}")


def _flatten(table: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested tables -> dotted keys (``"a.b" = 1`` and ``a.b = 1`` are the same key)."""
    flat: dict[str, Any] = {}
    for key, value in table.items():
        dotted = f"{prefix}.{key}" if prefix else key
        if isinstance(value, dict):
            flat.update(_flatten(value, dotted))
        else:
            flat[dotted] = value
    return flat


def _check_key(key: str, table: str, source: str) -> None:
    parts = key.split(".")
    if len(parts) < 2 or not all(parts):
        raise SweepError(f"{source}: [{table}] key '{key}' must be section.key")
    if key == "training.seed":
        raise SweepError(f"{source}: [{table}] 'training.seed': give the seeds in [sweep] seeds")


def _sweep_table(data: dict[str, Any], path: Path) -> dict[str, Any]:
    for table in data:
        if table not in TABLES:
            raise _unknown(table, TABLES, "table", str(path))
        if not isinstance(data[table], dict):
            raise SweepError(f"{path}: '{table}' must be a table ([{table}])")
    header = data.get("sweep", {})
    for key in header:
        if key not in SWEEP_KEYS:
            raise _unknown(f"sweep.{key}", [f"sweep.{k}" for k in SWEEP_KEYS], "key", str(path))
    for key in ("name", "scenario", "backend", "address"):
        if key in header and not isinstance(header[key], str):
            raise SweepError(f"{path}: sweep.{key} must be a string, got {header[key]!r}")
    return header


def _fixed_table(data: dict[str, Any], path: Path) -> dict[str, Any]:
    fixed = _flatten(data.get("set", {}))
    for key in fixed:
        _check_key(key, "set", str(path))
    return fixed


def _grid_table(data: dict[str, Any], path: Path, fixed: dict[str, Any]) -> dict[str, list]:
    grid = _flatten(data.get("grid", {}))
    for key, values in grid.items():
        _check_key(key, "grid", str(path))
        if not isinstance(values, list) or not values:
            raise SweepError(f"{path}: [grid] '{key}' must be a non-empty list of values")
        if len({toml_literal(v) for v in values}) != len(values):
            raise SweepError(f"{path}: [grid] '{key}' lists a value twice")
        if key in fixed:
            raise SweepError(f"{path}: '{key}' is in both [set] and [grid]")
    return grid


def _scenario(header: dict[str, Any], path: Path) -> str:
    scenario = header.get("scenario", DEFAULT_SCENARIO)
    candidate = Path(scenario)
    if candidate.suffix == ".toml" and not candidate.is_absolute():
        beside = path.parent / candidate
        if beside.exists():
            return str(beside)
    return scenario


def _slug(value: Any) -> str:
    if isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, list | tuple):
        text = "+".join(_slug(v) for v in value)
    else:
        text = str(value)
    return _UNSAFE.sub("_", text)


def cell_names(keys: Sequence[str], combos: Sequence[Sequence[Any]]) -> list[str]:
    """Stable, filesystem-safe names of the cells (see the module docstring)."""
    if not keys:
        return ["base"]
    ends = [key.split(".")[-1] for key in keys]
    labels = [end if ends.count(end) == 1 else key for key, end in zip(keys, ends, strict=True)]
    names = [
        ",".join(f"{label}={_slug(v)}" for label, v in zip(labels, combo, strict=True))
        for combo in combos
    ]
    if len(set(names)) == len(names) and max(len(n) for n in names) <= MAX_NAME_LENGTH:
        return names
    width = max(2, len(str(len(combos) - 1)))
    return [f"cell_{i:0{width}d}" for i in range(len(combos))]


def _cell_config(
    sweep_path: Path, scenario: str, name: str, sources: dict[str, tuple[str, str, Any]]
) -> Config:
    """Resolve one cell, rewording the error so that it names the sweep file's key."""
    try:
        return load_config(scenario, None, list(sources))
    except ConfigError as error:
        message = str(error)
        for text, (table, key, value) in sources.items():
            prefix = f"--set {text}: "
            if message.startswith(prefix):
                raise SweepError(
                    f"{sweep_path}: [{table}] '{key}' = {toml_literal(value)}: "
                    f"{message[len(prefix) :]}"
                ) from None
        raise SweepError(f"{sweep_path}: cell '{name}': {message}") from None


def load_sweep(path: str | Path) -> Sweep:
    """Read and check a sweep file, resolving every cell's configuration.

    Nothing runs before the whole file has been checked: unknown tables and keys, bad
    seeds, and every cell's configuration (``load_config`` on the scenario with the cell's
    overrides) are refused with one line naming the key and the file.

    Raises:
        SweepError: (a ``ConfigError``) naming the key and the file.
    """
    path = Path(path)
    data = _read_file(path)
    header = _sweep_table(data, path)
    name = header.get("name", path.stem)
    if not _SAFE_NAME.match(name):
        raise SweepError(
            f"{path}: sweep.name {name!r} must be a folder name (letters, digits, . _ = , + -)"
        )
    backend = header.get("backend", "local")
    if backend not in BACKENDS:
        raise SweepError(
            f"{path}: sweep.backend must be one of {', '.join(BACKENDS)}, got {backend!r}"
        )
    seeds = parse_seeds(header.get("seeds", 0), f"{path}: sweep.seeds")
    scenario = _scenario(header, path)
    try:
        scenario_path(scenario)
    except ConfigError as error:
        raise SweepError(f"{path}: sweep.scenario: {error}") from None
    fixed = _fixed_table(data, path)
    grid = _grid_table(data, path, fixed)
    keys = list(grid)
    combos = list(itertools.product(*grid.values()))
    cells = []
    for cell_name, combo in zip(cell_names(keys, combos), combos, strict=True):
        sources = {f"{k}={toml_literal(v)}": ("set", k, v) for k, v in fixed.items()}
        sources.update(
            {f"{k}={toml_literal(v)}": ("grid", k, v) for k, v in zip(keys, combo, strict=True)}
        )
        config = _cell_config(path, scenario, cell_name, sources)
        cells.append(Cell(cell_name, dict(zip(keys, combo, strict=True)), tuple(sources), config))
    return Sweep(
        path=path,
        name=name,
        scenario=scenario,
        seeds=seeds,
        backend=backend,
        address=header.get("address"),
        fixed=fixed,
        grid=grid,
        cells=tuple(cells),
    )


# -- the state of a run folder ------------------------------------------------------------------
@dataclass(frozen=True)
class Unit:
    """One (cell, seed) of a sweep and its run folder."""

    cell: Cell
    seed: int
    run_dir: Path


def folder_state(run_dir: Path, episodes: int) -> str:
    """What a run folder needs: "finished", "resume" (a run that stopped) or "new".

    A run is finished when its run.json says status "finished" with ``episodes_done`` equal
    to ``episodes`` and its policy.json exists; a folder without a readable run.json is new.
    """
    info_path = Path(run_dir) / "run.json"
    if not info_path.is_file():
        return "new"
    try:
        info = read_json(info_path)
    except ValueError:
        return "new"
    if (
        info.get("status") == "finished"
        and info.get("episodes_done") == episodes
        and (Path(run_dir) / "policy.json").is_file()
    ):
        return "finished"
    return "resume"


def start_episode(run_dir: Path) -> int:
    """The episode a resumed run continues from (its newest valid checkpoint, else 0)."""
    checkpoint, _ = latest_valid_checkpoint(run_dir)
    return checkpoint.episode if checkpoint else 0


def check_folder(unit: Unit, sweep_path: Path | None = None) -> str:
    """The folder's state, after checking that a run there is this cell's configuration.

    Raises:
        SweepError: the folder holds a run of another configuration (the sweep file changed).
    """
    state = folder_state(unit.run_dir, unit.cell.config.training.episodes)
    config_file = unit.run_dir / "config.toml"
    if state != "new" and config_file.is_file():
        try:
            same = read_config(config_file) == unit.cell.seeded(unit.seed)
        except ConfigError:
            same = False
        if not same:
            raise SweepError(
                f"{unit.run_dir}: holds a run of another configuration than cell "
                f"'{unit.cell.name}' of {sweep_path or 'the sweep'} (was the sweep file "
                "changed?); give another --out or delete that folder"
            )
    return state


def clear_folder(run_dir: Path) -> None:
    """Remove what an earlier, broken start left in a sweep's run folder."""
    for name in ("run.json", "config.toml", "metrics.csv", "policy.json"):
        (Path(run_dir) / name).unlink(missing_ok=True)
    shutil.rmtree(Path(run_dir) / "checkpoints", ignore_errors=True)


# -- training -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Outcome:
    """What happened to one (cell, seed) in this invocation.

    Attributes:
        cell: the cell's name.
        seed: the seed.
        status: "finished" (trained now), "skipped" (finished before), "failed".
        error: the error of a failed run, one line.
        wall_s: seconds spent on it (for a lockstep batch: the batch's).
    """

    cell: str
    seed: int
    status: str
    error: str | None = None
    wall_s: float = 0.0


def describe(error: BaseException) -> str:
    """An exception as one line: its type and its message's first line."""
    lines = str(error).strip().splitlines()
    return f"{type(error).__name__}: {lines[0] if lines else ''}".rstrip(": ")


def train_batch(
    config: Config,
    seeds: Sequence[int],
    run_dirs: Sequence[Path],
    state: str,
    nthread: int | None = None,
    progress: Callable[[EpisodeReport], None] | None = None,
    warn: Callable[[str], None] = lambda message: None,
) -> None:
    """Start ("new") or continue ("resume") the runs of one lockstep batch to the end."""
    if state == "new":
        for directory in run_dirs:
            clear_folder(directory)
        trainer = Trainer.create(config, list(seeds), list(run_dirs), nthread)
    else:
        trainer = Trainer.resume(list(run_dirs), nthread, warn=warn)
    trainer.train(progress)


def train_unit(config: Config, seed: int, run_dir: str | Path, nthread: int | None = 1) -> Outcome:
    """Bring one (cell, seed) run folder to the end; never raises (a Ray task's body).

    Args:
        config: the cell's configuration.
        seed: the seed.
        run_dir: its run folder (on a filesystem shared with the driver).
        nthread: simulation threads.

    Returns:
        The outcome; ``cell`` is the run folder's parent's name.
    """
    run_dir = Path(run_dir)
    cell = run_dir.parent.name
    tick = time.perf_counter()
    try:
        state = folder_state(run_dir, config.training.episodes)
        if state == "finished":
            return Outcome(cell, seed, "skipped")
        train_batch(config, [seed], [run_dir], state, nthread)
    except Exception as error:  # noqa: BLE001  (recorded; the sweep goes on)
        return Outcome(cell, seed, "failed", describe(error), time.perf_counter() - tick)
    return Outcome(cell, seed, "finished", None, time.perf_counter() - tick)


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


# -- backends -----------------------------------------------------------------------------------
class LocalBackend:
    """Each cell's seeds as one lockstep batch, cells one after the other.

    Seeds of a cell that stopped at different episodes (or were never started) train as one
    batch per starting point. If a batch of several seeds fails, its seeds are run again one
    by one from their checkpoints, so that one diverging seed does not keep the healthy ones
    of its batch from finishing (lockstep and single-seed runs are bit-identical).

    Args:
        nthread: threads of the batched simulation (default: one per core, at most B).
    """

    name = "local"

    def __init__(self, nthread: int | None = None) -> None:
        self.nthread = nthread

    @contextlib.contextmanager
    def session(self) -> Iterator[None]:
        """Nothing to start or stop."""
        yield

    def run(
        self, units: Sequence[Unit], status: SweepStatus, listener: SweepListener
    ) -> list[Outcome]:
        """Train the runs of ``units``; failures are recorded, KeyboardInterrupt is raised."""
        outcomes: list[Outcome] = []
        names = list(dict.fromkeys(unit.cell.name for unit in units))
        for name in names:
            for group in _batches([u for u in units if u.cell.name == name]):
                outcomes.extend(self._batch(group, status, listener))
        return outcomes

    def _batch(
        self, group: list[Unit], status: SweepStatus, listener: SweepListener
    ) -> list[Outcome]:
        cell = group[0].cell
        seeds, dirs = [u.seed for u in group], [u.run_dir for u in group]
        state = folder_state(dirs[0], cell.config.training.episodes)
        for seed in seeds:
            status.set(cell.name, seed, "running", save=False)
        status.save()
        start = start_episode(dirs[0]) if state == "resume" else 0
        listener.batch_started(cell.name, seeds, start, cell.config.training.episodes)
        tick = time.perf_counter()
        try:
            train_batch(
                cell.config, seeds, dirs, state, self.nthread, listener.episode, listener.warn
            )
        except Exception as error:  # noqa: BLE001  (recorded; the sweep goes on)
            if len(group) == 1:
                wall_s = time.perf_counter() - tick
                return [
                    _report(
                        Outcome(cell.name, seeds[0], "failed", describe(error), wall_s),
                        status,
                        listener,
                    )
                ]
            listener.warn(
                f"{cell.name}: the lockstep batch of seeds {seeds} failed ({describe(error)}); "
                "running them one by one"
            )
            return [outcome for u in group for outcome in self._batch([u], status, listener)]
        wall_s = time.perf_counter() - tick
        return [
            _report(Outcome(cell.name, seed, "finished", None, wall_s), status, listener)
            for seed in seeds
        ]


def _batches(units: Sequence[Unit]) -> list[list[Unit]]:
    """The runs of one cell grouped by where they start: new ones, then by checkpoint."""
    groups: dict[tuple[str, int], list[Unit]] = {}
    for unit in units:
        state = folder_state(unit.run_dir, unit.cell.config.training.episodes)
        start = start_episode(unit.run_dir) if state == "resume" else 0
        groups.setdefault((state, start), []).append(unit)
    return list(groups.values())


def _report(outcome: Outcome, status: SweepStatus, listener: SweepListener) -> Outcome:
    status.record(outcome)
    listener.finished(outcome)
    return outcome


def import_ray() -> Any:
    """The ``ray`` module.

    Raises:
        SweepError: Ray is not installed (the message says how to install it).
    """
    try:
        import ray
    except ImportError:
        raise SweepError(RAY_HINT) from None
    return ray


def worker_pythonpath() -> str | None:
    """A PYTHONPATH for local Ray workers if a fresh interpreter would not find proleg.

    Workers of a local instance inherit the driver's environment, not its ``sys.path``: a
    proleg imported from a source tree that neither site-packages nor PYTHONPATH holds
    would be missing in them.
    """
    import site

    import proleg

    home = Path(proleg.__file__).resolve().parents[1]
    current = os.environ.get("PYTHONPATH", "")
    places = [*site.getsitepackages(), site.getusersitepackages(), *current.split(os.pathsep)]
    if any(p and Path(p).resolve() == home for p in places):
        return None
    return os.pathsep.join(p for p in (str(home), current) if p)


class RayBackend:
    """One Ray task (``num_cpus=1``) per (cell, seed), each a single-seed trainer.

    The tasks write their run folders themselves: the output folder must be on a filesystem
    every node of the cluster shares, at the same path. A task whose worker dies (killed,
    out of memory) is not retried by Ray; it is recorded as failed and a rerun of the sweep
    resumes it from its checkpoint.

    Args:
        address: the cluster to join (``"auto"``: the one ``ray start`` runs on this
            machine); None starts a local instance with one CPU per core.
        init_kwargs: more arguments for ``ray.init`` (e.g. ``_temp_dir``, ``num_cpus``).
            If Ray is initialised already, that instance is used and left running.
    """

    name = "ray"

    def __init__(self, address: str | None = None, init_kwargs: dict | None = None) -> None:
        self.address = address
        self.init_kwargs = dict(init_kwargs or {})

    @contextlib.contextmanager
    def session(self) -> Iterator[None]:
        """Join the cluster or start a local instance (shut down after, if started here).

        Raises:
            SweepError: Ray cannot start or the cluster cannot be reached.
        """
        ray = import_ray()
        started_here = self._init(ray)
        try:
            yield
        finally:
            if started_here:
                ray.shutdown()

    def _init(self, ray: Any) -> bool:
        if ray.is_initialized():
            return False
        kwargs = dict(self.init_kwargs)
        if self.address:
            kwargs["address"] = self.address
        else:
            kwargs.setdefault("num_cpus", os.cpu_count())
            kwargs.setdefault("include_dashboard", False)
            pythonpath = worker_pythonpath()
            if pythonpath and "runtime_env" not in kwargs:
                kwargs["runtime_env"] = {"env_vars": {"PYTHONPATH": pythonpath}}
        try:
            ray.init(**kwargs)
        except (ConnectionError, RuntimeError, ValueError, TimeoutError) as error:
            where = f" at address {self.address!r}" if self.address else ""
            raise SweepError(f"cannot start Ray{where}: {describe(error)}") from None
        return True

    def run(
        self, units: Sequence[Unit], status: SweepStatus, listener: SweepListener
    ) -> list[Outcome]:
        """Run every unit as a task (inside ``session``); outcomes are recorded as they come."""
        ray = import_ray()
        task = ray.remote(num_cpus=1, max_retries=0)(train_unit)
        pending: dict[Any, Unit] = {}
        outcomes: list[Outcome] = []
        try:
            for unit in units:
                ref = task.remote(unit.cell.config, unit.seed, str(unit.run_dir.resolve()), 1)
                pending[ref] = unit
                status.set(unit.cell.name, unit.seed, "running", save=False)
            status.save()
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    unit = pending.pop(ref)
                    outcomes.append(_report(self._outcome(ray, ref, unit), status, listener))
        except KeyboardInterrupt:
            for ref in pending:
                ray.cancel(ref, force=True)
            raise
        return outcomes

    @staticmethod
    def _outcome(ray: Any, ref: Any, unit: Unit) -> Outcome:
        try:
            outcome = ray.get(ref)
        except ray.exceptions.RayError as error:  # the worker died, or the task was lost
            cause = getattr(error, "cause", None)  # RayTaskError: what the task raised
            return Outcome(unit.cell.name, unit.seed, "failed", describe(cause or error))
        return dataclasses.replace(outcome, cell=unit.cell.name)


# -- the summary --------------------------------------------------------------------------------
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
        policy_reward: reward of one episode of the final deterministic policy.
    """

    seed: int
    status: str
    run_dir: str
    error: str | None = None
    episodes_done: int = 0
    crossed: bool | None = None
    first_crossing: int | None = None
    final_reward: float | None = None
    policy_reward: float | None = None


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
    def final_reward(self) -> float | None:
        """Median over finished seeds of the mean reward of their last episodes."""
        return _median(s.final_reward for s in self.finished)

    @property
    def policy_reward(self) -> float | None:
        """Median over finished seeds of their deterministic policy's reward."""
        return _median(s.policy_reward for s in self.finished)

    def row(self) -> dict[str, Any]:
        """The cell's line of summary.csv (grid values under their dotted keys)."""
        return {
            "cell": self.name,
            **{key: toml_literal(value) for key, value in self.values.items()},
            "seeds": len(self.seeds),
            "finished": len(self.finished),
            "failed": len(self.failed),
            "crossing_rate": self.crossing_rate,
            "median_first_crossing_episode": self.median_first_crossing,
            "final_reward": self.final_reward,
            "policy_reward": self.policy_reward,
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


def training_numbers(run_dir: Path) -> dict[str, Any]:
    """Episodes done, crossing, first crossing and final reward from a run's metrics.csv."""
    metrics = Path(run_dir) / "metrics.csv"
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
    }


def evaluate_policies(config: Config, run_dirs: Sequence[Path]) -> list[float]:
    """One deterministic episode of each run's policy.json, all in one batch.

    The episode starts where training started, as the first episode of ``proleg evaluate``
    does, so each value equals that command's policy reward.
    """
    from proleg.control import GaussianPolicy, NeuralFeedback
    from proleg.control.policy_file import load_policy
    from proleg.world.episode import EpisodeRunner

    files = [load_policy(Path(d) / "policy.json") for d in run_dirs]
    runner = EpisodeRunner(config, batch_size=len(files))
    weights = np.stack([f.weights for f in files])
    policy = GaussianPolicy(weights, files[0].policy, None, deterministic=True)
    controller = runner.controller(NeuralFeedback(policy), files[0].controller)
    results, _ = runner.run(controller)
    return [r.reward for r in results]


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
    if evaluate and done:
        try:
            values = evaluate_policies(cell.config, [u.run_dir for u in done])
            rewards = {u.seed: value for u, value in zip(done, values, strict=True)}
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
                **numbers[unit.seed],
            )
        )
    return CellSummary(cell.name, cell.values, seeds)


def write_summary(out: Path, cells: Sequence[CellSummary]) -> None:
    """Write summary.csv (one row per cell) and summary.json (every seed too)."""
    import csv

    rows = [cell.row() for cell in cells]
    fields = list(dict.fromkeys(key for row in rows for key in row))
    with open(Path(out) / "summary.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fields, lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
    document = {"final_episodes": FINAL_EPISODES, "cells": [cell.as_dict() for cell in cells]}
    (Path(out) / "summary.json").write_text(json.dumps(document, indent=1, default=_plain) + "\n")


def _plain(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, tuple):
        return list(value)
    raise TypeError(f"not JSON serialisable: {value!r}")


# -- running a sweep ----------------------------------------------------------------------------
@dataclass(frozen=True)
class SweepResult:
    """What ``run_sweep`` did.

    Attributes:
        out: the output folder.
        backend: the backend that ran.
        outcomes: one per (cell, seed), in the order they finished ("skipped" first).
        cells: the summary of every cell.
    """

    out: Path
    backend: str
    outcomes: list[Outcome]
    cells: list[CellSummary]

    @property
    def failed(self) -> list[Outcome]:
        """The runs that failed in this invocation."""
        return [o for o in self.outcomes if o.status == "failed"]


def prepare(sweep: Sweep, out: Path) -> list[tuple[Unit, str]]:
    """Every unit with its folder's state, checked before anything is written.

    Raises:
        SweepError: a folder holds a run of another configuration.
    """
    return [(unit, check_folder(unit, sweep.path)) for unit in sweep.units(out)]


def _write_plan(sweep: Sweep, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    copy = out / "sweep.toml"
    if not copy.exists() or not copy.samefile(sweep.path):
        copy.write_text(sweep.path.read_text())
    cells = {c.name: {"values": c.values, "overrides": list(c.overrides)} for c in sweep.cells}
    write_json(out / "cells.json", cells)


def choose_backend(
    sweep: Sweep,
    backend: str | None,
    address: str | None,
    nthread: int | None = None,
    ray_init: dict | None = None,
) -> LocalBackend | RayBackend:
    """The backend asked for (argument, else the sweep file's), checked.

    Raises:
        SweepError: unknown backend, --address without the ray backend, Ray not installed.
    """
    name = backend or sweep.backend
    if name not in BACKENDS:
        raise SweepError(f"backend must be one of {', '.join(BACKENDS)}, got {name!r}")
    if name == "local":
        if address:
            raise SweepError("--address joins a Ray cluster: it needs --backend ray")
        if sweep.address and backend is None:
            raise SweepError(
                f'{sweep.path}: sweep.address joins a Ray cluster: it needs backend = "ray"'
            )
        return LocalBackend(nthread)
    address = address if address is not None else sweep.address
    import_ray()
    return RayBackend(address, ray_init)


def run_sweep(
    sweep: Sweep,
    out: str | Path | None = None,
    backend: str | None = None,
    address: str | None = None,
    listener: SweepListener | None = None,
    evaluate: bool = True,
    nthread: int | None = None,
    ray_init: dict | None = None,
) -> SweepResult:
    """Run (or continue) a sweep and write its summary.

    Args:
        sweep: from ``load_sweep``.
        out: the output folder (default ``runs/sweeps/<name>``).
        backend: "local" or "ray" (default: the sweep file's).
        address: Ray cluster address (default: the sweep file's; None starts a local one).
        listener: the progress display.
        evaluate: run each finished seed's deterministic policy for the summary.
        nthread: simulation threads of the local backend.
        ray_init: more ``ray.init`` arguments.

    Returns:
        The outcomes and the summary; failed runs are in both, not raised.

    Raises:
        SweepError: the backend cannot run, or a folder holds another configuration's run.
        KeyboardInterrupt: after sweep.json marks the unfinished runs interrupted.
    """
    listener = listener or SweepListener()
    runner = choose_backend(sweep, backend, address, nthread, ray_init)
    out = Path(out) if out is not None else sweep.default_out()
    plan = prepare(sweep, out)
    todo = [unit for unit, state in plan if state != "finished"]
    outcomes = [Outcome(u.cell.name, u.seed, "skipped") for u, s in plan if s == "finished"]
    with runner.session() if todo else contextlib.nullcontext():
        _write_plan(sweep, out)
        status = SweepStatus(out, sweep, runner.name)
        for outcome in outcomes:
            status.record(outcome, save=False)
        status.save()
        listener.begin(len(plan), len(plan) - len(todo))
        try:
            outcomes += runner.run(todo, status, listener)
        except KeyboardInterrupt:
            status.interrupted()
            raise
    units = [unit for unit, _ in plan]
    cells = [
        summarise_cell(
            cell,
            [u for u in units if u.cell.name == cell.name],
            status,
            evaluate,
            listener.warn,
        )
        for cell in sweep.cells
    ]
    write_summary(out, cells)
    return SweepResult(out, runner.name, outcomes, cells)
