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

from proleg.config import read_config
from proleg.formats.atomic_write import atomic_output
from proleg.learning.checkpoint import list_checkpoints, load_checkpoint
from proleg.shell.interrupts import run_script
from proleg.world.episode import evaluate_weights


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--every", type=int, default=50, help="episodes between checkpoints")
    parser.add_argument("-o", "--output", type=Path, help="write the curve as a PNG")
    args = parser.parse_args()
    if args.every < 1:
        parser.error("--every must be >= 1")
    config = read_config(args.runs[0] / "config.toml")
    rows: list[tuple[int, int, np.ndarray]] = []  # (run index, episode, weights)
    for r, run in enumerate(args.runs):
        other = read_config(run / "config.toml")
        if (other.policy, other.controller, other.terrain) != (
            config.policy,
            config.controller,
            config.terrain,
        ):
            parser.error(f"{run}: trained with other policy, controller or terrain parameters")
        for path in list_checkpoints(run):
            checkpoint = load_checkpoint(path)
            if checkpoint.episode % args.every == 0:
                rows.append((r, checkpoint.episode, checkpoint.weights))
    if not rows:
        parser.error(f"no checkpoint at a multiple of {args.every} episodes")
    weights = np.stack([w for _, _, w in rows])
    results = evaluate_weights(config, weights, config.policy, config.controller)
    episodes = sorted({e for _, e, _ in rows})
    curve = []
    print("| episode | seeds | greedy policies that cross | median reward [min, max] |")
    print("| --- | --- | --- | --- |")
    for episode in episodes:
        picked = [res for (_, e, _), res in zip(rows, results, strict=True) if e == episode]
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
