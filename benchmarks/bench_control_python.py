"""The Python of a control step alone: everything but the physics, on the CPU clock.

Run:  python benchmarks/bench_control_python.py [--steps 2000] [--repeats 15] [--sizes 1,4]

The physics call of the world (``mujoco.batch.Batch.step``) is replaced by one that does
nothing, after 40 control steps of the gait to leave the robot in a walking pose; what is
timed is then what a control step costs besides the physics: reading the pads, the
controller (eqs. 1-4), the servo targets written, MuJoCo's warning check and the Task's
terms. Each case is ``--steps`` control steps on the thread's CPU clock (which, on a
machine shared with other jobs, counts this thread's time only), and the least of
``--repeats`` is printed, in microseconds per control step:

- ``open loop``: ``StepKernel.step()``, the runner's loop body, the open-loop gait;
- ``policy``: the same with a deterministic policy of random weights (the population
  learners' candidates, ``NeuralFeedback``);
- ``gym env``: ``CaterpillarClimbEnv.step`` (unwrapped; B = 1 only): ``act``, the step's
  terms of eq. 10, ``sense``, the observation and the info.

Against the ~300 µs of physics per control step (``bench_runner.py``) this is the share
issue 29 asks to bring under 5 %.
"""

from __future__ import annotations

import time
import types

import numpy as np

import harness
from proleg.control import GaussianPolicy, NeuralFeedback
from proleg.world.episode import EpisodeRunner, flat_speed, make_feedback
from proleg.world.task import StepKernel


def _stub_physics(simulation) -> None:
    """Walk 40 control steps of physics, then make ``Batch.step`` do nothing."""
    simulation.batch.step(nstep=40 * simulation.substeps)
    simulation.batch = types.SimpleNamespace(step=lambda ids=None, nstep=1: None)


def _least_us(step, steps: int, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.thread_time()
        for _ in range(steps):
            step()
        best = min(best, time.thread_time() - start)
    return best / steps * 1e6


def main() -> None:
    parser = harness.parser(__doc__, 2000, 15)
    parser.add_argument("--sizes", default="1,4", help="worlds per batch B, comma-separated")
    args = parser.parse_args()
    config = harness.world(args)
    v0 = flat_speed(config.robot, config.physics, config.controller, config.reward.flat_steps)
    print(harness.machine())
    print(harness.command(args, "steps", "repeats", "sizes"))
    print(f"microseconds of CPU per control step besides the physics, least of {args.repeats}")
    n_joints, n_modules = config.robot.n_joints, config.robot.n_segments
    n_inputs = config.policy.n_network_inputs(n_modules)
    rng = np.random.default_rng(0)
    for size in (int(b) for b in args.sizes.split(",")):
        runner = EpisodeRunner(config, size, 1)
        _stub_physics(runner.simulation)
        weights = rng.normal(0.0, 0.3, (size, n_inputs, n_joints))
        policy = GaussianPolicy(weights, config.policy, deterministic=True)
        kernels = {
            "open loop": runner.controller(make_feedback("open-loop", n_joints, size)[0]),
            "policy": runner.controller(NeuralFeedback(policy)),
        }
        for name, controller in kernels.items():
            kernel = StepKernel(runner.simulation, controller, runner.task(v0, args.steps))
            controller.reset()
            kernel.task.reset(runner.simulation.com_view)
            us = _least_us(kernel.step, args.steps, args.repeats)
            print(f"  B = {size:2d}  {name:10s} {us:7.1f} us")
        if size == 1:
            us = _gym_env_us(v0, args.steps, args.repeats)
            print(f"  B =  1  {'gym env':10s} {us:7.1f} us")


def _gym_env_us(v0: float, steps: int, repeats: int) -> float:
    """``CaterpillarClimbEnv.step`` (unwrapped) under the open-loop action, physics stubbed."""
    from proleg.envs.caterpillar_climb import CaterpillarClimbEnv

    env = CaterpillarClimbEnv(flat_speed_m_per_s=v0)
    env.reset()
    _stub_physics(env.simulation)
    action = np.zeros(env.action_space.shape)
    return _least_us(lambda: env.step(action), steps, repeats)


if __name__ == "__main__":
    main()
