"""The GIL-held share of a control step, and what it lets lanes get from more cores.

Run:  python benchmarks/bench_gil_share.py [--steps 800] [--repeats 5] [--sizes 1,4]

1. **Does ``Batch.step`` release the GIL?** A Python thread counts loop iterations while
   the main thread steps one world's physics (``mujoco.batch.Batch.step``), against the
   same count while the main thread sleeps for as long: a call that held the GIL would
   stop the counter for its whole ~0.3 ms; one that releases it leaves it counting at the
   rate it has with the main thread asleep (the ratio printed, ~1 on an idle 2-core
   machine, less where other jobs take the second core).
2. **The GIL-held share f of a control step**: a lane's episode (``EpisodeRunner.run``,
   one thread, B worlds: the open loop and the default learner's deterministic policy)
   on the process's CPU clock, with the time inside the native step call measured apart
   (``Simulation.batch.step`` wrapped): f = (episode - native) / episode, medians of
   the repeats. The CPU clock, not the wall clock: on this shared machine the wall clock
   counts other jobs' time too, the process's CPU time only its own.
3. **The projection**: with N cores and N lanes, each lane holds the GIL for f of its
   step, so the lanes' Python runs one at a time: Amdahl's S(N) = 1 / (f + (1 - f) / N)
   (no Python of one lane overlapping another's: the pessimistic case), and the ceiling
   1 / f that no number of cores passes (every core's Python queued on the one GIL).
"""

from __future__ import annotations

import statistics
import threading
import time

import mujoco
import numpy as np
from mujoco.batch import Batch

import harness
from proleg.control import GaussianPolicy, NeuralFeedback
from proleg.world.episode import EpisodeRunner, flat_speed, make_feedback

CORES = (2, 4, 8, 16, 64)


def counter_rate(busy, seconds_hint: float) -> float:
    """Iterations per second of a Python counting thread while ``busy()`` runs."""
    done = threading.Event()
    count = [0]

    def count_up() -> None:
        n = 0
        while not done.is_set():
            n += 1
        count[0] = n

    thread = threading.Thread(target=count_up)
    start = time.perf_counter()
    thread.start()
    busy()
    done.set()
    thread.join()
    return count[0] / (time.perf_counter() - start)


def gil_release(model: mujoco.MjModel, substeps: int, calls: int) -> float:
    """The counter's rate beside ``Batch.step`` over its rate beside a sleep as long."""
    batch = Batch(model, 1, 1)
    start = time.perf_counter()
    for _ in range(calls):
        batch.step(nstep=substeps)
    physics_s = time.perf_counter() - start

    def stepping() -> None:
        for _ in range(calls):
            batch.step(nstep=substeps)

    ratios = []
    for _ in range(3):
        beside_step = counter_rate(stepping, physics_s)
        beside_sleep = counter_rate(lambda: time.sleep(physics_s), physics_s)
        ratios.append(beside_step / beside_sleep)
    return statistics.median(ratios)


def shares(runner: EpisodeRunner, controller, steps: int, v0: float) -> tuple[float, float]:
    """(episode CPU s, native step CPU s) of one episode on one thread."""
    batch = runner.simulation.batch
    native = [0.0]
    step = batch.step

    def timed(*args, **kwargs):
        start = time.process_time()
        try:
            return step(*args, **kwargs)
        finally:
            native[0] += time.process_time() - start

    batch.step = timed  # an instance attribute: the Simulation calls it
    try:
        start = time.process_time()
        runner.run(controller, steps=steps, flat_speed_m_per_s=v0)
        total = time.process_time() - start
    finally:
        del batch.step
    return total, native[0]


def main() -> None:
    parser = harness.parser(__doc__, 800, 5)
    parser.add_argument("--sizes", default="1,4", help="worlds per lane B, comma-separated")
    args = parser.parse_args()
    config = harness.world(args)
    v0 = flat_speed(config.robot, config.physics, config.controller, config.reward.flat_steps)
    print(harness.machine())
    print(harness.command(args, "steps", "repeats", "sizes"))
    runner = EpisodeRunner(config, 1, 1)
    ratio = gil_release(runner.simulation.model, config.physics.substeps, 200)
    print(
        f"GIL: a Python thread counts at {ratio:.2f}x its rate beside a sleep while "
        "Batch.step runs (~0 if it held the GIL)"
    )
    n_joints, n_modules = config.robot.n_joints, config.robot.n_segments
    n_inputs = config.policy.n_network_inputs(n_modules)
    rng = np.random.default_rng(0)
    print(f"CPU time per control step, medians of {args.repeats} {args.steps}-step episodes:")
    print(" B  controller  step (us)  native (us)  Python (us)  f = GIL-held share")
    found = []
    for size in (int(b) for b in args.sizes.split(",")):
        lane = EpisodeRunner(config, size, 1)
        weights = rng.normal(0.0, 0.3, (size, n_inputs, n_joints))
        policy = GaussianPolicy(weights, config.policy, deterministic=True)
        controllers = {
            "open-loop": lane.controller(make_feedback("open-loop", n_joints, size)[0]),
            "policy": lane.controller(NeuralFeedback(policy)),
        }
        times = {name: [] for name in controllers}
        for _ in range(args.repeats):
            for name, controller in controllers.items():
                times[name].append(shares(lane, controller, args.steps, v0))
        for name, values in times.items():
            total = statistics.median(t for t, _ in values) / args.steps * 1e6
            native = statistics.median(n for _, n in values) / args.steps * 1e6
            f = (total - native) / total
            found.append(f)
            print(
                f"{size:2d}  {name:10s} {total:10.1f} {native:12.1f} {total - native:12.1f}"
                f"  {f:.3f}"
            )
    f = max(found)
    print(f"projection from the largest f = {f:.3f}: lanes' speed-up on N cores")
    print("  N   Amdahl 1/(f + (1-f)/N)   GIL ceiling min(N, 1/f)")
    for n in CORES:
        print(f"{n:3d}   {1 / (f + (1 - f) / n):22.2f}   {min(n, 1 / f):23.2f}")


if __name__ == "__main__":
    main()
