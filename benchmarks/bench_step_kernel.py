"""The step kernel (``Task`` + ``StepKernel``) against the runner loop it replaced.

Run:  python benchmarks/bench_step_kernel.py [--steps 1600] [--repeats 7]

Side by side in one process, alternating, medians of the repeats, on the default scenario
``climb`` (``--scenario``) with the open-loop controller (B = 1, one thread):
- bare: ``mujoco.mj_step`` per control step with precomputed servo targets;
- before: the loop body of ``EpisodeRunner.run`` before the Task existed (copied below, as
  it was at commit 6226c02: controller step, ``Simulation.step``, touch sum, crossing and
  fall bookkeeping inline);
- kernel: ``EpisodeRunner.run`` now (``StepKernel.step`` → ``Task.after_step``).
The goal: kernel / bare at most 1.05, and kernel / before about 1.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

import harness
from bench_runner import bare_seconds, open_loop_controls
from proleg.world.episode import EpisodeRunner, flat_speed, make_feedback
from proleg.world.task import off_track


def before_seconds(runner: EpisodeRunner, steps: int) -> float:
    """The runner's loop as it was before the Task (bookkeeping inline)."""
    controller = runner.controller(
        make_feedback("open-loop", runner.config.robot.n_joints, runner.batch_size)[0]
    )
    sim, terrain, batch = runner.simulation, runner.config.terrain, runner.batch_size
    start = time.perf_counter()
    sim.reset()
    controller.reset()
    state_sum = np.zeros(batch)
    crossed_at = np.full(batch, -1, dtype=np.int64)
    fell_at = np.full(batch, -1, dtype=np.int64)
    active = np.ones(batch, dtype=bool)
    for t in range(steps):
        target = controller.step(sim.pad_forces_n())
        sim.step(target, active)
        last = controller.last
        state_sum += last.module_state.sum(axis=1) * active
        newly = (sim.tail_x_view > runner.success_x_m) & (crossed_at < 0) & active
        crossed_at[newly] = t + 1
        off = off_track(terrain, sim.com_view) & active
        if off.any():
            fell_at[off] = t + 1
            active &= ~off
    return time.perf_counter() - start


def kernel_seconds(runner: EpisodeRunner, steps: int, v0: float) -> float:
    """``EpisodeRunner.run`` as it is."""
    controller = runner.controller(
        make_feedback("open-loop", runner.config.robot.n_joints, runner.batch_size)[0]
    )
    start = time.perf_counter()
    runner.run(controller, steps=steps, flat_speed_m_per_s=v0)
    return time.perf_counter() - start


def main() -> None:
    args = harness.parser(__doc__, 1600, 7).parse_args()
    config = harness.world(args)
    v0 = flat_speed(config.robot, config.physics, config.controller, config.reward.flat_steps)
    runner = EpisodeRunner(config, 1, 1)
    model, substeps = runner.simulation.model, config.physics.substeps
    controls = open_loop_controls(args.steps, config.robot.n_joints)
    cases = {
        "bare": lambda: bare_seconds(model, controls, substeps),
        "before": lambda: before_seconds(runner, args.steps),
        "kernel": lambda: kernel_seconds(runner, args.steps, v0),
    }
    times = harness.interleaved(cases, args.repeats)
    median = harness.medians(times)
    ratios = [k / b for k, b in zip(times["kernel"], times["before"], strict=True)]
    print(harness.machine())
    print(harness.command(args, "steps", "repeats"))
    for name, value in median.items():
        print(f"  {name:7s} {value:.3f} s (median of {args.repeats})")
    print(f"  kernel / bare   = {median['kernel'] / median['bare']:.3f}")
    print(f"  before / bare   = {median['before'] / median['bare']:.3f}")
    print(f"  kernel / before = {statistics.median(ratios):.3f} (median of the paired ratios)")


if __name__ == "__main__":
    main()
