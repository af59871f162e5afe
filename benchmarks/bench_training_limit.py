"""The default proleg train against this machine's physics limit (issue 12's goal: <= 1.15x).

Run:  python benchmarks/bench_training_limit.py [--episodes 16] [--seed 3]

The default learner (ARS, 8 candidates an update) trains ``--episodes`` episodes of one
seed on ``climb``: once on one thread under cProfile, whose time inside MuJoCo's native
``Batch.step`` is the physics of exactly these episodes on one core (the profile inflates
the Python around it, not the native call), then twice on 2 lanes (the default on 2
cores). The physics limit on both cores is half the one-core physics time; the ratio is
the 2-lane wall time over it.
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import statistics
import tempfile
import time
from pathlib import Path

import harness
from proleg.learning.trainer import Trainer


def train_s(args: argparse.Namespace, episodes: int, seed: int, threads: int) -> float:
    """Wall time of training ``episodes`` episodes of ``seed`` with the default learner."""
    config = harness.world(args, f"training.episodes={episodes}")
    with tempfile.TemporaryDirectory() as folder:
        trainer = Trainer.create(config, [seed], [Path(folder) / "run"], threads)
        start = time.perf_counter()
        trainer.train()
        return time.perf_counter() - start


def main() -> None:
    parser = harness.parser(__doc__)
    parser.add_argument("--episodes", type=int, default=16, help="a multiple of 8")
    parser.add_argument("--seed", type=int, default=3)
    args = parser.parse_args()
    profile = cProfile.Profile()
    profile.enable()
    one = train_s(args, args.episodes, args.seed, 1)
    profile.disable()
    stats = pstats.Stats(profile).stats  # type: ignore[attr-defined]
    physics = sum(v[3] for k, v in stats.items() if k[2] == "<built-in method mujoco._batch.step>")
    lanes = [train_s(args, args.episodes, args.seed, 2) for _ in range(2)]
    limit = physics / 2
    print(f"machine: {os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}")
    print(harness.command(args, "episodes", "seed"))
    print(f"1 thread, profiled: {one:.1f} s, of which Batch.step {physics:.1f} s")
    print(f"physics limit on 2 cores: {limit:.1f} s ({limit / args.episodes:.2f} s per episode)")
    print(
        f"2 lanes: {', '.join(f'{t:.1f}' for t in lanes)} s; ratio to the limit "
        f"{', '.join(f'{t / limit:.2f}' for t in lanes)} (median "
        f"{statistics.median(lanes) / limit:.2f})"
    )


if __name__ == "__main__":
    main()
