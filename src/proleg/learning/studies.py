"""Studies over perturbed worlds: controllers side by side in each world, one way.

``proleg evaluate --episodes N`` with perturbed robots and ``scripts/perturbed_study.py``
both run here: in every world (``proleg.world.perturbation.perturbed_worlds``) each
``Entrants`` group runs in one lockstep batch, in lanes (``EpisodeRunner.run_lanes``),
with the rewards on the nominal world's v0 so that they compare across worlds. A world
whose batch diverges is not fatal and does not sink its neighbours: each controller of
that group runs again alone, and only those that diverge alone count as diverged (None).

The summaries of a multi-seed study (``scripts/study_summary.py``,
``scripts/compare_cells.py``) are here too: a run's training (``summarize_training``) and
medians with their interquartile range (``quartiles``); and the two views of what a
training learned: the reward along w = s · w* (``reward_landscape``) and the greedy policy
at each checkpoint (``checkpoint_curve``).
"""

from __future__ import annotations

import statistics
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from proleg.config import Config
from proleg.control import Controller, ControllerConfig
from proleg.formats.policy_file import PolicyFile
from proleg.learning.checkpoint import list_checkpoints, load_checkpoint
from proleg.learning.run_folder import RunFolder
from proleg.world.episode import EpisodeResult, EpisodeRunner, evaluate_weights, flat_speed
from proleg.world.perturbation import PerturbedWorld
from proleg.world.simulation import SimulationDiverged

#: ``build(lane_runner, rows)``: the controller of the batch's members ``rows`` (a slice).
Build = Callable[[EpisodeRunner, slice], Controller]
#: Called after each world with its index and results (e.g. for a progress line).
OnWorld = Callable[[int, PerturbedWorld, list["EpisodeResult | None"]], None]


@dataclass(frozen=True)
class Entrants:
    """Controllers that run side by side in every world: one batch, member b is ``names[b]``.

    Attributes:
        names: the controllers' names, one per member of the batch.
        build: the controllers of members ``rows`` on a (lane's) runner; alone, member b
            is built as ``build(runner_of_one, slice(b, b + 1))``.
        nthread: the batch's threads, i.e. lanes (default: one per core, at most B).
    """

    names: tuple[str, ...]
    build: Build
    nthread: int | None = None


def nominal_flat_speed(config: Config, controller: ControllerConfig) -> float:
    """v0 of eq. 10 on the nominal world: the one the rewards of every world use."""
    return flat_speed(config.robot, config.physics, controller, config.reward.flat_steps)


def run_alone(
    config: Config,
    build: Build,
    member: int,
    start_shift_m: float,
    steps: int | None,
    flat_speed_m_per_s: float,
) -> EpisodeResult | None:
    """Member ``member`` of a group alone in the world of ``config``; None if it diverges."""
    runner = EpisodeRunner(config, 1)
    controller = build(runner, slice(member, member + 1))
    try:
        return runner.run(
            controller,
            steps=steps,
            flat_speed_m_per_s=flat_speed_m_per_s,
            start_shift_m=np.array([start_shift_m]),
        )[0][0]
    except SimulationDiverged:
        return None


def evaluate_in_worlds(
    config: Config,
    worlds: Sequence[PerturbedWorld],
    groups: Sequence[Entrants],
    flat_speed_m_per_s: float,
    steps: int | None = None,
    on_world: OnWorld | None = None,
) -> list[list[EpisodeResult | None]]:
    """One episode of every controller of ``groups`` in every world (each its own model).

    Args:
        config: the nominal configuration; world w runs ``config`` with ``worlds[w].robot``
            from ``worlds[w].start_shift_m``.
        worlds: the worlds, e.g. ``perturbed_worlds``'s.
        groups: the controllers, one batch per group and world.
        flat_speed_m_per_s: v0 of every world's reward (the nominal world's).
        steps: control steps (default: the scenario's).
        on_world: called after each world.

    Returns:
        Per world, the results of the groups' members in order (None: diverged alone).
    """
    table = []
    for index, world in enumerate(worlds):
        world_config = config.replace(robot=world.robot)
        row: list[EpisodeResult | None] = []
        for group in groups:
            size = len(group.names)
            runner = EpisodeRunner(world_config, size, group.nthread)
            try:
                row += runner.run_lanes(
                    group.build,
                    steps=steps,
                    flat_speed_m_per_s=flat_speed_m_per_s,
                    start_shift_m=np.full(size, world.start_shift_m),
                )
            except SimulationDiverged:  # which of them diverged: each again, alone
                row += [
                    run_alone(
                        world_config,
                        group.build,
                        member,
                        world.start_shift_m,
                        steps,
                        flat_speed_m_per_s,
                    )
                    for member in range(size)
                ]
        table.append(row)
        if on_world is not None:
            on_world(index, world, row)
    return table


#: The last episodes whose mean reward is a run's final reward.
FINAL_EPISODES = 20


def quartiles(values: Sequence[float], digits: int = 3) -> str:
    """``median [Q1, Q3]`` of the values to ``digits`` significant digits, or ``-``."""
    if not values:
        return "-"
    q1, q2, q3 = np.percentile(values, [25, 50, 75])
    return f"{q2:.{digits}g} [{q1:.{digits}g}, {q3:.{digits}g}]"


@dataclass(frozen=True)
class TrainingSummary:
    """One run's training, from the rows of its ``metrics.csv``.

    Attributes:
        episodes: the rows.
        crossing_episodes: the episodes that crossed, in order.
        final_reward: the mean reward of the last ``FINAL_EPISODES`` episodes.
        best_reward: the largest reward.
        max_distance_m: the farthest distance.
    """

    episodes: int
    crossing_episodes: tuple[int, ...]
    final_reward: float
    best_reward: float
    max_distance_m: float

    @property
    def first_crossing(self) -> int | None:
        """The first training episode that crossed (None: none did)."""
        return self.crossing_episodes[0] if self.crossing_episodes else None


def summarize_training(metrics: Sequence[Mapping[str, str]]) -> TrainingSummary:
    """The ``TrainingSummary`` of a run's metrics rows (``read_metrics``'s, or a CSV's)."""
    rewards = [float(m["reward"]) for m in metrics]
    return TrainingSummary(
        episodes=len(metrics),
        crossing_episodes=tuple(int(m["episode"]) for m in metrics if m["crossed"] == "True"),
        final_reward=statistics.fmean(rewards[-FINAL_EPISODES:]),
        best_reward=max(rewards),
        max_distance_m=max(float(m["distance_m"]) for m in metrics),
    )


def parse_scales(text: str) -> np.ndarray:
    """'START:STOP:STEP' (STOP included) or a comma-separated list, as floats."""
    if ":" in text:
        start, stop, step = (float(part) for part in text.split(":"))
        if step <= 0 or stop < start:
            raise ValueError(f"--scales {text}: needs STEP > 0 and STOP >= START")
        return np.round(np.arange(start, stop + step / 2, step), 10)
    return np.array([float(part) for part in text.split(",")])


def reward_landscape(
    config: Config, files: Sequence[PolicyFile], scales: np.ndarray
) -> list[list[EpisodeResult]]:
    """One deterministic episode of w = s · w* per policy file and scale s, in one batch.

    Returns:
        Per file, its results in the order of ``scales`` (s = 0: the open loop).

    Raises:
        ValueError: the files were trained with different controller or policy parameters.
    """
    if any(f.controller != files[0].controller or f.policy != files[0].policy for f in files):
        raise ValueError("the runs were trained with different controller or policy parameters")
    weights = np.stack([s * f.weights for f in files for s in scales])
    results = evaluate_weights(config, weights, files[0].policy, files[0].controller)
    return [results[k * len(scales) : (k + 1) * len(scales)] for k in range(len(files))]


@dataclass(frozen=True)
class CurvePoint:
    """The greedy policies of a number of training episodes, one per seed that has one.

    Attributes:
        episode: the training episodes of the checkpoints.
        results: one deterministic episode per seed's checkpoint, in the order of the runs.
    """

    episode: int
    results: tuple[EpisodeResult, ...]


def checkpoint_curve(runs: Sequence[Path], every: int) -> list[CurvePoint]:
    """One deterministic episode per checkpoint at a multiple of ``every`` episodes.

    All of them in one lockstep batch, on the first run's scenario.

    Raises:
        ValueError: a run trained with other policy, controller or terrain parameters than
            the first, or no checkpoint at a multiple of ``every``.
    """
    config = RunFolder(runs[0]).read_config()
    rows: list[tuple[int, np.ndarray]] = []  # (episode, weights)
    for run in runs:
        other = RunFolder(run).read_config()
        if (other.policy, other.controller, other.terrain) != (
            config.policy,
            config.controller,
            config.terrain,
        ):
            raise ValueError(f"{run}: trained with other policy, controller or terrain parameters")
        for path in list_checkpoints(run):
            checkpoint = load_checkpoint(path)
            if checkpoint.episode % every == 0:
                rows.append((checkpoint.episode, checkpoint.weights))
    if not rows:
        raise ValueError(f"no checkpoint at a multiple of {every} episodes")
    weights = np.stack([w for _, w in rows])
    results = evaluate_weights(config, weights, config.policy, config.controller)
    return [
        CurvePoint(
            episode, tuple(r for (e, _), r in zip(rows, results, strict=True) if e == episode)
        )
        for episode in sorted({e for e, _ in rows})
    ]
