"""What the pads' passive adhesion (``robot.pad_adhesion_per_contact_n``) does, measured.

Run:  python scripts/adhesion_measurements.py [--values 0,0.25,0.5,1,2]

For each adhesion value δ (N per contact point):
- contacts per pad at rest on flat ground, and the pull-off force per pad: a 2-segment
  robot pulled straight up by a force that grows at 5 N/s, the force at which it lifts
  2 mm, less its weight, over its 2 pads;
- the 46° incline: the 7-segment robot, servos at 0, on flat ground under gravity tilted by
  46° (the same as a 46° incline), how far its centre of mass slides in 2 s;
- what the touch sensors read at rest (the sum over the pads; the weight is 10.99 N);
- v0: the open-loop gait's speed on flat ground (``flat_speed``), and its ratio to δ = 0;
- the cost of a physics step: ``mj_step`` on the ``paper`` scenario with the open-loop
  gait's targets, median of 5 alternating repeats against δ = 0.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import mujoco
import numpy as np

from proleg.config import load_config
from proleg.shell.interrupts import run_script
from proleg.world.episode import flat_speed
from proleg.world.model import RobotIndex, build_model

G = 9.81


def _model(scenario: str, delta: float, *more: str) -> mujoco.MjModel:
    config = load_config(scenario, overrides=[f"robot.pad_adhesion_per_contact_n={delta}", *more])
    return build_model(config.robot, config.terrain, config.physics, config.episode.head_x_m)


def _settle(model: mujoco.MjModel, data: mujoco.MjData, seconds: float = 0.5) -> None:
    for _ in range(int(seconds / model.opt.timestep)):
        mujoco.mj_step(model, data)


def pull_off_per_pad(delta: float) -> tuple[int, float]:
    """(contacts per pad at rest, pull-off force per pad in N) of a 2-segment robot."""
    model = _model("flat", delta, "robot.n_segments=2")
    data = mujoco.MjData(model)
    _settle(model, data)
    index = RobotIndex.from_model(model)
    contacts = data.ncon / 2
    bodies = list(index.segment_body_ids)
    mass = float(sum(model.body_subtreemass[b] for b in bodies[:1]))
    z0 = float(data.subtree_com[index.root_body_id][2])
    rate_n_per_s, t = 5.0, 0.0
    while t < 20.0:
        force = rate_n_per_s * t
        for body in bodies:
            data.xfrc_applied[body, 2] = force / len(bodies)
        mujoco.mj_step(model, data)
        t += model.opt.timestep
        if data.subtree_com[index.root_body_id][2] - z0 > 0.002:
            return int(round(contacts)), (force - mass * G) / 2
    return int(round(contacts)), math.inf


def incline_slide_m(delta: float, degrees: float = 46.0, seconds: float = 2.0) -> float:
    """How far the robot's centre of mass slides down a ``degrees`` incline in ``seconds``."""
    model = _model("flat", delta)
    a = math.radians(degrees)
    model.opt.gravity[:] = [-G * math.sin(a), 0.0, -G * math.cos(a)]
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    index = RobotIndex.from_model(model)
    x0 = float(data.subtree_com[index.root_body_id][0])
    for _ in range(int(seconds / model.opt.timestep)):
        mujoco.mj_step(model, data)
    return x0 - float(data.subtree_com[index.root_body_id][0])


def touch_at_rest_n(delta: float) -> float:
    """The sum of the pads' touch readings with the robot at rest on flat ground."""
    model = _model("flat", delta)
    data = mujoco.MjData(model)
    _settle(model, data)
    return float(RobotIndex.from_model(model).pad_forces_n(data).sum())


def step_seconds(model: mujoco.MjModel, steps: int = 4000) -> float:
    """Wall time of ``steps`` mj_steps under the open-loop gait's targets."""
    data = mujoco.MjData(model)
    targets = np.sin(2 * np.pi * np.arange(steps)[:, None] / 500 + np.arange(model.nu)) * 0.35
    start = time.perf_counter()
    for target in targets:
        data.ctrl[:] = target
        mujoco.mj_step(model, data)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--values", default="0,0.25,0.5,1,2")
    args = parser.parse_args()
    values = [float(v) for v in args.values.split(",")]
    config = load_config("flat")
    v0 = {}
    print(
        "δ (N/contact) | contacts/pad | pull-off/pad (N) | slide on 46° in 2 s (m) | "
        "touch sum at rest (N) | v0 (m/s) | v0 / v0(δ=0)"
    )
    for delta in values:
        contacts, pull_off = pull_off_per_pad(delta)
        slide = incline_slide_m(delta)
        rest = touch_at_rest_n(delta)
        robot = load_config("flat", overrides=[f"robot.pad_adhesion_per_contact_n={delta}"]).robot
        v0[delta] = flat_speed(robot, config.physics, config.controller, config.reward.flat_steps)
        ratio = v0[delta] / v0[values[0]]
        print(
            f"{delta:g} | {contacts} | {pull_off:.2f} | {slide:.4f} | {rest:.2f} | "
            f"{v0[delta]:.5f} | {ratio:.3f}"
        )
    plain, sticky = _model("paper", 0.0), _model("paper", max(values))
    times: dict[str, list[float]] = {"0": [], "max": []}
    for _ in range(5):
        times["0"].append(step_seconds(plain))
        times["max"].append(step_seconds(sticky))
    t0, t1 = statistics.median(times["0"]), statistics.median(times["max"])
    print(
        f"mj_step on paper, 4000 steps, median of 5: δ = 0 {t0:.3f} s, "
        f"δ = {max(values):g} {t1:.3f} s, ratio {t1 / t0:.3f}"
    )


if __name__ == "__main__":
    run_script(main)
