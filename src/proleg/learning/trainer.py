"""The paper's episodic training (Section IV), for one seed or many in lockstep.

Each episode runs the stochastic policy for a fixed number of control steps, accumulating
eq. 9's eligibility; at its end the reward of eq. 10 updates the weights. B seeds train as
B independent learners stepped together through one batched runner (one world each, on
``mujoco.batch.Batch``); each seed's run folder is bit-identical to the one a single-seed
run writes.
"""

from __future__ import annotations

import contextlib
import dataclasses
import signal
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from proleg.config import Config, dumps
from proleg.control import (
    Controller,
    GaussianPolicy,
    NeuralFeedback,
)
from proleg.control.imu import imu_generators
from proleg.formats.atomic_write import write_text_atomically
from proleg.formats.policy_file import PolicyFile, PolicyFileError, load_policy, save_policy
from proleg.learners.interface import Learner, SeedState, make_learner
from proleg.learning.checkpoint import (
    Checkpoint,
    CheckpointError,
    list_checkpoints,
    load_checkpoint,
    save_checkpoint,
)
from proleg.learning.population_workers import PopulationPool
from proleg.learning.run_folder import (
    MetricsLog,
    RunFolder,
    RunLock,
    read_metrics,
    versions,
)
from proleg.learning.watch import WatchCallback, round_view
from proleg.world.episode import EpisodeRunner, flat_speed
from proleg.world.reward import EpisodeResult
from proleg.world.simulation import SimulationDiverged


@dataclass(frozen=True)
class EpisodeReport:
    """What the progress display is told after each episode.

    Attributes:
        episode: episodes finished (1-based).
        total: episodes of the run.
        results: one result per seed.
        elapsed_s: wall time since this invocation started.
        done_here: episodes run by this invocation.
    """

    episode: int
    total: int
    results: list[EpisodeResult]
    elapsed_s: float
    done_here: int


ProgressCallback = Callable[[EpisodeReport], None]


@contextlib.contextmanager
def _signals_deferred() -> Iterator[None]:
    """Let a second Ctrl-C (or SIGTERM, SIGHUP) not cut short the saving after the first one.

    Only the main thread can set signal handlers; elsewhere (a Ray worker's thread) this
    does nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    signals = [
        signal.SIGINT,
        signal.SIGTERM,
        *([signal.SIGHUP] if hasattr(signal, "SIGHUP") else []),
    ]
    previous = {sig: signal.getsignal(sig) for sig in signals}
    for sig in previous:
        signal.signal(sig, lambda *_: None)
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def resume_point(run_dir: Path, warn: Callable[[str], None] = print) -> Checkpoint | None:
    """The checkpoint a run continues from: the newest that verifies and that metrics.csv covers.

    A checkpoint after episode n is used only if ``metrics.csv`` holds the rows of episodes
    1..n: otherwise the learning curve would have a hole (a deleted or truncated
    metrics.csv); an older checkpoint is taken instead and the lost episodes run again,
    bit-identically. An episode logged twice (a crash, then its rerun) counts once: the
    resume keeps one row per episode (``MetricsLog``). Each checkpoint skipped is
    reported through ``warn``.
    """
    metrics = RunFolder(run_dir).metrics
    try:
        rows = read_metrics(metrics) if metrics.is_file() else []
        episodes = [int(row["episode"]) for row in rows]
    except (ValueError, KeyError, TypeError):
        warn(f"{metrics}: unreadable; its rows are dropped and the episodes run again")
        episodes = []
    logged, covered = set(episodes), 0
    while covered + 1 in logged:  # episodes 1..covered all have a row (repeats count once)
        covered += 1
    for path in reversed(list_checkpoints(run_dir)):
        try:
            checkpoint = load_checkpoint(path)
        except CheckpointError as error:
            warn(f"skipping {error}")
            continue
        if checkpoint.episode > covered:
            have = f"episodes 1-{covered}" if covered else "no episode"
            warn(
                f"skipping {path}: {metrics} holds {have}, not the {checkpoint.episode} "
                "this checkpoint follows"
            )
            continue
        return checkpoint
    return None


def _resume_note(run_dirs: Sequence[Path], start: int, total: int) -> str:
    """Where resumed runs continue from, and how many logged episodes run again."""
    if start == total:
        return f"all {total} episodes are done: nothing to train"
    logged = max((_logged_episodes(d) for d in run_dirs), default=0)
    episodes = f"episode {logged}" if logged == start + 1 else f"episodes {start + 1}-{logged}"
    verb = "runs" if logged == start + 1 else "run"
    if start:  # "it": the checkpoint
        again = f" ({episodes}, logged after it, {verb} again)" if logged > start else ""
        return f"resuming from the checkpoint after episode {start} of {total}{again}"
    again = f" (the logged {episodes} {verb} again)" if logged else ""
    if any(list_checkpoints(d) for d in run_dirs):
        return f"training starts over from episode 0 of {total}{again}"
    return f"no checkpoint yet: training starts from episode 0 of {total}{again}"


def _logged_episodes(run_dir: Path) -> int:
    """The last episode metrics.csv holds (0 if it is missing or unreadable)."""
    try:
        rows = RunFolder(run_dir).read_metrics()
        return max((int(row["episode"]) for row in rows), default=0)
    except (OSError, ValueError, KeyError):
        return 0


def seed_generators(seed: int) -> tuple[np.random.Generator, np.random.Generator]:
    """The (initial weights, exploration noise) generators of one seed."""
    init, noise = np.random.SeedSequence(seed).spawn(2)
    return np.random.default_rng(init), np.random.default_rng(noise)


#: The stream of ``start_shifts_m``, apart from a seed's weight and noise generators.
START_STREAM = 0x5354


def start_shifts_m(spread_m: float, seeds: Sequence[int], first_episode: int) -> np.ndarray:
    """Training over perturbed starts (``training.start_spread_m``): one shift per seed.

    Seed s's shift for the update whose first episode is ``first_episode`` is a uniform
    draw in ± ``spread_m`` from a generator of (s, ``first_episode``) alone, so that a
    resumed run, a lockstep batch and a seed alone draw the same starts, and the weight
    and exploration generators (``seed_generators``) draw what they draw without it.

    Returns:
        The shifts along x, metres, (len(seeds),).
    """
    return np.array(
        [
            np.random.default_rng([int(seed), int(first_episode), START_STREAM]).uniform(
                -spread_m, spread_m
            )
            for seed in seeds
        ]
    )


def warm_start_weights(source: str, random_weights: np.ndarray) -> np.ndarray:
    """``training.initial_policy``'s weights, one copy per seed, in place of the random ones.

    Args:
        source: a policy file, or a run folder (its ``policy.json``).
        random_weights: the random initialisation, (B, I', J): its shape is checked.

    Raises:
        PolicyFileError: the file cannot be read, or its weights are not (I', J).
    """
    path = Path(source)
    if path.is_dir():
        path = RunFolder(path).policy
    weights = load_policy(path).weights
    if weights.shape != random_weights.shape[1:]:
        raise PolicyFileError(
            f"training.initial_policy {source}: weights of shape {weights.shape}, this run's "
            f"policy has {random_weights.shape[1:]} (the same policy.inputs, "
            "policy.use_bias, controller.feedback and robot.n_segments are needed)"
        )
    return np.broadcast_to(weights, random_weights.shape).copy()


class Trainer:
    """Training on one scenario for the seeds of ``run_dirs``: eq. 9, or a population learner.

    One loop drives every learner (``proleg.learners.interface.Learner``): each round it
    asks for the policy of B x ``members`` worlds, runs them side by side in one batch
    (the learner observing every step: eq. 9's eligibility), and tells it the rewards
    (eq. 10). With ``learner.kind = "reinforce"`` (the paper's) a round is one episode per
    seed; with a population learner (``proleg.learners.population``) it is one update, the
    P candidates of every seed, each of them an episode of the run (P rows of
    metrics.csv): the budget and the first crossing count every simulated episode.

    Use ``Trainer.create`` for a new run and ``Trainer.resume`` to continue one.

    Args:
        config: the resolved configuration (its ``training.seed`` is ignored: ``seeds``).
        seeds: one learner per seed.
        run_dirs: one run folder per seed.
        nthread: threads of the batched simulation.
        warm_start: start from ``training.initial_policy`` where it is set (False: a
            resume, whose checkpoints hold the weights).
    """

    def __init__(
        self,
        config: Config,
        seeds: Sequence[int],
        run_dirs: Sequence[Path],
        nthread: int | None = None,
        warm_start: bool = True,
    ) -> None:
        if len(seeds) != len(run_dirs) or not seeds:
            raise ValueError("one run folder per seed is needed")
        if len(set(seeds)) != len(seeds):
            raise ValueError(f"seeds must be distinct, got {list(seeds)}")
        self.config = config
        self.seeds = list(seeds)
        self.run_dirs = [Path(p) for p in run_dirs]
        n_joints, n_modules = config.robot.n_joints, config.robot.n_segments
        generators = [seed_generators(seed) for seed in self.seeds]
        self.noise_rngs = [noise for _, noise in generators]
        n_inputs = config.policy.n_network_inputs(n_modules)  # I per input of policy.inputs
        n_outputs = n_joints * len(config.controller.feedback)  # J per feedback target
        init = GaussianPolicy.random(n_inputs, n_outputs, config.policy, [g for g, _ in generators])
        if warm_start and config.training.initial_policy:  # (a resume has checkpoints)
            init.weights = warm_start_weights(config.training.initial_policy, init.weights)
        self.learner: Learner = make_learner(
            config.learner,
            config.policy,
            init.weights,
            self.noise_rngs,
            config.training.episodes_per_update,
        )
        #: episodes per seed in one round: 1, or the population P
        self.members = self.learner.members
        #: the seed of each world, B x ``members`` (seed-major)
        self.worlds = [seed for seed in self.seeds for _ in range(self.members)]
        self.runner = EpisodeRunner(config, len(self.worlds), nthread, self.worlds)
        self.controller = self.runner.controller(NeuralFeedback(self.learner.policy))
        self.episode = 0
        self._metrics: list[MetricsLog] = []
        self._locks: list[RunLock] = []
        self.boundary: list[Checkpoint] | None = None
        self._saved = 0
        #: per seed, the population episodes whose simulation diverged (counted failures)
        self.diverged = [0] * len(self.seeds)
        #: told about each diverged candidate (the shell prints it as a warning)
        self.warn: Callable[[str], None] = print
        #: told each round's worlds as it starts (``proleg.learning.watch``; train --watch)
        self.watch: WatchCallback | None = None
        self.v0 = flat_speed(
            config.robot, config.physics, config.controller, config.reward.flat_steps
        )
        #: the worker processes or Ray actors of ``training.population_backend``, started
        #: at the first update that needs them
        self._pool: PopulationPool | None = None

    # -- creating and resuming -----------------------------------------------------------------
    @classmethod
    def create(
        cls,
        config: Config,
        seeds: Sequence[int],
        run_dirs: Sequence[Path],
        nthread: int | None = None,
    ) -> Trainer:
        """Start new runs: write each folder's config.toml, run.json and metrics.csv.

        A start that fails or is interrupted before it returns (Ctrl-C while v0 is measured,
        most often) removes what it wrote, and the ``.lock`` of a folder that then holds
        nothing else: the same command can simply be run again.

        Raises:
            RunFolderLocked: another process trains in one of the folders.
            ValueError: a folder holds a run already.
        """
        run_dirs = [Path(d) for d in run_dirs]
        locks = _lock_all(run_dirs)
        written: list[Path] = []
        metrics: list[MetricsLog] = []
        try:
            for run_dir in run_dirs:
                if RunFolder(run_dir).is_run():
                    raise ValueError(
                        f"{run_dir}: already a run folder (use --resume to continue it)"
                    )
            for seed, run_dir in zip(seeds, run_dirs, strict=True):
                seeded = config.replace(training=dataclasses.replace(config.training, seed=seed))
                written.append(RunFolder(run_dir).config)
                write_text_atomically(written[-1], dumps(seeded))
            trainer = cls(config, seeds, run_dirs, nthread)
            for seed, run_dir in zip(trainer.seeds, trainer.run_dirs, strict=True):
                written.append(RunFolder(run_dir).run_json)
                RunFolder(run_dir).write_run_json(
                    {
                        "seed": seed,
                        "status": "running",
                        "episodes_done": 0,
                        "flat_speed_m_per_s": trainer.v0,
                        "versions": versions(),
                        "started": time.strftime("%Y-%m-%dT%H:%M:%S"),
                    },
                )
            for run_dir in trainer.run_dirs:
                written.append(RunFolder(run_dir).metrics)
                metrics.append(MetricsLog(written[-1], keep_episodes=0))
        except BaseException:  # Ctrl-C while v0 is measured included: leave no half folder
            for log in metrics:
                log.close()
            for path in written:
                path.unlink(missing_ok=True)
            for lock in locks:
                lock.release(remove_if_alone=True)
            raise
        trainer._locks = locks
        trainer._metrics = metrics
        return trainer

    @classmethod
    def resume(
        cls,
        run_dirs: Sequence[Path],
        nthread: int | None = None,
        warn: Callable[[str], None] = print,
        episodes: int | None = None,
        note: Callable[[str], None] | None = None,
    ) -> Trainer:
        """Continue runs from their newest usable checkpoints (``resume_point``).

        Metrics after the checkpoint are dropped and those episodes run again, so the
        finished run is bit-identical to one that was never interrupted.

        Args:
            run_dirs: the run folders (seeds of one configuration).
            nthread: threads of the batched simulation.
            warn: told about each checkpoint that is skipped (corrupt, or not covered by
                metrics.csv).
            episodes: a new total number of episodes, to extend finished runs (written into
                each ``config.toml``); with one episode per update the extended run equals
                one trained for that many episodes from the start.
            note: told where the runs continue from (or that they start over).

        Raises:
            RunFolderLocked: another process trains in one of the folders.
            ValueError: a folder is not a run folder, or the folders do not fit together.
        """
        run_dirs = [Path(d) for d in run_dirs]
        locks = _lock_all(run_dirs)
        try:
            trainer = cls._resume(run_dirs, nthread, warn, episodes, note)
        except BaseException:
            for lock in locks:
                lock.release()
            raise
        trainer._locks = locks
        return trainer

    @classmethod
    def _resume(
        cls,
        run_dirs: list[Path],
        nthread: int | None,
        warn: Callable[[str], None],
        episodes: int | None,
        note: Callable[[str], None] | None,
    ) -> Trainer:
        configs = [RunFolder(d).read_config() for d in run_dirs]
        if episodes is not None:
            if episodes < 1:
                raise ValueError(f"training.episodes must be >= 1, got {episodes}")
            configs = [
                c.replace(training=dataclasses.replace(c.training, episodes=episodes))
                for c in configs
            ]
        seeds = [c.training.seed for c in configs]
        base = configs[0]
        for c, d in zip(configs, run_dirs, strict=True):
            if c.replace(training=base.training) != base.replace(training=base.training):
                raise ValueError(f"{d}: its configuration differs from {run_dirs[0]}'s")
        checkpoints = []
        for d in run_dirs:
            RunFolder(d).read_run_json()
            checkpoints.append(resume_point(d, warn))
        done = {c.episode if c else 0 for c in checkpoints}
        if len(done) != 1:
            raise ValueError("runs resumed together must stop at the same episode")
        start = done.pop()
        if start > base.training.episodes:
            raise ValueError(
                f"{run_dirs[0]}: {start} episodes are done already, more than "
                f"training.episodes = {base.training.episodes}"
            )
        if episodes is not None:
            for c, d in zip(configs, run_dirs, strict=True):
                RunFolder(d).write_config(dumps(c))
        trainer = cls(base, seeds, run_dirs, nthread, warm_start=False)
        if start:
            trainer._restore(checkpoints)
        trainer.episode = start
        message = _resume_note(run_dirs, start, base.training.episodes)  # before the cut
        trainer._metrics = [MetricsLog(RunFolder(d).metrics, keep_episodes=start) for d in run_dirs]
        if note is not None:
            note(message)
        return trainer

    def _restore(self, checkpoints: Sequence[Checkpoint]) -> None:
        """Weights, learner, generators and σ of every seed from its checkpoint."""
        self.learner.load_seed_states(
            [SeedState(c.weights, c.learner, c.exploration_std) for c in checkpoints]
        )
        for rng, c in zip(self.noise_rngs, checkpoints, strict=True):
            rng.bit_generator.state = c.rng_state

    # -- training ------------------------------------------------------------------------------
    def _snapshot(self) -> list[Checkpoint]:
        """Each seed's state now, copied; taken between updates only."""
        snapshot = []
        for b, rng in enumerate(self.noise_rngs):
            state = self.learner.seed_state(b)
            snapshot.append(
                Checkpoint(
                    episode=self.episode,
                    weights=state.weights,
                    learner=state.learner,
                    rng_state=rng.bit_generator.state,
                    exploration_std=state.exploration_std,
                )
            )
        return snapshot

    def _save(self, snapshot: list[Checkpoint]) -> None:
        for run_dir, checkpoint in zip(self.run_dirs, snapshot, strict=True):
            save_checkpoint(run_dir, checkpoint)

    def _status(self, status: str, episodes_done: int | None = None) -> None:
        done = self.episode if episodes_done is None else episodes_done
        for b, run_dir in enumerate(self.run_dirs):
            document = RunFolder(run_dir).read_run_json()
            document.update(status=status, episodes_done=done)
            if self.diverged[b]:
                document["diverged_episodes"] = (
                    document.get("diverged_episodes", 0) + (self.diverged[b])
                )
            RunFolder(run_dir).write_run_json(document)
        self.diverged = [0] * len(self.seeds)

    def final_weights(self) -> np.ndarray:
        """Each seed's trained weights w, (B, I', J): a population learner's mean θ."""
        return self.learner.weights

    def _save_policies(self) -> None:
        weights = self.final_weights()
        for b, (seed, run_dir) in enumerate(zip(self.seeds, self.run_dirs, strict=True)):
            save_policy(
                RunFolder(run_dir).policy,
                PolicyFile(
                    weights[b],
                    self.config.policy,
                    self.config.controller,
                    {"scenario": self.config.scenario.name, "seed": seed, "episodes": self.episode},
                ),
            )

    def train(self, progress: ProgressCallback | None = None) -> int:
        """Run the remaining episodes; Ctrl-C stops after saving the last finished update.

        A KeyboardInterrupt (Ctrl-C, or SIGTERM turned into one by the shell) may come at
        any moment, in the middle of an episode too: what is saved then is the state right
        after the last update (weights, learner, generators), kept in memory at each
        update, so that ``resume`` continues exactly as if nothing had happened. The
        episodes since that update (at most ``training.episodes_per_update``) run again.

        Returns:
            Episodes finished in total.

        Raises:
            KeyboardInterrupt: after the state of the last update has been checkpointed
                and run.json says "interrupted" with the episodes saved.
        """
        total = self.config.training.episodes
        every = self.config.training.checkpoint_every
        started, start_episode = time.perf_counter(), self.episode
        self._saved = self.episode
        self.boundary = self._snapshot()
        self._status("running")  # a resumed run too: run.json says what happens now
        try:
            while self.episode < total:
                before = self.episode
                episodes = self._round()
                if self.learner.between_updates:  # an update: a state to resume from
                    self.boundary = self._snapshot()
                    if self.episode // every > before // every or self.episode == total:
                        self._save(self.boundary)
                        self._saved = self.episode
                        self._status("running")  # run.json: the checkpoint, for a kill -9
                if progress is not None:  # one report per episode, as metrics.csv has them
                    elapsed_s = time.perf_counter() - started
                    for k, results in enumerate(episodes, start=before + 1):
                        done_here = k - start_episode
                        progress(EpisodeReport(k, total, results, elapsed_s, done_here))
        except KeyboardInterrupt:
            with _signals_deferred():
                boundary = self.boundary
                if boundary[0].episode not in (self._saved, 0):
                    self._save(boundary)
                self._status("interrupted", boundary[0].episode)
                self.close()
            raise
        except Exception:
            self._status("failed", self._saved)  # what a resume starts from
            self.close()
            raise
        self._save_policies()
        self._status("finished")
        self.close()
        return self.episode

    def _round(self) -> list[list[EpisodeResult]]:
        """One round of the learner: ask, run its episodes (observed), tell; the metrics.

        The ``members`` episodes of every seed run side by side in one batch; episode k of
        the round is episode ``episode + k + 1`` of the run.

        Returns:
            Per episode of the round, the result of every seed: what the progress display
            is told.
        """
        seeds, members = len(self.seeds), self.members
        tick = time.perf_counter()
        policy = self.learner.ask()
        if self.watch is not None:  # a display reads the round's poses; it writes nothing
            self.watch(round_view(self))
        numbers = [self.episode + k + 1 for _ in self.seeds for k in range(members)]
        spread_m = self.config.training.start_spread_m
        shifts = None
        if spread_m:  # training over perturbed starts: one world per seed and update
            shifts = np.repeat(start_shifts_m(spread_m, self.seeds, self.episode + 1), members)
        results = self._run(policy, numbers, shifts)
        reward = np.array([r.reward for r in results]).reshape(seeds, members)
        std_used = self.learner.exploration_std
        final = self.episode + members >= self.config.training.episodes
        self.learner.tell(reward, final)
        wall_s = (time.perf_counter() - tick) / members
        for b, log in enumerate(self._metrics):
            for k in range(members):
                self._log(log, self.episode + k + 1, wall_s, results[b * members + k], std_used[b])
        self.episode += members
        return [[results[b * members + k] for b in range(seeds)] for k in range(members)]

    def _run(
        self,
        policy: GaussianPolicy,
        numbers: Sequence[int],
        start_shift_m: np.ndarray | None = None,
    ) -> list[EpisodeResult]:
        """The round's episodes, world b's the run's episode ``numbers[b]``.

        World b starts shifted along x by ``start_shift_m[b]`` (None: the nominal start).

        A learner that observes the steps (eq. 9's eligibility) runs on the one batched
        controller of its stochastic policy, and a diverged world fails the run. The
        deterministic candidates of the others run in lanes, and after a divergence one
        world at a time (``_one_by_one``).
        """
        if self.learner.observes_steps:
            self._reseed_imu(self.controller, self.worlds, numbers)
            results, _ = self.runner.run(
                self.controller,
                flat_speed_m_per_s=self.v0,
                on_step=self.learner.observe_step,
                start_shift_m=start_shift_m,
            )
            return results

        backend = self.config.training.population_backend
        if backend != "lanes":  # past the GIL: worker processes or Ray actors, same bits
            if self._pool is None:
                workers = self.config.training.population_workers
                self._pool = PopulationPool(self.config, backend, workers)
            pooled = self._pool.run(policy.weights, self.worlds, numbers, self.v0, start_shift_m)
            return self._one_by_one(policy.weights, start_shift_m) if pooled is None else pooled

        def build(lane: EpisodeRunner, rows: slice) -> Controller:
            lane_policy = GaussianPolicy(
                policy.weights[rows], self.config.policy, deterministic=True
            )
            controller = lane.controller(NeuralFeedback(lane_policy))
            self._reseed_imu(controller, self.worlds[rows], numbers[rows])
            return controller

        try:  # the lanes of the batch step concurrently, one per thread
            return self.runner.run_lanes(
                build, flat_speed_m_per_s=self.v0, start_shift_m=start_shift_m
            )
        except SimulationDiverged:
            return self._one_by_one(policy.weights, start_shift_m)

    def _one_by_one(
        self, weights: np.ndarray, start_shift_m: np.ndarray | None = None
    ) -> list[EpisodeResult]:
        """The population's episodes one world at a time, after the batch diverged.

        A world alone gives the bits it gives in a batch (``tests/test_episode.py``), so
        the candidates that do not diverge keep their results; each one that does is that
        candidate's failure: reward 0 (eq. 10 of a robot that did not move or touch),
        counted in run.json's ``diverged_episodes`` and reported through ``warn``.
        """
        results = []
        members = self.members
        for index, row in enumerate(weights):
            seed = self.seeds[index // members]
            runner = EpisodeRunner(self.config, 1, 1, [seed])
            policy = GaussianPolicy(row[None], self.config.policy, deterministic=True)
            controller = runner.controller(NeuralFeedback(policy))
            self._reseed_imu(controller, [seed], [self.episode + index % members + 1])
            try:
                shift = None if start_shift_m is None else start_shift_m[index : index + 1]
                results.extend(
                    runner.run(controller, flat_speed_m_per_s=self.v0, start_shift_m=shift)[0]
                )
            except SimulationDiverged as error:
                self.diverged[index // members] += 1
                self.warn(
                    f"seed {seed}, candidate {index % members + 1} of episode "
                    f"{self.episode + index % members + 1}: {error}; counted as a failure "
                    "(reward 0)"
                )
                failure = EpisodeResult(
                    0.0, 0.0, 0.0, 0.0, 0.0, False, None, self.config.reward.eta
                )
                results.append(failure)
        return results

    @staticmethod
    def _reseed_imu(controller: Controller, seeds: Sequence[int], episodes: Sequence[int]) -> None:
        """World b's IMU noise for episode ``episodes[b]`` of seed ``seeds[b]`` (if any).

        The noise of an episode depends on its seed and number only (``imu_generators``),
        so that a resumed run, and a candidate rerun alone, draw what they drew before.
        """
        if controller.imu is not None:
            controller.imu.reseed(
                [imu_generators([s], e)[0] for s, e in zip(seeds, episodes, strict=True)]
            )

    @staticmethod
    def _log(
        log: MetricsLog, episode: int, wall_s: float, result: EpisodeResult, std: float
    ) -> None:
        """One row of metrics.csv."""
        log.append(
            {
                "episode": episode,
                "wall_s": f"{wall_s:.3f}",
                "steps_to_fall": result.steps_to_fall,
                "exploration_std": f"{std:.6g}",
                **{k: v for k, v in result.as_dict().items() if k != "speed_m_per_s"},
            }
        )

    @property
    def episodes_saved(self) -> int:
        """Episodes a resume would not run again: those up to the last update kept."""
        return self.boundary[0].episode if self.boundary else self.episode

    def close(self) -> None:
        """Close metrics.csv and unlock the run folders (``train`` does it when it ends)."""
        if self._pool is not None:
            self._pool.close()
            self._pool = None
        for log in self._metrics:
            log.close()
        for lock in self._locks:
            lock.release()


def _lock_all(run_dirs: Sequence[Path]) -> list[RunLock]:
    """Lock every folder, or none: a folder already locked releases those taken before it.

    The lock files of folders that hold nothing else are removed with their locks.
    """
    locks: list[RunLock] = []
    try:
        for run_dir in run_dirs:
            locks.append(RunLock(Path(run_dir)))
    except BaseException:
        for lock in locks:
            lock.release(remove_if_alone=True)
        raise
    return locks
