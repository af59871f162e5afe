"""Medians and spreads of a multi-seed study, as a Markdown table for the report.

Run:  python scripts/study_summary.py RUN [RUN ...] [--no-evaluate] [--csv OUT.csv]

For each run folder: episodes done, the first training episode that crossed, how many
training episodes crossed, the final reward (mean of the last 20 episodes), and one
deterministic episode of its policy (Gaussian units removed, all seeds in one batch).
Then the median and the interquartile range over the seeds.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from proleg.formats.atomic_write import atomic_output
from proleg.learning.run_folder import RunFolder
from proleg.learning.studies import quartiles, summarize_training
from proleg.shell.interrupts import run_script
from proleg.world.episode import evaluate_policy_files


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--no-evaluate", action="store_true")
    parser.add_argument("--csv", help="also write the per-seed table here (for docs/)")
    args = parser.parse_args()
    rows = []
    for run in args.runs:
        summary = summarize_training(RunFolder(run).read_metrics())
        rows.append(
            {
                "run": run.name,
                "episodes": summary.episodes,
                "first": summary.first_crossing,
                "crossings": len(summary.crossing_episodes),
                "final": summary.final_reward,
                "best": summary.best_reward,
                "max_distance_m": summary.max_distance_m,
            }
        )
    evaluated = []
    if not args.no_evaluate and all(RunFolder(r).has_policy() for r in args.runs):
        config = RunFolder(args.runs[0]).read_config()
        evaluated = evaluate_policy_files(config, [RunFolder(r).policy for r in args.runs])
    print(
        "| run | episodes | first crossing | crossing episodes | final reward (last 20) "
        "| best reward | policy crosses | policy steps | policy reward |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for i, row in enumerate(rows):
        ev = evaluated[i] if evaluated else None
        print(
            f"| {row['run']} | {row['episodes']} | {row['first'] or '-'} | {row['crossings']} "
            f"| {row['final']:.3f} | {row['best']:.3f} | "
            f"{('yes' if ev.crossed else 'no') if ev else '-'} | "
            f"{(ev.steps_to_cross or '-') if ev else '-'} | "
            f"{f'{ev.reward:.3f}' if ev else '-'} |"
        )
    if args.csv:
        _write_csv(args.csv, rows, evaluated)
    firsts = [r["first"] for r in rows if r["first"]]
    print()
    print(
        f"seeds that crossed in training: {len(firsts)} of {len(rows)}; first crossing "
        f"median [IQR] over those: {quartiles(firsts)}"
    )
    print(f"final reward median [IQR]: {quartiles([r['final'] for r in rows])}")
    if evaluated:
        steps = [e.steps_to_cross for e in evaluated if e.crossed]
        print(
            f"deterministic policies that cross: {len(steps)} of {len(evaluated)}; steps "
            f"median [IQR]: {quartiles(steps)}; reward median [IQR]: "
            f"{quartiles([e.reward for e in evaluated])}"
        )


def _write_csv(path: str, rows: list[dict], evaluated: list) -> None:
    import csv

    with atomic_output(path) as temporary, open(temporary, "w", newline="") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(
            [
                "run", "episodes", "first_crossing", "crossing_episodes", "final_reward",
                "best_reward", "max_distance_m", "policy_crossed", "policy_steps_to_cross",
                "policy_reward", "policy_distance_m",
            ]
        )  # fmt: skip
        for i, row in enumerate(rows):
            ev = evaluated[i] if evaluated else None
            writer.writerow(
                [
                    row["run"], row["episodes"], row["first"] or "", row["crossings"],
                    f"{row['final']:.4f}", f"{row['best']:.4f}", f"{row['max_distance_m']:.3f}",
                    "" if ev is None else ev.crossed,
                    "" if ev is None else (ev.steps_to_cross or ""),
                    "" if ev is None else f"{ev.reward:.4f}",
                    "" if ev is None else f"{ev.distance_m:.3f}",
                ]
            )  # fmt: skip


if __name__ == "__main__":
    run_script(main)
