"""Cost of the inertial sensor per control step, against the physics, for batches of 1 and 8.

Run:  python benchmarks/bench_imu.py [--steps 400] [--repeats 5]

Side by side in one process, alternating, medians of the repeats, per control step, on the
default scenario ``climb`` (``--scenario``) under the open-loop gait, one thread:
- physics: ``Simulation.step`` (25 substeps of 2 ms for every world) without and with
  ``robot.imu`` (MuJoCo then computes the accelerometers' body accelerations,
  ``mj_rnePostConstraint``, in every substep);
- read: ``Simulation.imu()``, the (B, I, 3) accelerometers and gyros out of sensordata;
- filter: ``ImuFilter.update``, noise and bias (one draw per world) and the pitch filter;
- controller: the whole ``Controller.step`` with a policy on S (no IMU) against one on
  [S, pitch] (its IMU filter included).
"""

from __future__ import annotations

import argparse
import platform

import numpy as np

import harness
from proleg.control import GaussianPolicy, NeuralFeedback
from proleg.world.episode import EpisodeRunner
from proleg.world.simulation import Simulation

per_step = harness.per_call


def physics_seconds(args: argparse.Namespace, batch: int, steps: int, imu: bool) -> float:
    """``Simulation.step`` of B worlds at rest targets, with or without the IMU sensors."""
    config = harness.world(args, f"robot.imu={str(imu).lower()}")
    sim = Simulation(config.robot, config.terrain, config.physics, 0.75, batch, nthread=1)
    target = np.zeros((batch, config.robot.n_joints))
    return per_step(lambda t: sim.step(target), steps)


def imu_seconds(args: argparse.Namespace, batch: int, steps: int) -> dict[str, float]:
    """Reading the IMUs, filtering them, and the controller on S against [S, pitch]."""
    config = harness.world(args, "robot.imu=true")
    sim = Simulation(config.robot, config.terrain, config.physics, 0.75, batch, nthread=1)
    out = {"read": per_step(lambda t: sim.imu(), steps)}
    imu_filter = EpisodeRunner(config, batch, 1).imu_filter()
    imu_filter.reset()
    reading = sim.imu()
    out["filter"] = per_step(lambda t: imu_filter.update(*reading), steps)
    force = sim.pad_forces_n()
    for imu, inputs in (("false", '"module_state"'), ("true", '["module_state", "pitch"]')):
        with_inputs = harness.world(args, f"robot.imu={imu}", f"policy.inputs={inputs}")
        rows = with_inputs.policy.n_network_inputs(with_inputs.robot.n_segments)
        weights = np.full((batch, rows, with_inputs.robot.n_joints), 0.1)
        policy = GaussianPolicy(weights, with_inputs.policy, None, deterministic=True)
        control = EpisodeRunner(with_inputs, batch, 1).controller(NeuralFeedback(policy))
        control.reset()
        name = "controller, S (no IMU)" if imu == "false" else "controller, [S, pitch] + filter"
        out[name] = per_step(lambda t, c=control: c.step(force, reading), steps)
    return out


def measure(args: argparse.Namespace, batch: int, steps: int) -> dict[str, float]:
    """One repeat of every quantity for B = ``batch``, seconds per control step."""
    return {
        "physics, imu off": physics_seconds(args, batch, steps, False),
        "physics, imu on": physics_seconds(args, batch, steps, True),
        **imu_seconds(args, batch, steps),
    }


def main() -> None:
    args = harness.parser(__doc__, 400, 5).parse_args()
    print(f"{platform.processor() or platform.machine()}, python {platform.python_version()}")
    for batch in (1, 8):
        runs = [measure(args, batch, args.steps) for _ in range(args.repeats)]
        medians = harness.medians({k: [r[k] for r in runs] for k in runs[0]})
        physics = medians["physics, imu off"]
        print(f"B = {batch}: per control step (median of {args.repeats} x {args.steps} steps)")
        for name, seconds in medians.items():
            print(
                f"  {name:<34} {seconds * 1e6:9.1f} µs  {100 * seconds / physics:6.2f} % of physics"
            )


if __name__ == "__main__":
    main()
