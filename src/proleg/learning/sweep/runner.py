"""Running a sweep: the backend, the plan, the runs and the summary."""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from pathlib import Path

from proleg.formats.atomic_write import write_text_atomically
from proleg.learning.run_folder import LOCK_NAME, RunLock, write_json
from proleg.learning.sweep.backends import LocalBackend, RayBackend, import_ray
from proleg.learning.sweep.run_state import check_folder
from proleg.learning.sweep.status import SweepListener, SweepStatus
from proleg.learning.sweep.summary import CellSummary, summarise_cell, write_summary
from proleg.learning.sweep.sweep_file import BACKENDS, Sweep, SweepError, Unit
from proleg.learning.sweep.training import Outcome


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
        write_text_atomically(copy, sweep.path.read_text())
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
        RunFolderLocked: another process runs a sweep into ``out``.
        KeyboardInterrupt: after sweep.json marks the unfinished runs interrupted.
    """
    listener = listener or SweepListener()
    runner = choose_backend(sweep, backend, address, nthread, ray_init)
    out = Path(out) if out is not None else sweep.default_out()
    existed = out.exists()
    try:
        with RunLock(out):  # one sweep process per output folder
            return _run_locked(sweep, out, runner, listener, evaluate)
    except (SweepError, OSError):
        if not existed:  # a sweep that never started leaves no folder behind
            (out / LOCK_NAME).unlink(missing_ok=True)
            with contextlib.suppress(OSError):
                out.rmdir()
        raise


def _run_locked(
    sweep: Sweep,
    out: Path,
    runner: LocalBackend | RayBackend,
    listener: SweepListener,
    evaluate: bool,
) -> SweepResult:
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
