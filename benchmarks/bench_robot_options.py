"""What the robot options of issue 11 cost: one physics step, and one episode.

Run:  python benchmarks/bench_robot_options.py [--repeats 7] [--steps 1000]

Worlds, all on ``climb`` with the default 2 ms timestep:
- ``world_v1``: no servo armature, no adhesion (the world before issue 11);
- ``armature``: the default robot (servo armature 3e-3 kg·m²);
- ``armature + adhesion``: the default robot with 1 N of pad adhesion per contact (the
  ``paper`` scenario's pads).

Two timings per world, interleaved (world_v1, armature, adhesion, world_v1, ...) so that a
noisy shared machine slows them alike, medians of ``--repeats``:
- the physics step: bare ``mujoco.mj_step`` calls on one world driven by the open-loop
  gait's joint targets (eq. 1, Table II), the contacts of a walking robot included;
- the episode: ``--steps`` control steps of the touch reflex through ``EpisodeRunner``
  (controller, sensors and task included).
Times are the process's CPU time (``time.process_time``: one thread), which a busy machine
disturbs less than wall time. Ratios are against ``world_v1``; the last column is the
adhesion's own cost (against ``armature``). The issue's bound: adhesion at most +20 % per
physics step.
"""

from __future__ import annotations

import argparse
import statistics
import time

import mujoco
import numpy as np

import harness
from proleg.world.episode import EpisodeRunner, make_feedback
from proleg.world.model import build_model

WORLDS = {
    "world_v1": ["robot.joint_armature_kgm2=0"],
    "armature": [],
    "armature + adhesion": ["robot.pad_adhesion_per_contact_n=1.0"],
}


def physics_step_us(args: argparse.Namespace, overrides: list[str], control_steps: int) -> float:
    """Mean CPU time of one ``mj_step`` (µs) of the open-loop gait on the world timed."""
    config = harness.world(args, *overrides)
    model = build_model(config.robot, config.terrain, config.physics, config.episode.head_x_m)
    data = mujoco.MjData(model)
    substeps = round(config.physics.control_step_s / config.physics.timestep_s)
    amplitude = np.deg2rad(config.controller.amplitude_deg)
    period = config.controller.period_steps
    phase = np.deg2rad(config.controller.phase_difference_deg) * np.arange(model.nu)
    mujoco.mj_forward(model, data)
    start = time.process_time()
    for t in range(control_steps):
        data.ctrl[:] = amplitude * np.sin(2 * np.pi * t / period - phase)
        for _ in range(substeps):
            mujoco.mj_step(model, data)
    return (time.process_time() - start) / (control_steps * substeps) * 1e6


def episode_s(args: argparse.Namespace, overrides: list[str], control_steps: int) -> float:
    """CPU time (s) of ``control_steps`` of the reflex on the world timed (``EpisodeRunner``)."""
    config = harness.world(args, *overrides, f"episode.steps={control_steps}")
    runner = EpisodeRunner(config, 1, 1)
    feedback, _ = make_feedback("reflex", config.robot.n_joints, 1)
    controller = runner.controller(feedback)
    start = time.process_time()
    runner.run(controller, flat_speed_m_per_s=1.0)
    return time.process_time() - start


def main() -> None:
    args = harness.parser(__doc__, 1000, 7, "control steps per timing").parse_args()
    step = {name: [] for name in WORLDS}
    episode = {name: [] for name in WORLDS}
    for _ in range(args.repeats):
        for name, overrides in WORLDS.items():
            step[name].append(physics_step_us(args, overrides, args.steps))
            episode[name].append(episode_s(args, overrides, args.steps))
    print(harness.command(args, "repeats", "steps"))
    step_median, episode_median = harness.medians(step), harness.medians(episode)
    base_step, base_episode = step_median["world_v1"], episode_median["world_v1"]
    print("| world | mj_step (µs) | ratio | episode (s) | ratio |")
    print("| --- | ---: | ---: | ---: | ---: |")
    for name in WORLDS:
        s, e = step_median[name], episode_median[name]
        print(f"| {name} | {s:.1f} | {s / base_step:.3f} | {e:.2f} | {e / base_episode:.3f} |")
    own = [a / b for a, b in zip(step["armature + adhesion"], step["armature"], strict=True)]
    print(f"adhesion's own cost per mj_step (paired ratios): median {statistics.median(own):.3f}")


if __name__ == "__main__":
    main()
