"""All cores for one batch: 2 threads against 1, and against the physics alone.

Run:  python benchmarks/bench_thread_scaling.py [--steps 400] [--repeats 3] [--sizes 2,4,8,16]

For each batch size B, the open-loop gait on ``climb`` for ``--steps`` control steps, the
cases interleaved, medians of ``--repeats``:

- ``bare 1``: ``mujoco.batch.Batch(model, B, 1).step(nstep=25)`` with the gait's servo
  targets precomputed: the physics alone, one thread;
- ``bare lanes``: the same physics cut into two one-thread batches of B/2 worlds, each
  stepped by its own Python thread: the physics alone on both cores, this machine's
  physics limit;
- ``pool 1`` and ``pool 2``: ``EpisodeRunner.run``, the whole episode (pads, controller,
  task) on one batch of B worlds with 1 and 2 threads of MuJoCo's pool;
- ``lanes 2``: ``EpisodeRunner.run_lanes`` with 2 lanes, what training and evaluation use.

Issue 12's goals: 2 threads >= 1.9x one thread at every B >= 2, and the episode within
1.15x of the physics limit.
"""

from __future__ import annotations

import threading
import time
from functools import partial

import mujoco
import numpy as np
from mujoco.batch import Batch

import harness
from bench_runner import open_loop_controls
from proleg.control import Controller
from proleg.world.episode import EpisodeRunner, flat_speed, make_feedback


def bare_s(model: mujoco.MjModel, controls: np.ndarray, sizes: list[int], substeps: int) -> float:
    """The physics alone: one one-thread batch per entry of ``sizes``, each on a thread."""
    batches = [Batch(model, size, 1) for size in sizes]

    def drive(batch: Batch) -> None:
        ctrl = batch.bind("ctrl")
        for row in controls:
            ctrl[:, : len(row)] = row
            batch.step(nstep=substeps)

    threads = [threading.Thread(target=drive, args=(b,)) for b in batches[1:]]
    start = time.perf_counter()
    for thread in threads:
        thread.start()
    drive(batches[0])
    for thread in threads:
        thread.join()
    return time.perf_counter() - start


def pool_s(config, batch: int, threads: int, steps: int, v0: float) -> float:
    """``EpisodeRunner.run`` on one batch with ``threads`` threads of MuJoCo's pool."""
    runner = EpisodeRunner(config, batch, threads)
    controller = runner.controller(make_feedback("open-loop", config.robot.n_joints, batch)[0])
    start = time.perf_counter()
    runner.run(controller, steps=steps, flat_speed_m_per_s=v0)
    return time.perf_counter() - start


def lanes_s(config, batch: int, lanes: int, steps: int, v0: float) -> float:
    """``EpisodeRunner.run_lanes`` with ``lanes`` lanes."""
    runner = EpisodeRunner(config, batch, lanes)
    runner.lanes  # noqa: B018  (builds the lanes' models outside the timing)

    def build(lane: EpisodeRunner, rows: slice) -> Controller:
        feedback = make_feedback("open-loop", config.robot.n_joints, rows.stop - rows.start)[0]
        return lane.controller(feedback)

    start = time.perf_counter()
    runner.run_lanes(build, steps=steps, flat_speed_m_per_s=v0)
    return time.perf_counter() - start


def main() -> None:
    parser = harness.parser(__doc__, 400, 3)
    parser.add_argument("--sizes", default="2,4,8,16", help="batch sizes B, comma-separated")
    args = parser.parse_args()
    config = harness.world(args)
    v0 = flat_speed(config.robot, config.physics, config.controller, config.reward.flat_steps)
    model = EpisodeRunner(config, 1, 1).simulation.model
    substeps = config.physics.substeps
    controls = open_loop_controls(args.steps, config.robot.n_joints)
    print(harness.machine())
    print(harness.command(args, "steps", "repeats", "sizes"))
    print(f"seconds per {args.steps}-step episode of the whole batch, medians of {args.repeats}")
    header = (
        " B   bare 1  bare lanes   pool 1   pool 2  lanes 2 | bare 2/1  pool 2/1  lanes/pool 1"
        "  lanes/bare lanes"
    )
    print(header)
    for batch in (int(b) for b in args.sizes.split(",")):
        halves = [batch - batch // 2, batch // 2]
        cases = {
            "bare 1": partial(bare_s, model, controls, [batch], substeps),
            "bare lanes": partial(bare_s, model, controls, halves, substeps),
            "pool 1": partial(pool_s, config, batch, 1, args.steps, v0),
            "pool 2": partial(pool_s, config, batch, 2, args.steps, v0),
            "lanes 2": partial(lanes_s, config, batch, 2, args.steps, v0),
        }
        m = harness.medians(harness.interleaved(cases, args.repeats))
        print(
            f"{batch:2d} {m['bare 1']:8.3f} {m['bare lanes']:11.3f} {m['pool 1']:8.3f} "
            f"{m['pool 2']:8.3f} {m['lanes 2']:8.3f} | {m['bare 1'] / m['bare lanes']:7.2f}x "
            f"{m['pool 1'] / m['pool 2']:8.2f}x {m['pool 1'] / m['lanes 2']:12.2f}x "
            f"{m['lanes 2'] / m['bare lanes']:17.3f}"
        )


if __name__ == "__main__":
    main()
