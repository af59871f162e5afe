"""Controller and runner overhead: an episode's wall time over bare mj_step's.

Run:  python benchmarks/bench_runner.py [--steps 3200] [--repeats 5]

Side by side in one process, alternating, medians of the repeats:
- bare: ``mujoco.mj_step(model, data, substeps)`` per control step with the open-loop
  gait's servo targets precomputed (the same motion, no sensing, no controller);
- episode: ``EpisodeRunner.run`` with the open-loop controller (B = 1), which reads the
  pads, runs the whole controller stack (eqs. 1-4), steps ``mujoco.batch.Batch`` and
  checks MuJoCo's warnings every control step.
Both on the same compiled model of the default scenario ``climb`` (``--scenario``).
Also: lockstep batches, episodes per second for B = 1, 2, 8 with 1 and 2 threads.

``--cpu-time`` times both on the process's CPU clock instead of the wall clock: on a
machine that other jobs share, the wall clock counts their time too (the ratio grows with
the load), the CPU clock only this process's.
"""

from __future__ import annotations

import statistics
import time

import mujoco
import numpy as np

import harness
from proleg.control import SinusoidalGenerator
from proleg.world.episode import EpisodeRunner, flat_speed, make_feedback


def open_loop_controls(steps: int, n_joints: int = 6) -> np.ndarray:
    """The open-loop gait's servo targets (eq. 1 with Ω = 0), (steps, J), precomputed."""
    gait = SinusoidalGenerator.uniform(n_joints, 20.0, 20, 120.0)
    return np.array([gait.oscillation_rad(t) for t in range(steps)])


#: The clock of ``bare_seconds`` and ``episode_seconds`` (``--cpu-time``: the CPU clock).
CLOCK = [time.perf_counter]


def bare_seconds(model: mujoco.MjModel, controls: np.ndarray, substeps: int) -> float:
    """The same motion with nothing but ``mj_step``: precomputed controls, no sensing."""
    data = mujoco.MjData(model)
    clock = CLOCK[0]
    start = clock()
    for ctrl in controls:
        data.ctrl[:] = ctrl
        mujoco.mj_step(model, data, substeps)
    return clock() - start


def episode_seconds(runner: EpisodeRunner, steps: int, v0: float) -> float:
    feedback, _ = make_feedback("open-loop", runner.config.robot.n_joints, runner.batch_size)
    controller = runner.controller(feedback)
    clock = CLOCK[0]
    start = clock()
    runner.run(controller, steps=steps, flat_speed_m_per_s=v0)
    return clock() - start


def main() -> None:
    parser = harness.parser(__doc__, 3200, 5)
    parser.add_argument("--no-batches", action="store_true", help="skip the batch throughput")
    parser.add_argument(
        "--cpu-time", action="store_true", help="the process's CPU clock, not the wall clock"
    )
    args = parser.parse_args()
    if args.cpu_time:
        CLOCK[0] = time.process_time
    config = harness.world(args)
    v0 = flat_speed(config.robot, config.physics, config.controller, config.reward.flat_steps)
    runner = EpisodeRunner(config, 1, 1)
    model, substeps = runner.simulation.model, config.physics.substeps
    controls = open_loop_controls(args.steps, config.robot.n_joints)
    cases = {
        "bare": lambda: bare_seconds(model, controls, substeps),
        "episode": lambda: episode_seconds(runner, args.steps, v0),
    }
    median = harness.medians(harness.interleaved(cases, args.repeats))
    b, e = median["bare"], median["episode"]
    print(harness.machine(load=False))
    print(harness.command(args, "steps", "repeats") + (" --cpu-time" if args.cpu_time else ""))
    print(f"{args.steps}-step episode, median of {args.repeats}:")
    print(f"  bare mj_step  {b:.3f} s  ({args.steps * substeps / b / 1000:.1f} k physics steps/s)")
    print(f"  episode       {e:.3f} s")
    print(f"  ratio episode/bare = {e / b:.3f}")
    if args.no_batches:
        return
    print("lockstep batches (episodes/s, median of 3, 800-step episodes):")
    steps = 800
    for nsim in (1, 2, 8):
        rates = {}
        for threads in (1, 2):
            batch_runner = EpisodeRunner(config, nsim, threads)
            times = [episode_seconds(batch_runner, steps, v0) for _ in range(3)]
            rates[threads] = nsim / statistics.median(times) * steps / args.steps
        print(
            f"  B={nsim}: 1 thread {rates[1]:.3f}, 2 threads {rates[2]:.3f} "
            f"({args.steps}-step-episode equivalents/s), speed-up {rates[2] / rates[1]:.2f}x"
        )


if __name__ == "__main__":
    main()
