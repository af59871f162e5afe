"""Step time of ``proleg/CaterpillarClimb-v0`` against bare ``mujoco.mj_step``, and Swimmer-v5's.

Run from the repository root (the training of others may share the cores: nice it)::

    PYTHONPATH=src nice -n 10 python benchmarks/bench_gym_env.py [--repeats 7] [--profile]

For each environment, the same trajectory is timed three ways, interleaved, and the median
over the repeats of the mean time per step is printed:

- ``bare``: write the controls into ``MjData.ctrl`` and call ``mujoco.mj_step(model, data,
  frame_skip)``: 25 for the caterpillar (one control step), 4 for Swimmer-v5;
- ``unwrapped``: ``env.unwrapped.step(action)``;
- ``make``: ``env.step(action)`` through ``gymnasium.make``'s wrappers (TimeLimit,
  OrderEnforcing, PassiveEnvChecker).

The caterpillar runs the open-loop gait (action zeros; bare replays its servo targets, so
both compute the same motion); Swimmer runs a fixed sequence of uniform random actions.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import statistics
import sys
import time

import gymnasium
import mujoco
import numpy as np

from proleg.envs.caterpillar_climb import ENV_ID, register_envs

#: The clock of ``_per_step_us`` (``--cpu-time``: the process's CPU clock, which on a
#: shared machine counts this process's time only, not the other jobs' too).
CLOCK = [time.perf_counter]


def _per_step_us(run, steps: int) -> float:
    clock = CLOCK[0]
    start = clock()
    run()
    return (clock() - start) / steps * 1e6


def _timers_caterpillar(steps: int):
    register_envs()
    env = gymnasium.make(ENV_ID)
    raw = env.unwrapped
    sim = raw.simulation
    model = sim.model
    data = mujoco.MjData(model)
    actuators = sim.index.actuator_ids
    zeros = np.zeros(raw.action_space.shape)
    targets = np.stack(
        [
            raw._controller.generator.joint_angles_rad(t, np.zeros((1, zeros.size)))[0]
            for t in range(steps)
        ]
    )
    substeps = sim.substeps

    def bare():
        mujoco.mj_resetData(model, data)
        for target in targets:
            data.ctrl[actuators] = target
            mujoco.mj_step(model, data, substeps)

    def unwrapped():
        raw.reset()
        for _ in range(steps):
            raw.step(zeros)

    def wrapped():
        env.reset()
        for _ in range(steps):
            env.step(zeros)

    return {"bare": bare, "unwrapped": unwrapped, "make": wrapped}, substeps, steps, env


def _timers_swimmer(steps: int):
    env = gymnasium.make("Swimmer-v5")
    raw = env.unwrapped
    model = raw.model
    bare_data = mujoco.MjData(model)
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, model.nu))
    frame_skip = raw.frame_skip

    def bare():
        mujoco.mj_resetData(model, bare_data)
        for action in actions:
            bare_data.ctrl[:] = action
            mujoco.mj_step(model, bare_data, frame_skip)

    def unwrapped():
        raw.reset(seed=0)
        for action in actions:
            raw.step(action)

    def wrapped():
        env.reset(seed=0)
        for action in actions:
            env.step(action)

    return {"bare": bare, "unwrapped": unwrapped, "make": wrapped}, frame_skip, steps, env


def main(argv: list[str] | None = None) -> None:
    """Print the medians, the overheads and (with --profile) where the caterpillar's time goes."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--caterpillar-steps", type=int, default=400)
    parser.add_argument("--swimmer-steps", type=int, default=2000)
    parser.add_argument("--profile", action="store_true", help="cProfile the caterpillar's step")
    parser.add_argument(
        "--cpu-time", action="store_true", help="the process's CPU clock, not the wall clock"
    )
    args = parser.parse_args(argv)
    if args.cpu_time:
        CLOCK[0] = time.process_time

    shown = sys.argv[1:] if argv is None else argv
    print("command: PYTHONPATH=src nice -n 10 python benchmarks/bench_gym_env.py", *shown)
    benches = {
        "CaterpillarClimb-v0": _timers_caterpillar(args.caterpillar_steps),
        "Swimmer-v5": _timers_swimmer(args.swimmer_steps),
    }
    times: dict[str, dict[str, list[float]]] = {name: {} for name in benches}
    for timers, *_ in benches.values():  # warm up
        for run in timers.values():
            run()
    for _ in range(args.repeats):
        for name, (timers, _, steps, _) in benches.items():
            for kind, run in timers.items():
                times[name].setdefault(kind, []).append(_per_step_us(run, steps))

    print(f"median of {args.repeats} repeats, microseconds per env step")
    header = f"{'env':<22}{'mj_steps':>9}{'bare':>10}{'unwrapped':>11}{'make':>10}"
    header += f"{'ratio unwr.':>13}{'ratio make':>12}{'over. unwr.':>13}{'over. make':>12}"
    print(header)
    for name, (_, frame_skip, _, _) in benches.items():
        med = {kind: statistics.median(values) for kind, values in times[name].items()}
        bare = med["bare"]
        print(
            f"{name:<22}{frame_skip:>9}{bare:>10.1f}{med['unwrapped']:>11.1f}{med['make']:>10.1f}"
            f"{med['unwrapped'] / bare:>13.3f}{med['make'] / bare:>12.3f}"
            f"{med['unwrapped'] - bare:>13.1f}{med['make'] - bare:>12.1f}"
        )
    print("ratio = env step / bare mj_step; over. = env step - bare mj_step (us)")

    if args.profile:
        timers = benches["CaterpillarClimb-v0"][0]
        profile = cProfile.Profile()
        profile.runcall(timers["unwrapped"])
        pstats.Stats(profile).sort_stats("tottime").print_stats(15)

    for *_, env in benches.values():
        env.close()


if __name__ == "__main__":
    main()
