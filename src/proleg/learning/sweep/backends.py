"""The backends that run a sweep's (cell, seed) pairs: ``local`` and ``ray``."""

from __future__ import annotations

import contextlib
import dataclasses
import os
import socket
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from proleg.learning.sweep.run_state import folder_state, start_episode
from proleg.learning.sweep.status import SweepListener, SweepStatus
from proleg.learning.sweep.sweep_file import SweepError, Unit
from proleg.learning.sweep.training import Outcome, describe, train_batch, train_unit

RAY_HINT = 'the ray backend needs Ray: pip install "proleg[ray]"'
#: Seconds the Ray tasks of an interrupted sweep get to save their state before being killed.
CANCEL_GRACE_S = 10.0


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


#: Seconds ``probe_address`` waits for a cluster's port to answer.
PROBE_TIMEOUT_S = 3.0


def probe_address(address: str, timeout_s: float = PROBE_TIMEOUT_S) -> None:
    """Check that something listens at a Ray address, before ``ray.init`` waits minutes on it.

    ``HOST:PORT`` and ``ray://HOST:PORT`` are probed with one TCP connection; ``auto``,
    ``local`` and addresses without a port are left to Ray (they fail fast there).

    Raises:
        SweepError: nothing answers at the address within ``timeout_s``.
    """
    target = address.removeprefix("ray://")
    host, sep, port_text = target.rpartition(":")
    if not sep or not port_text.isdigit() or not host:
        return
    host = host.strip("[]")
    try:
        with socket.create_connection((host, int(port_text)), timeout=timeout_s):
            pass
    except TimeoutError:
        raise SweepError(
            f"cannot reach a Ray cluster at {address}: no answer within {timeout_s:g} s "
            "(is `ray start --head` running there, and the port open?)"
        ) from None
    except OSError as error:
        reason = error.strerror or type(error).__name__
        raise SweepError(
            f"cannot reach a Ray cluster at {address}: {reason} "
            "(is `ray start --head` running there?)"
        ) from None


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
            probe_address(self.address)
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
            self._cancel(ray, list(pending))
            raise
        return outcomes

    def _cancel(self, ray: Any, refs: list[Any]) -> None:
        """Stop running tasks as Ctrl-C stops a local run, then kill what still runs.

        ``ray.cancel(force=False)`` raises KeyboardInterrupt inside each task, whose trainer
        then saves the state of its last update and marks its run interrupted; tasks that
        do not end within ``CANCEL_GRACE_S`` are killed (their periodic checkpoints stay).
        """
        for ref in refs:
            ray.cancel(ref, force=False)
        _, still = ray.wait(refs, num_returns=len(refs), timeout=CANCEL_GRACE_S)
        for ref in still:
            ray.cancel(ref, force=True)

    @staticmethod
    def _outcome(ray: Any, ref: Any, unit: Unit) -> Outcome:
        try:
            outcome = ray.get(ref)
        except ray.exceptions.RayError as error:  # the worker died, or the task was lost
            cause = getattr(error, "cause", None)  # RayTaskError: what the task raised
            return Outcome(unit.cell.name, unit.seed, "failed", describe(cause or error))
        return dataclasses.replace(outcome, cell=unit.cell.name)
