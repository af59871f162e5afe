"""The reward landscape along the learned direction: w = s · w* from the open loop to past w*.

Run:  python scripts/reward_landscape.py RUN [RUN ...] [--scales 0:1.5:0.1] \
          [--csv OUT.csv] [-o landscape.png]

For each run folder's trained weights w* (``policy.json``), one deterministic episode
(Gaussian units removed) at each scale s of the segment w = s w*, on the run's own
scenario, all (run, s) pairs in one lockstep batch. s = 0 is the open loop (all λ = 0,
so Ω stays 0), s = 1 the trained policy. The table shows, per s, each run's reward and
whether it crosses: a plateau at the open loop's reward up to a cliff says that the
gradient learners search without a signal until one draw lands past the cliff, which is
what sets the episode of the first crossing (issue 12's "what limits it").
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from _csv_rows import write_rows
from proleg.formats.atomic_write import atomic_output
from proleg.formats.policy_file import load_policy
from proleg.learning.run_folder import RunFolder
from proleg.learning.studies import parse_scales, reward_landscape
from proleg.shell.interrupts import run_script


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--scales", default="0:1.5:0.1", help="START:STOP:STEP or a list")
    parser.add_argument("--csv", help="write one row per (run, scale) here")
    parser.add_argument("-o", "--output", type=Path, help="write the landscape as a PNG")
    args = parser.parse_args()
    try:
        scales = parse_scales(args.scales)
    except ValueError as error:
        parser.error(str(error))
    config = RunFolder(args.runs[0]).read_config()
    if any(RunFolder(run).read_config().terrain != config.terrain for run in args.runs):
        parser.error("the runs were trained on different terrains: give one study's runs")
    files = [load_policy(RunFolder(run).policy) for run in args.runs]
    try:
        landscape = reward_landscape(config, files, scales)
    except ValueError as error:
        parser.error(str(error))
    rows = []
    for run, results in zip(args.runs, landscape, strict=True):
        for scale, result in zip(scales, results, strict=True):
            rows.append(
                {
                    "run": str(run),
                    "scale": float(scale),
                    "reward": round(result.reward, 4),
                    "crossed": result.crossed,
                    "steps_to_cross": result.steps_to_cross if result.crossed else "",
                    "distance_m": round(result.distance_m, 4),
                }
            )
    header = " | ".join(run.name for run in args.runs)
    print(f"| s | {header} |")
    print("| --- |" + " --- |" * len(args.runs))
    for k, scale in enumerate(scales):
        cells = []
        for r in range(len(args.runs)):
            row = rows[r * len(scales) + k]
            mark = f" x{row['steps_to_cross']}" if row["crossed"] else ""
            cells.append(f"{row['reward']:.3f}{mark}")
        print(f"| {scale:.2f} | " + " | ".join(cells) + " |")
    if args.csv:
        write_rows(args.csv, rows)
    if args.output is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6.4, 3.6), layout="constrained")
        for r, run in enumerate(args.runs):
            part = rows[r * len(scales) : (r + 1) * len(scales)]
            reward = np.array([row["reward"] for row in part])
            crossed = np.array([row["crossed"] for row in part])
            (line,) = ax.plot(scales, reward, marker=".", label=run.name.split("__")[1])
            ax.plot(scales[crossed], reward[crossed], "o", color=line.get_color(), mfc="none")
        ax.axvline(1.0, color="grey", lw=0.8, ls=":")
        ax.set_xlabel("s (w = s · w*; 0 = open loop, 1 = trained policy)")
        ax.set_ylabel("deterministic episode reward (eq. 10)")
        ax.set_title("reward along the learned direction (circles: crosses)")
        ax.legend(title="seed", fontsize="small", ncols=2)
        with atomic_output(args.output) as temporary:
            fig.savefig(temporary, dpi=120)
        print(f"wrote {args.output}")


if __name__ == "__main__":
    run_script(main)
