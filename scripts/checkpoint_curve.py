"""The deterministic policy's learning curve: one greedy episode per checkpoint.

Run:  python scripts/checkpoint_curve.py RUN [RUN ...] [--every 50] [-o curve.png]

Training episodes are run with exploration (noise on the outputs, or perturbed weights), so
their reward understates the policy being learned. This loads every checkpoint whose
episode is a multiple of ``--every`` from each run folder, removes the Gaussian units, and
runs one episode of each on the run's own scenario, all in one lockstep batch. It prints,
per episode count, how many seeds' greedy policies cross and their median reward, and with
``-o`` plots the curve (median and the range over seeds).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from proleg.formats.atomic_write import atomic_output
from proleg.learning.studies import checkpoint_curve
from proleg.shell.interrupts import run_script


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--every", type=int, default=50, help="episodes between checkpoints")
    parser.add_argument("-o", "--output", type=Path, help="write the curve as a PNG")
    args = parser.parse_args()
    if args.every < 1:
        parser.error("--every must be >= 1")
    try:
        points = checkpoint_curve(args.runs, args.every)
    except ValueError as error:
        parser.error(str(error))
    curve = []
    print("| episode | seeds | greedy policies that cross | median reward [min, max] |")
    print("| --- | --- | --- | --- |")
    for point in points:
        episode, picked = point.episode, point.results
        rewards = np.array([res.reward for res in picked])
        crossed = sum(res.crossed for res in picked)
        steps = sorted(res.steps_to_cross for res in picked if res.crossed)
        fastest = f" (fastest {steps[0]} steps)" if steps else ""
        print(
            f"| {episode} | {len(picked)} | {crossed}{fastest} | {np.median(rewards):.3f} "
            f"[{rewards.min():.3f}, {rewards.max():.3f}] |"
        )
        curve.append((episode, np.median(rewards), rewards.min(), rewards.max(), crossed))
    if args.output is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        data = np.array(curve)
        fig, ax = plt.subplots(figsize=(6.4, 3.6), layout="constrained")
        ax.fill_between(data[:, 0], data[:, 2], data[:, 3], alpha=0.25, label="range over seeds")
        ax.plot(data[:, 0], data[:, 1], marker="o", label="median")
        ax.set_xlabel("training episodes")
        ax.set_ylabel("greedy episode reward (eq. 10)")
        ax.set_title("deterministic policy at each checkpoint")
        ax.legend(loc="upper left")
        with atomic_output(args.output) as temporary:
            fig.savefig(temporary, dpi=120)
        print(f"wrote {args.output}")


if __name__ == "__main__":
    run_script(main)
