"""The paper's episodic training (Section IV), for one seed or many in lockstep.

Each episode runs the stochastic policy for a fixed number of control steps, accumulating
eq. 9's eligibility; at its end the reward of eq. 10 updates the weights. B seeds train as
B independent learners stepped together through one batched runner (one world each, on
``mujoco.batch.Batch``); each seed's run folder is bit-identical to the one a single-seed
run writes.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from proleg.config import Config, dumps, read_config
from proleg.control import EpisodicReinforce, GaussianPolicy, NeuralFeedback
from proleg.control.policy_file import PolicyFile, save_policy
from proleg.learning.checkpoint import Checkpoint, latest_valid_checkpoint, save_checkpoint
from proleg.learning.run_folder import MetricsLog, read_json, versions, write_json
from proleg.world.episode import EpisodeRunner, flat_speed
from proleg.world.reward import EpisodeResult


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


def seed_generators(seed: int) -> tuple[np.random.Generator, np.random.Generator]:
    """The (initial weights, exploration noise) generators of one seed."""
    init, noise = np.random.SeedSequence(seed).spawn(2)
    return np.random.default_rng(init), np.random.default_rng(noise)


class Trainer:
    """Episodic REINFORCE on one scenario for the seeds of ``run_dirs``.

    Use ``Trainer.create`` for a new run and ``Trainer.resume`` to continue one.

    Args:
        config: the resolved configuration (its ``training.seed`` is ignored: ``seeds``).
        seeds: one learner per seed.
        run_dirs: one run folder per seed.
        nthread: threads of the batched simulation.
    """

    def __init__(
        self,
        config: Config,
        seeds: Sequence[int],
        run_dirs: Sequence[Path],
        nthread: int | None = None,
    ) -> None:
        if len(seeds) != len(run_dirs) or not seeds:
            raise ValueError("one run folder per seed is needed")
        if len(set(seeds)) != len(seeds):
            raise ValueError(f"seeds must be distinct, got {list(seeds)}")
        self.config = config
        self.seeds = list(seeds)
        self.run_dirs = [Path(p) for p in run_dirs]
        batch = len(self.seeds)
        self.runner = EpisodeRunner(config, batch, nthread, self.seeds)
        n_joints, n_modules = config.robot.n_segments - 1, config.robot.n_segments
        generators = [seed_generators(seed) for seed in self.seeds]
        self.noise_rngs = [noise for _, noise in generators]
        init = GaussianPolicy.random(n_modules, n_joints, config.policy, [g for g, _ in generators])
        self.policy = GaussianPolicy(init.weights, config.policy, self.noise_rngs)
        self.learner = EpisodicReinforce(config.learner, self.policy.weights.shape)
        self.controller = self.runner.controller(NeuralFeedback(self.policy))
        self.episode = 0
        self.v0 = flat_speed(
            config.robot, config.physics, config.controller, config.reward.flat_steps
        )

    # -- creating and resuming -----------------------------------------------------------------
    @classmethod
    def create(
        cls,
        config: Config,
        seeds: Sequence[int],
        run_dirs: Sequence[Path],
        nthread: int | None = None,
    ) -> Trainer:
        """Start new runs: write each folder's config.toml and run.json."""
        for seed, run_dir in zip(seeds, run_dirs, strict=True):
            if (run_dir / "run.json").exists():
                raise ValueError(f"{run_dir}: already a run folder (use --resume to continue it)")
            run_dir.mkdir(parents=True, exist_ok=True)
            seeded = config.replace(training=dataclasses.replace(config.training, seed=seed))
            (run_dir / "config.toml").write_text(dumps(seeded))
        trainer = cls(config, seeds, run_dirs, nthread)
        for seed, run_dir in zip(trainer.seeds, trainer.run_dirs, strict=True):
            write_json(
                run_dir / "run.json",
                {
                    "seed": seed,
                    "status": "running",
                    "episodes_done": 0,
                    "flat_speed_m_per_s": trainer.v0,
                    "versions": versions(),
                    "started": time.strftime("%Y-%m-%dT%H:%M:%S"),
                },
            )
        trainer._metrics = [
            MetricsLog(d / "metrics.csv", keep_episodes=0) for d in trainer.run_dirs
        ]
        return trainer

    @classmethod
    def resume(
        cls,
        run_dirs: Sequence[Path],
        nthread: int | None = None,
        warn: Callable[[str], None] = print,
        episodes: int | None = None,
    ) -> Trainer:
        """Continue runs from their newest valid checkpoints.

        Metrics after the checkpoint are dropped and those episodes run again, so the
        finished run is bit-identical to one that was never interrupted.

        Args:
            run_dirs: the run folders (seeds of one configuration).
            nthread: threads of the batched simulation.
            warn: told about each checkpoint that is skipped as corrupt.
            episodes: a new total number of episodes, to extend finished runs (written into
                each ``config.toml``); with one episode per update the extended run equals
                one trained for that many episodes from the start.
        """
        run_dirs = [Path(d) for d in run_dirs]
        configs = [read_config(d / "config.toml") for d in run_dirs]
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
            read_json(d / "run.json")
            checkpoint, problems = latest_valid_checkpoint(d)
            for problem in problems:
                warn(f"skipping {problem}")
            checkpoints.append(checkpoint)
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
                (d / "config.toml").write_text(dumps(c))
        trainer = cls(base, seeds, run_dirs, nthread)
        if start:
            trainer.policy.weights = np.stack([c.weights for c in checkpoints])
            trainer.learner.load_state_dict(
                {
                    "eligibility": np.concatenate([c.learner["eligibility"] for c in checkpoints]),
                    "steps": checkpoints[0].learner["steps"],
                    "baseline": np.concatenate([c.learner["baseline"] for c in checkpoints]),
                    "episodes": checkpoints[0].learner["episodes"],
                }
            )
            for rng, c in zip(trainer.noise_rngs, checkpoints, strict=True):
                rng.bit_generator.state = c.rng_state
            if all(c.exploration_std is not None for c in checkpoints):
                trainer.policy.std = np.stack([c.exploration_std for c in checkpoints])
        trainer.episode = start
        trainer._metrics = [MetricsLog(d / "metrics.csv", keep_episodes=start) for d in run_dirs]
        return trainer

    # -- training ------------------------------------------------------------------------------
    def _checkpoint(self) -> None:
        state = self.learner.state_dict()
        for b, run_dir in enumerate(self.run_dirs):
            save_checkpoint(
                run_dir,
                Checkpoint(
                    episode=self.episode,
                    weights=self.policy.weights[b],
                    learner={
                        "eligibility": state["eligibility"][b : b + 1],
                        "steps": state["steps"],
                        "baseline": state["baseline"][b : b + 1],
                        "episodes": state["episodes"],
                    },
                    rng_state=self.noise_rngs[b].bit_generator.state,
                    exploration_std=self.policy.std[b],
                ),
            )

    def _status(self, status: str) -> None:
        for run_dir in self.run_dirs:
            document = read_json(run_dir / "run.json")
            document.update(status=status, episodes_done=self.episode)
            write_json(run_dir / "run.json", document)

    def _save_policies(self) -> None:
        for b, (seed, run_dir) in enumerate(zip(self.seeds, self.run_dirs, strict=True)):
            save_policy(
                run_dir / "policy.json",
                PolicyFile(
                    self.policy.weights[b],
                    self.config.policy,
                    self.config.controller,
                    {"scenario": self.config.scenario.name, "seed": seed, "episodes": self.episode},
                ),
            )

    def train(self, progress: ProgressCallback | None = None) -> int:
        """Run the remaining episodes; Ctrl-C stops after saving the last finished update.

        Returns:
            Episodes finished in total.

        Raises:
            KeyboardInterrupt: after the state of the last update has been checkpointed.
        """
        total = self.config.training.episodes
        per_update = self.config.training.episodes_per_update
        every = self.config.training.checkpoint_every
        started, start_episode = time.perf_counter(), self.episode
        saved = self.episode
        try:
            while self.episode < total:
                tick = time.perf_counter()
                results, _ = self.runner.run(
                    self.controller,
                    flat_speed_m_per_s=self.v0,
                    on_step=lambda s, active: self.learner.accumulate(
                        s.inputs, s.mean, s.sensory_input, active
                    ),
                )
                if self.config.policy.exploration == "parameter":
                    self.learner.add_eligibility(self.policy.perturbation)
                    self.learner.add_exploration(self.policy.perturbation, self.policy.std)
                self.learner.end_episode(np.array([r.reward for r in results]))
                std_used = self.policy.std.mean(axis=(1, 2))
                if self.learner.pending_episodes == per_update or self.episode + 1 == total:
                    self.policy.std = self.learner.apply_std(self.policy.std)
                    self.policy.weights = self.learner.apply(self.policy.weights)
                self.episode += 1
                wall_s = time.perf_counter() - tick
                for log, result, std in zip(self._metrics, results, std_used, strict=True):
                    log.append(
                        {
                            "episode": self.episode,
                            "wall_s": f"{wall_s:.3f}",
                            "steps_to_fall": result.steps_to_fall,
                            "exploration_std": f"{std:.6g}",
                            **{k: v for k, v in result.as_dict().items() if k != "speed_m_per_s"},
                        }
                    )
                if self.learner.pending_episodes == 0 and (
                    self.episode % every == 0 or self.episode == total
                ):
                    self._checkpoint()
                    saved = self.episode
                if progress is not None:
                    progress(
                        EpisodeReport(
                            self.episode,
                            total,
                            results,
                            time.perf_counter() - started,
                            self.episode - start_episode,
                        )
                    )
        except KeyboardInterrupt:
            if self.learner.pending_episodes == 0 and saved != self.episode:
                self._checkpoint()
            self._status("interrupted")
            self._close()
            raise
        except Exception:
            self._status("failed")
            self._close()
            raise
        self._save_policies()
        self._status("finished")
        self._close()
        return self.episode

    def _close(self) -> None:
        for log in self._metrics:
            log.close()
