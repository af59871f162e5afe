"""Cost of each rhythm generator against a physics control step, for batches of 1 and 8.

Run:  python benchmarks/bench_generators.py [--steps 2000] [--repeats 5]

Side by side in one process, alternating, medians of the repeats, per control step:
- generator: ``generator.step(t)`` alone (``controller.generator``: sine, phase_oscillator,
  hopf, matsuoka), for B robots at once; undriven (an ODE generator replays its free run)
  and driven (``modulate`` before every step: it integrates every row, as under phase
  feedback or the tegotae rule);
- controller: the whole ``Controller.step`` (sensor filter, open-loop high level,
  behaviour adapter, generator) on every pad at its rest force; also with the local rules
  on the generator as the high level (``tegotae`` on the phase oscillators,
  ``touch-amplitude`` on the sine), whose generator column is their generator alone;
- physics: ``mujoco.mj_step(model, data, substeps)`` (25 substeps of 2 ms) for each of the
  B worlds in turn, one thread, on the default scenario ``climb``'s model (``--scenario``);
  with threads the batch's physics is faster by at most the number of cores.
The goal (issue 13): the controller stays under 10 % of the physics of a control step.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import mujoco
import numpy as np

import harness
from proleg.config import Config
from proleg.control import GENERATOR_NAMES, Controller
from proleg.world.episode import EpisodeRunner, make_feedback


def generator_seconds(controller: Controller, steps: int, driven: bool = False) -> float:
    """Per step: ``steps`` calls of the controller's generator from step 0.

    Undriven, an ODE generator replays its free run (``generators._FreeRun``); ``driven``
    calls ``modulate`` with a frequency factor of 1 before each step, which makes it
    integrate every row (the cost under phase feedback; None for the sine, which has no
    ``modulate``).
    """
    generator = controller.generator
    modulate = getattr(generator, "modulate", None)
    if driven and modulate is None:
        return float("nan")
    ones = np.ones((controller.batch_size, controller.n_joints))
    generator.reset()
    start = time.perf_counter()
    for t in range(steps):
        if driven:
            modulate(frequency_scale=ones)
        generator.step(t)
    return (time.perf_counter() - start) / steps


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


def timing_setup(doc: str | None) -> tuple[argparse.Namespace, Config, mujoco.MjModel, int]:
    """The options (``--steps``, ``--repeats``, the harness's world), described by ``doc``'s
    first line; the world's config (``climb`` by default), its compiled model and the
    physics substeps."""
    args = harness.parser(doc, 2000, 5, "control steps per repeat").parse_args()
    config = harness.world(args)
    runner = EpisodeRunner(config, 1, 1)
    return args, config, runner.simulation.model, config.physics.substeps


def main() -> None:
    args, config, model, substeps = timing_setup(__doc__)
    n_joints, n_modules = config.robot.n_joints, config.robot.n_segments
    physics_steps = max(1, args.steps // 10)
    print(harness.machine())
    print(harness.command(args, "steps", "repeats"))
    print("per control step, medians of the repeats (µs); % of the physics of that batch")
    print(
        f"{'B':>2} {'generator':<17} {'generator µs':>12} {'driven µs':>9} "
        f"{'controller µs':>13} {'physics µs':>10} {'generator %':>11} {'driven %':>8} "
        f"{'controller %':>12}"
    )
    rest_force_n = config.robot.total_mass_kg * 9.81 / n_modules
    rows = [(kind, kind, "open-loop") for kind in GENERATOR_NAMES]
    rows += [
        ("tegotae", "phase_oscillator", "tegotae"),
        ("touch-amplitude", "sine", "touch-amplitude"),
    ]
    for batch in (1, 8):
        controllers = {
            label: Controller(
                dataclasses.replace(config.controller, generator=kind),
                n_joints,
                n_modules,
                make_feedback(
                    rule,
                    n_joints,
                    batch,
                    robot=config.robot,
                    gravity_m_per_s2=config.physics.gravity_m_per_s2,
                )[0],
                batch,
            )
            for label, kind, rule in rows
        }
        times: dict[str, list[float]] = {"physics": []}
        for kind in controllers:
            times[f"{kind} generator"], times[f"{kind} controller"] = [], []
            times[f"{kind} driven"] = []
        for _ in range(args.repeats):
            times["physics"].append(physics_seconds(model, batch, physics_steps, substeps))
            for kind, controller in controllers.items():
                times[f"{kind} generator"].append(generator_seconds(controller, args.steps))
                times[f"{kind} driven"].append(generator_seconds(controller, args.steps, True))
                times[f"{kind} controller"].append(
                    controller_seconds(controller, args.steps, rest_force_n)
                )
        median = harness.medians(times)
        physics = median["physics"]
        for kind in controllers:
            generator = median[f"{kind} generator"]
            driven = median[f"{kind} driven"]
            whole = median[f"{kind} controller"]
            print(
                f"{batch:>2} {kind:<17} {generator * 1e6:>12.1f} {driven * 1e6:>9.1f} "
                f"{whole * 1e6:>13.1f} {physics * 1e6:>10.0f} {100 * generator / physics:>10.1f}% "
                f"{100 * driven / physics:>7.1f}% {100 * whole / physics:>11.1f}%"
            )


if __name__ == "__main__":
    main()
