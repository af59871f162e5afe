"""Cost of the feedback targets (``controller.feedback``): the whole controller, per step.

Run:  python benchmarks/bench_feedback_targets.py [--steps 2000] [--repeats 5]

Per control step, ``Controller.step`` with the learned network as its high level (2J, 3J
or 4J outputs, random weights, Gaussian units on: what training runs) against the physics
of the batch (``physics.substeps`` of ``mj_step`` for each of the B worlds, one thread),
side by side in one process, medians of the repeats; the paper's ``["offset"]`` on the
sine first.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import statistics
import time

import mujoco
import numpy as np

from proleg.config import load_config
from proleg.control import Controller, GaussianPolicy, NeuralFeedback
from proleg.world.episode import EpisodeRunner

#: (generator, targets)
ROWS = [
    ("sine", ("offset",)),
    ("sine", ("offset", "amplitude")),
    ("sine", ("offset", "amplitude", "phase_difference")),
    ("phase_oscillator", ("offset",)),
    ("phase_oscillator", ("offset", "amplitude", "phase_difference", "phase")),
    ("hopf", ("offset", "amplitude", "phase_difference", "phase")),
    ("matsuoka", ("offset", "amplitude", "phase")),
]


def controller_seconds(controller: Controller, steps: int, force_n: float) -> float:
    """Per step: ``steps`` whole controller steps, every pad at ``force_n``."""
    force = np.full((controller.batch_size, controller.n_modules), force_n)
    controller.reset()
    start = time.perf_counter()
    for _ in range(steps):
        controller.step(force)
    return (time.perf_counter() - start) / steps


def physics_seconds(model: mujoco.MjModel, batch: int, steps: int, substeps: int) -> float:
    """Per control step: ``mj_step`` of ``substeps`` for each of ``batch`` worlds, in turn."""
    datas = [mujoco.MjData(model) for _ in range(batch)]
    ctrl = np.zeros(model.nu)
    start = time.perf_counter()
    for t in range(steps):
        ctrl[:] = 0.35 * np.sin(2 * np.pi * t / 20 + np.arange(1, model.nu + 1) * 2.094)
        for data in datas:
            data.ctrl[:] = ctrl
            mujoco.mj_step(model, data, substeps)
    return (time.perf_counter() - start) / steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="control steps per repeat")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    config = load_config("climb")
    runner = EpisodeRunner(config, 1, 1)
    model, substeps = runner.simulation.model, config.physics.substeps
    n_joints, n_modules = config.robot.n_joints, config.robot.n_segments
    rest_force_n = config.robot.total_mass_kg * 9.81 / n_modules
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"load {os.getloadavg()[0]:.2f}, mujoco {mujoco.__version__}, numpy {np.__version__}"
    )
    print(
        f"command: python benchmarks/bench_feedback_targets.py --steps {args.steps} "
        f"--repeats {args.repeats}"
    )
    print(f"{'B':>2} {'generator':<17} {'targets':<44} {'µs':>7} {'physics µs':>10} {'%':>6}")
    for batch in (1, 8):
        controllers = {}
        for generator, targets in ROWS:
            control = dataclasses.replace(config.controller, generator=generator, feedback=targets)
            rngs = [np.random.default_rng(b) for b in range(batch)]
            policy = GaussianPolicy.random(n_modules, n_joints * len(targets), config.policy, rngs)
            controllers[(generator, targets)] = Controller(
                control, n_joints, n_modules, NeuralFeedback(policy), batch
            )
        times: dict[object, list[float]] = {"physics": []}
        for _ in range(args.repeats):
            times["physics"].append(physics_seconds(model, batch, args.steps // 10, substeps))
            for key, controller in controllers.items():
                times.setdefault(key, []).append(
                    controller_seconds(controller, args.steps, rest_force_n)
                )
        physics = statistics.median(times["physics"])
        for generator, targets in controllers:
            whole = statistics.median(times[(generator, targets)])
            print(
                f"{batch:>2} {generator:<17} {','.join(targets):<44} {whole * 1e6:>7.1f} "
                f"{physics * 1e6:>10.0f} {100 * whole / physics:>5.1f}%"
            )


if __name__ == "__main__":
    main()
