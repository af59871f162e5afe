"""The sweep file: its tables and keys, its cells and their names, and ``load_sweep``."""

from __future__ import annotations

import dataclasses
import itertools
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import tomli_w

from proleg.config import (
    DEFAULT_SCENARIO,
    MAX_SEEDS,
    Config,
    ConfigError,
    TooManySeeds,
    did_you_mean,
    load_config,
    read_toml,
    scenario_path,
)
from proleg.config import parse_seeds as parse_seed_list

#: Keys of the ``[sweep]`` table.
SWEEP_KEYS = ("name", "scenario", "seeds", "backend", "address")
#: Tables of a sweep file.
TABLES = ("sweep", "set", "grid", "cells")
BACKENDS = ("local", "ray")
#: Where sweeps go unless ``--out``: ``runs/sweeps/<name>``.
DEFAULT_ROOT = Path("runs") / "sweeps"
#: The longest cell name built from values; longer ones fall back to ``cell_NN``.
MAX_NAME_LENGTH = 120

_SAFE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._=,+-]*$")
_UNSAFE = re.compile(r"[^A-Za-z0-9._+-]")


class SweepError(ConfigError):
    """A sweep that cannot run as asked; the message names the key and file."""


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
        cells: the cartesian product of the grid (one cell for an empty grid), for each
            named cell of ``[cells]`` if the file has that table (``NAME,grid-values``).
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
    try:
        seeds = parse_seed_list(value)
    except TooManySeeds:
        raise SweepError(f"{source}: at most {MAX_SEEDS} seeds, got {_count(value)}") from None
    except ConfigError:
        raise SweepError(f"{message}, got {value!r}") from None
    return tuple(seeds)


def _count(value: Any) -> str:
    """How many seeds ``value`` names, for the message (a range's length is its width)."""
    if isinstance(value, list):
        return str(len(value))
    return "more" if isinstance(value, str) else "1"


def _read_file(path: Path) -> dict[str, Any]:
    try:
        return read_toml(path, "sweep file")
    except ConfigError as error:
        raise SweepError(str(error)) from None


def _unknown(key: str, known: Sequence[str], what: str, source: str) -> SweepError:
    return SweepError(f"{source}: unknown {what} '{key}'{did_you_mean(key, known)}")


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


#: The ``[sweep]`` keys that say what to train (``name``, ``backend`` and ``address`` only
#: say where and how).
WHAT_KEYS = ("scenario", "seeds")


def _refuse_empty(data: dict[str, Any], header: dict[str, Any], path: Path) -> None:
    """Refuse a sweep file that says nothing about what to train.

    An empty file, or a ``[sweep]`` table with nothing but ``name``, ``backend`` or
    ``address``, would run one seed of the default configuration (1000 episodes): surely
    a file saved too early, or the wrong file.
    """
    if (
        data.get("set")
        or data.get("grid")
        or data.get("cells")
        or any(k in header for k in WHAT_KEYS)
    ):
        return
    raise SweepError(
        f"{path}: an empty sweep (no [grid] or [set] values and no sweep.scenario or "
        "sweep.seeds): it would train one seed of the default configuration; say what to "
        "train (see docs/sweeps.md)"
    )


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


def _named_cells(data: dict[str, Any], path: Path, fixed: dict[str, Any], grid: dict) -> dict:
    """``[cells.NAME]`` tables: NAME -> its dotted keys (``{"": {}}`` without the table).

    Each named cell is a set of values that belong together (e.g. a learner and its step
    sizes), where a grid would cross them with every other.
    """
    if "cells" not in data:
        return {"": {}}
    named: dict[str, dict[str, Any]] = {}
    for name, table in data["cells"].items():
        if not isinstance(table, dict):
            raise SweepError(f"{path}: [cells] '{name}' must be a table ([cells.{name}])")
        if not _SAFE_NAME.match(name) or len(name) > MAX_NAME_LENGTH:
            raise SweepError(
                f"{path}: [cells.{name}]: a cell name must be a folder name "
                "(letters, digits, . _ = , + -)"
            )
        values = _flatten(table)
        for key in values:
            _check_key(key, f"cells.{name}", str(path))
            if key in fixed or key in grid:
                where = "[set]" if key in fixed else "[grid]"
                raise SweepError(f"{path}: '{key}' is in both [cells.{name}] and {where}")
        named[name] = values
    if not named:
        raise SweepError(f"{path}: [cells] names no cell (add [cells.NAME] tables)")
    return named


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
    """Stable, filesystem-safe names of the cells (see the package docstring)."""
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
    _refuse_empty(data, header, path)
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
    for prefix, own in _named_cells(data, path, fixed, grid).items():
        for grid_name, combo in zip(cell_names(keys, combos), combos, strict=True):
            cell_name = (
                prefix
                if prefix and not keys
                else (f"{prefix},{grid_name}" if prefix else grid_name)
            )
            sources = {f"{k}={toml_literal(v)}": ("set", k, v) for k, v in fixed.items()}
            sources.update(
                {f"{k}={toml_literal(v)}": (f"cells.{prefix}", k, v) for k, v in own.items()}
            )
            sources.update(
                {f"{k}={toml_literal(v)}": ("grid", k, v) for k, v in zip(keys, combo, strict=True)}
            )
            config = _cell_config(path, scenario, cell_name, sources)
            values = {**own, **dict(zip(keys, combo, strict=True))}
            cells.append(Cell(cell_name, values, tuple(sources), config))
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


@dataclass(frozen=True)
class Unit:
    """One (cell, seed) of a sweep and its run folder."""

    cell: Cell
    seed: int
    run_dir: Path
