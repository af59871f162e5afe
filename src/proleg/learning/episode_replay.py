"""Episodes recorded for replay: ``proleg run --record`` and ``proleg view RUN --episode N``.

``record_episode`` runs one world's episode on the runner's own loop (``EpisodeRunner.run``,
which gives the same bits with or without recording) and keeps the pose at every control
step, with S, λ and eq. 10's per-step terms: an ``EpisodeRecording``.

``resimulate_episode`` gives episode N of a run folder again without storing episodes while
training: the learner's state at the update that ran episode N is rebuilt from the newest
checkpoint at or before it (running the updates in between in memory, writing nothing),
and the candidate (or stochastic episode) N is run alone, recorded. A world's bits do not
depend on the batch it runs in, so the result is the one ``metrics.csv`` logged; it is
checked against it bit for bit, and a difference (other versions of numpy or MuJoCo, most
often) is refused rather than shown as episode N.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from proleg.config import dumps
from proleg.control import Controller, GaussianPolicy, NeuralFeedback
from proleg.formats.episode_recording import EpisodeRecording
from proleg.learning.checkpoint import CheckpointError, list_checkpoints, load_checkpoint
from proleg.learning.run_folder import RunFolder, versions
from proleg.world.episode import EpisodeRunner, flat_speed
from proleg.world.reward import EpisodeResult


class ReplayError(ValueError):
    """An episode that cannot be given again (the message says why, in one line)."""


def record_episode(
    runner: EpisodeRunner,
    controller: Controller,
    name: str,
    steps: int | None = None,
    flat_speed_m_per_s: float | None = None,
) -> tuple[EpisodeResult, EpisodeRecording]:
    """One episode of world 0 (of a one-world runner), recorded frame by frame.

    Args:
        runner: a runner of one world.
        controller: its controller (reset by the run).
        name: what controls the robot, for the recording's ``controller``.
        steps: control steps (default: the scenario's).
        flat_speed_m_per_s: v0 of eq. 10 (default: measured, cached per configuration).

    Returns:
        The episode's result (the one ``runner.run`` gives) and its recording.
    """
    if runner.batch_size != 1:
        raise ValueError(f"record_episode runs one world, the runner has {runner.batch_size}")
    config = runner.config
    if flat_speed_m_per_s is None:
        flat_speed_m_per_s = flat_speed(
            config.robot, config.physics, controller.config, config.reward.flat_steps
        )
    sim = runner.simulation
    qpos_view = sim.batch.bind("qpos")
    poses = [np.array(sim.model.qpos0, dtype=np.float64)]  # the reset pose: frame 0

    def capture(step: object, active: np.ndarray) -> None:
        del step, active
        poses.append(np.array(qpos_view[0], dtype=np.float64))

    results, log = runner.run(controller, steps, flat_speed_m_per_s, record=True, on_step=capture)
    assert log is not None
    result = results[0]
    n = len(log.time_s)
    dt = sim.control_step_s
    com_x = log.com_m[0, :, 0]
    start_x = com_x[-1] - result.distance_m
    moves = np.diff(np.concatenate([[start_x], com_x]))
    eta = config.reward.eta
    recording = EpisodeRecording(
        qpos=np.stack(poses),
        time_s=np.concatenate([[0.0], log.time_s]),
        module_state=log.module_state[0],
        sensory_input=log.sensory_input[0],
        speed_term=eta * moves / (n * dt * flat_speed_m_per_s),
        touch_term=(1.0 - eta) * log.module_state[0].mean(axis=1) / n,
        config_toml=dumps(config),
        controller=name,
        result={
            **result.as_dict(),
            "eta": result.eta,
            "steps_to_fall": result.steps_to_fall,
            "flat_speed_m_per_s": flat_speed_m_per_s,
        },
        versions=versions(),
    )
    return result, recording


def resimulate_episode(
    run_dir: str | Path, episode: int, note: Callable[[str], None] = print
) -> tuple[EpisodeResult, EpisodeRecording]:
    """Episode ``episode`` (1-based, as in ``metrics.csv``) of a run, run again and recorded.

    Args:
        run_dir: the run folder.
        episode: the episode's number.
        note: told (one line) when updates before the episode's must run again first.

    Returns:
        The episode's result, equal to its row of ``metrics.csv``, and its recording.

    Raises:
        ReplayError: no such episode, no usable checkpoint, or a result that differs from
            the logged one.
    """
    from proleg.learning.trainer import Trainer

    folder = RunFolder(Path(run_dir))
    config = folder.read_config()
    rows = {int(row["episode"]): row for row in folder.read_metrics()}
    if episode not in rows:
        last = max(rows, default=0)
        held = f"episodes 1-{last}" if last else "no episode yet"
        raise ReplayError(f"--episode {episode}: {folder.metrics} holds {held}")
    seed = config.training.seed
    trainer = Trainer(config, [seed], [folder.path])  # in memory: it writes nothing
    members = trainer.members
    start = (episode - 1) // members * members  # the update that ran it starts here
    checkpoint = None
    for path in reversed(list_checkpoints(folder.path)):
        try:
            found = load_checkpoint(path)
        except CheckpointError:
            continue
        if found.episode <= start:
            checkpoint = found
            break
    if checkpoint is not None:
        trainer._restore([checkpoint])  # noqa: SLF001  (the trainer's own resume)
        trainer.episode = checkpoint.episode
    if trainer.episode < start:
        origin = (
            f"the checkpoint after episode {trainer.episode}" if trainer.episode else "the start"
        )
        again = f"episodes {trainer.episode + 1}-{start}"
        note(f"episode {episode}: running {again} again first (from {origin})")
    while trainer.episode < start:
        trainer._round()  # noqa: SLF001  (in memory: no metrics log is open)
    name = f"{folder.path.name} episode {episode}"
    if trainer.learner.observes_steps:  # one stochastic episode per round: its own noise
        Trainer._reseed_imu(trainer.controller, [seed], [episode])  # noqa: SLF001
        result, recording = record_episode(
            trainer.runner, trainer.controller, name, None, trainer.v0
        )
    else:  # candidate k of the update, alone (its bits do not depend on the batch)
        policy = trainer.learner.ask()
        k = episode - 1 - start
        runner = EpisodeRunner(config, 1, 1, [seed])
        lone = GaussianPolicy(policy.weights[k : k + 1], config.policy, deterministic=True)
        controller = runner.controller(NeuralFeedback(lone))
        Trainer._reseed_imu(controller, [seed], [episode])  # noqa: SLF001
        result, recording = record_episode(runner, controller, name, None, trainer.v0)
    logged = float(rows[episode]["reward"])
    if result.reward != logged:
        raise ReplayError(
            f"episode {episode} of {folder.path} runs to reward {result.reward!r} here, "
            f"metrics.csv logged {logged!r} (other versions of numpy or MuJoCo?): it "
            "cannot be replayed bit-exactly"
        )
    return result, recording
