"""A population's episodes in worker processes or Ray actors: past the GIL (issue 29).

Lanes (``EpisodeRunner.run_lanes``) step the candidates of an update on threads of one
process: their physics runs in parallel (``mujoco.batch.Batch.step`` releases the GIL),
their Python (controller, task) one lane at a time, which caps one run at about 1 / f
cores for a GIL-held share f of a control step (``benchmarks/bench_gil_share.py``,
docs/performance.md). A ``PopulationPool`` instead cuts the update's worlds into one
contiguous chunk per worker, each a process of its own (``"processes"``) or a Ray actor
(``"ray"``, which can also spread them over a cluster, as Mania et al. ran ARS), each
chunk on a one-thread batch there. A world's bits do not depend on the batch it is in, so
the results are those of the lanes, to the last bit (``tests/test_population_workers.py``).

Chosen by ``training.population_backend`` (``"lanes"`` by default) and
``training.population_workers`` (0: one per core).
"""

from __future__ import annotations

import os
import signal
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from typing import Any

import numpy as np

from proleg.config import Config
from proleg.control import Controller, GaussianPolicy, NeuralFeedback
from proleg.control.imu import imu_generators
from proleg.world.episode import EpisodeRunner, lane_slices
from proleg.world.reward import EpisodeResult
from proleg.world.simulation import SimulationDiverged

#: The hint for ``"ray"`` where Ray is not installed.
RAY_HINT = 'training.population_backend = "ray" needs Ray: pip install "proleg[ray]"'


class PopulationWorker:
    """One worker's side: the runners of its chunks (kept, one per seeds) and their episodes.

    Args:
        config: the run's resolved configuration.
    """

    def __init__(self, config: Config) -> None:
        self.config = config
        self._runners: dict[tuple[int, ...], EpisodeRunner] = {}

    def episodes(
        self,
        weights: np.ndarray,
        seeds: Sequence[int],
        numbers: Sequence[int],
        flat_speed_m_per_s: float,
        start_shift_m: np.ndarray | None = None,
    ) -> list[EpisodeResult] | None:
        """One deterministic episode of each candidate, on a one-thread batch of them.

        Args:
            weights: the candidates' weights, (n, I', J).
            seeds: each candidate's seed (its IMU noise and error messages), (n,).
            numbers: each candidate's episode number of its run (its IMU noise), (n,).
            flat_speed_m_per_s: v0 of eq. 10.
            start_shift_m: each candidate's start shift along x, (n,), or None.

        Returns:
            One result per candidate, or None where a world diverged (the trainer then
            runs the update one world at a time, as after lanes that diverged).
        """
        key = tuple(int(s) for s in seeds)
        runner = self._runners.get(key)
        if runner is None:
            runner = self._runners[key] = EpisodeRunner(self.config, len(key), 1, list(key))
        policy = GaussianPolicy(np.asarray(weights), self.config.policy, deterministic=True)
        controller = runner.controller(NeuralFeedback(policy))
        reseed_imu(controller, key, numbers)
        try:
            return runner.run(
                controller, flat_speed_m_per_s=flat_speed_m_per_s, start_shift_m=start_shift_m
            )[0]
        except SimulationDiverged:
            return None


def reseed_imu(controller: Controller, seeds: Sequence[int], episodes: Sequence[int]) -> None:
    """World b's IMU noise for episode ``episodes[b]`` of seed ``seeds[b]`` (if any).

    As the trainer's: the noise of an episode depends on its seed and number only.
    """
    if controller.imu is not None:
        controller.imu.reseed(
            [imu_generators([s], e)[0] for s, e in zip(seeds, episodes, strict=True)]
        )


_WORKER: PopulationWorker | None = None


def _start_process(config: Config) -> None:
    """A worker process's initialiser: its ``PopulationWorker``; Ctrl-C is the parent's."""
    global _WORKER
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent stops the pool, not the keys
    _WORKER = PopulationWorker(config)


def _process_episodes(
    weights: np.ndarray,
    seeds: list[int],
    numbers: list[int],
    flat_speed_m_per_s: float,
    start_shift_m: np.ndarray | None,
) -> list[EpisodeResult] | None:
    assert _WORKER is not None, "a PopulationPool process starts with _start_process"
    return _WORKER.episodes(weights, seeds, numbers, flat_speed_m_per_s, start_shift_m)


class PopulationPool:
    """Worker processes or Ray actors that run a population's episodes, chunk by chunk.

    Args:
        config: the run's resolved configuration.
        backend: ``"processes"`` or ``"ray"``.
        workers: how many (0: one per core of this machine).

    Raises:
        ValueError: an unknown backend, or ``"ray"`` without Ray installed.
    """

    def __init__(self, config: Config, backend: str, workers: int = 0) -> None:
        self.backend = backend
        self.workers = int(workers) or (os.cpu_count() or 1)
        self._executor: ProcessPoolExecutor | None = None
        self._actors: list[Any] = []
        if backend == "processes":
            self._executor = ProcessPoolExecutor(
                self.workers,
                mp_context=get_context("spawn"),  # no fork of a process with threads
                initializer=_start_process,
                initargs=(config,),
            )
        elif backend == "ray":
            try:
                import ray
            except ImportError:
                raise ValueError(RAY_HINT) from None
            if not ray.is_initialized():
                ray.init(logging_level="WARNING")  # RAY_ADDRESS, or a local instance
            actor = ray.remote(num_cpus=1)(PopulationWorker)
            self._actors = [actor.remote(config) for _ in range(self.workers)]
        else:
            raise ValueError(f"no population pool for backend {backend!r}")

    def run(
        self,
        weights: np.ndarray,
        seeds: Sequence[int],
        numbers: Sequence[int],
        flat_speed_m_per_s: float,
        start_shift_m: np.ndarray | None = None,
    ) -> list[EpisodeResult] | None:
        """Each candidate's episode, in the order given; None if a world diverged.

        Args:
            weights: the candidates' weights, (B, I', J).
            seeds: each candidate's seed, (B,).
            numbers: each candidate's episode number of its run, (B,).
            flat_speed_m_per_s: v0 of eq. 10.
            start_shift_m: each candidate's start shift along x, (B,), or None.
        """
        chunks = lane_slices(len(weights), self.workers)
        work = [
            (
                np.ascontiguousarray(weights[rows]),
                list(seeds[rows]),
                list(numbers[rows]),
                None if start_shift_m is None else np.asarray(start_shift_m)[rows],
            )
            for rows in chunks
        ]
        if self._executor is not None:
            futures = [
                self._executor.submit(_process_episodes, w, s, n, flat_speed_m_per_s, x)
                for w, s, n, x in work
            ]
            try:
                parts = [future.result() for future in futures]
            except BaseException:  # Ctrl-C while waiting: drop what has not started
                for future in futures:
                    future.cancel()
                raise
        else:
            import ray

            refs = [
                actor.episodes.remote(w, s, n, flat_speed_m_per_s, x)
                for actor, (w, s, n, x) in zip(self._actors, work, strict=False)
            ]
            parts = ray.get(refs)
        if any(part is None for part in parts):
            return None
        return [result for part in parts for result in part]

    def close(self) -> None:
        """Stop the workers (safe to call twice)."""
        if self._executor is not None:
            self._executor.shutdown(wait=True, cancel_futures=True)
            self._executor = None
        if self._actors:
            import ray

            for actor in self._actors:
                ray.kill(actor)
            self._actors = []
