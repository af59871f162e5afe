"""All cores for one seed: a population update's episodes in one batch against one by one.

Run:  python benchmarks/bench_population.py [--steps 400] [--population 8] [--repeats 3]

One seed, ``--population`` episodes of ``--steps`` control steps on ``climb``:
- ``reinforce``: the paper's learner, its episodes one after the other (batch 1);
- ``pgpe, 1 thread`` and ``pgpe, 2 threads``: one PGPE update, its P candidates side by
  side in one lockstep batch of P worlds.
Wall time per episode, median of ``--repeats``, the three interleaved; and the speed-up of
the batch over the sequential episodes. Issue 12's goals: 2 threads >= 1.9x one thread,
and a single-seed run close to the machine's physics limit.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import harness
from proleg.learning.trainer import Trainer


def per_episode_s(
    args: argparse.Namespace, kind: str, threads: int, steps: int, population: int
) -> float:
    """Wall time per episode of ``population`` episodes of one seed (training included)."""
    overrides = [
        f"episode.steps={steps}",
        f"reward.flat_steps={steps}",
        f"training.episodes={population}",
        f"training.checkpoint_every={population}",
    ]
    if kind != "reinforce":
        overrides += [f"learner.kind='{kind}'", f"learner.population={population}"]
    config = harness.world(args, *overrides)
    with tempfile.TemporaryDirectory() as folder:
        trainer = Trainer.create(config, [0], [Path(folder) / "run"], threads)
        start = time.perf_counter()
        trainer.train()
        return (time.perf_counter() - start) / population


def main() -> None:
    parser = harness.parser(__doc__, 400, 3)
    parser.add_argument("--population", type=int, default=8)
    args = parser.parse_args()
    learners = {
        "reinforce (one by one)": ("reinforce", 1),
        "pgpe, 1 thread": ("pgpe", 1),
        "pgpe, 2 threads": ("pgpe", 2),
    }
    cases = {
        name: lambda kind=kind, threads=threads: per_episode_s(
            args, kind, threads, args.steps, args.population
        )
        for name, (kind, threads) in learners.items()
    }
    median = harness.medians(harness.interleaved(cases, args.repeats))
    print(harness.command(args, "steps", "population", "repeats"))
    base = median["reinforce (one by one)"]
    print("| case | s per episode | speed-up over one by one |")
    print("| --- | ---: | ---: |")
    for name in cases:
        value = median[name]
        print(f"| {name} | {value:.3f} | {base / value:.2f}x |")
    one, two = (median[f"pgpe, {n}"] for n in ("1 thread", "2 threads"))
    print(f"2 threads over 1 thread at B = {args.population}: {one / two:.2f}x")


if __name__ == "__main__":
    main()
