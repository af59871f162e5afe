"""Cost of the feedback targets (``controller.feedback``): the whole controller, per step.

Run:  python benchmarks/bench_feedback_targets.py [--steps 2000] [--repeats 5]

Per control step, ``Controller.step`` with the learned network as its high level (2J, 3J
or 4J outputs, random weights, Gaussian units on: what training runs) against the physics
of the batch (``physics.substeps`` of ``mj_step`` for each of the B worlds, one thread),
side by side in one process, medians of the repeats; the paper's ``["offset"]`` on the
sine first.
"""

from __future__ import annotations

import dataclasses

import numpy as np

import harness
from bench_generators import controller_seconds, physics_seconds, timing_setup
from proleg.control import Controller, GaussianPolicy, NeuralFeedback

#: (generator, targets)
ROWS = [
    ("sine", ("offset",)),
    ("sine", ("offset", "amplitude")),
    ("sine", ("offset", "amplitude", "phase_difference")),
    ("phase_oscillator", ("offset",)),
    ("phase_oscillator", ("offset", "phase")),
    ("phase_oscillator", ("offset", "amplitude", "phase_difference", "phase")),
    ("hopf", ("offset", "phase")),
    ("hopf", ("offset", "amplitude", "phase_difference", "phase")),
    ("matsuoka", ("offset", "phase")),
    ("matsuoka", ("offset", "amplitude", "phase")),
]


def main() -> None:
    args, config, model, substeps = timing_setup(__doc__)
    n_joints, n_modules = config.robot.n_joints, config.robot.n_segments
    rest_force_n = config.robot.total_mass_kg * 9.81 / n_modules
    print(harness.machine())
    print(harness.command(args, "steps", "repeats"))
    print(f"{'B':>2} {'generator':<17} {'targets':<44} {'µs':>7} {'physics µs':>10} {'%':>6}")
    for batch in (1, 4, 8):  # 4: a lane of one seed's ARS update on 2 threads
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
        median = harness.medians(times)
        physics = median["physics"]
        for generator, targets in controllers:
            whole = median[(generator, targets)]
            print(
                f"{batch:>2} {generator:<17} {','.join(targets):<44} {whole * 1e6:>7.1f} "
                f"{physics * 1e6:>10.0f} {100 * whole / physics:>5.1f}%"
            )


if __name__ == "__main__":
    main()
