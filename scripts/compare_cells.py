"""The comparison table of a sweep's cells: training, perturbed crossings, the first hill.

Run:  python scripts/compare_cells.py SWEEP_DIR --perturbed WORLDS.csv [...]
          [--csv-prefix docs/data/learners_climb/learners_climb] [--crest-m 1.0]
          [--reward-at 200 ...]

For each cell of a sweep folder (``OUT/<cell>/<scenario>__<seed>``) and each of its seeds:
the first training episode that crossed, how many crossed, the final reward (mean of the
last 20 episodes), the share of training episodes in which the head never got past the
first hill's crest (``distance_m < --crest-m``; on ``climb`` the first crest is 1.0 m
ahead of the head's start), the training's wall time, and the deterministic policy over
the perturbed worlds of ``scripts/perturbed_study.py`` (its per-world CSVs, whose
``controller`` column names the run folder; world 0 is the nominal world, whose reward
is the policy's own: a population learner's training reward is its candidates'), and with
``--reward-at N`` the training reward at episode N (the mean of episodes N - 19 to N, as the
paper's Fig. 6 reads it; empty if the run is shorter) in a column ``reward_at_N``. Writes one
per-seed CSV per cell (``PREFIX_<cell>.csv``) and prints the table in Markdown, medians
[IQR] over the seeds.
"""

from __future__ import annotations

import argparse
import csv
import statistics
from pathlib import Path

from proleg.formats.atomic_write import atomic_output
from proleg.learning.run_folder import RunFolder
from proleg.learning.studies import FINAL_EPISODES, quartiles, summarize_training
from proleg.shell.interrupts import run_script


def perturbed_worlds(paths: list[Path]) -> dict[str, list[dict[str, str]]]:
    """The per-world rows of perturbed studies, by the run folder's last two parts."""
    worlds: dict[str, list[dict[str, str]]] = {}
    for path in paths:
        with open(path, newline="") as handle:
            for row in csv.DictReader(handle):
                key = "/".join(Path(row["controller"]).parts[-2:])
                worlds.setdefault(key, []).append(row)
    return worlds


def worlds_of(run: Path, worlds: dict[str, list[dict[str, str]]]) -> list[dict[str, str]]:
    """The perturbed worlds of a run folder, by its own path or by the one it links to.

    A cell folder may hold links to runs trained elsewhere (a study reused as a cell).
    """
    key = "/".join(run.parts[-2:])
    if key in worlds:
        return worlds[key]
    return worlds.get("/".join(run.resolve().parts[-2:]), [])


def reward_at(metrics: list[dict[str, str]], episode: int) -> float | str:
    """The mean training reward of the 20 episodes ending at ``episode`` ('' if not reached)."""
    if episode > len(metrics):
        return ""
    last = [float(m["reward"]) for m in metrics[max(0, episode - FINAL_EPISODES) : episode]]
    return round(statistics.fmean(last), 4)


def seed_row(
    run: Path, worlds: list[dict[str, str]], crest_m: float, at: tuple[int, ...] = ()
) -> dict[str, object]:
    """One seed's line of the per-cell CSV."""
    with open(RunFolder(run).metrics, newline="") as handle:
        metrics = list(csv.DictReader(handle))
    summary = summarize_training(metrics)
    stuck = sum(float(m["distance_m"]) < crest_m for m in metrics) / len(metrics)
    steps = [int(w["steps_to_cross"]) for w in worlds if w["crossed"] == "True"]
    nominal = next((w for w in worlds if w["world"] == "0"), None)
    return {
        "run": "/".join(run.parts[-2:]),
        "episodes": summary.episodes,
        "first_crossing": "" if summary.first_crossing is None else summary.first_crossing,
        "crossing_episodes": len(summary.crossing_episodes),
        "final_reward": round(summary.final_reward, 4),
        "stuck_share": round(stuck, 3),
        "wall_s": round(sum(float(m["wall_s"]) for m in metrics), 1),
        "nominal_crossed": "" if nominal is None else nominal["crossed"],
        "nominal_steps_to_cross": "" if nominal is None else nominal["steps_to_cross"],
        "nominal_reward": "" if nominal is None else nominal.get("reward", ""),
        "perturbed_worlds": len(worlds),
        "perturbed_crossed": len(steps),
        "perturbed_median_steps": statistics.median(steps) if steps else "",
        "perturbed_within_3200": sum(s <= 3200 for s in steps),
    } | {f"reward_at_{n}": reward_at(metrics, n) for n in at}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweep", type=Path, help="the sweep's output folder")
    parser.add_argument("--perturbed", nargs="*", type=Path, default=[])
    parser.add_argument("--csv-prefix", help="write PREFIX_<cell>.csv per cell")
    parser.add_argument("--crest-m", type=float, default=1.0)
    parser.add_argument("--cells", nargs="*", help="these cells, in this order")
    parser.add_argument(
        "--reward-at",
        type=int,
        action="append",
        default=[],
        metavar="N",
        help="a CSV column: the training reward at episode N (mean of the 20 up to N)",
    )
    args = parser.parse_args()
    if any(n < 1 for n in args.reward_at):
        parser.error("--reward-at N: N is an episode number, 1 or more")
    worlds = perturbed_worlds(args.perturbed)
    cells = args.cells or sorted(p.name for p in args.sweep.iterdir() if p.is_dir())
    print(
        "| cell | seeds crossing in training | first crossing: median [IQR] | final reward "
        "| episodes stuck before the first crest | policy crosses, perturbed worlds "
        "| of those within 3200 steps | steps to cross: median | policy's reward, nominal world "
        "| wall time per seed (min) |"
    )
    print("| --- | ---: | --- | --- | --- | ---: | ---: | ---: | --- | ---: |")
    for cell in cells:
        runs = sorted(p for p in (args.sweep / cell).iterdir() if RunFolder(p).metrics.is_file())
        rows = [
            seed_row(r, worlds_of(r, worlds), args.crest_m, tuple(args.reward_at)) for r in runs
        ]
        if args.csv_prefix:
            path = Path(f"{args.csv_prefix}_{cell}.csv")
            with atomic_output(path) as temporary, open(temporary, "w", newline="") as handle:
                writer = csv.DictWriter(handle, fieldnames=list(rows[0]), lineterminator="\n")
                writer.writeheader()
                writer.writerows(rows)
        firsts = [int(r["first_crossing"]) for r in rows if r["first_crossing"] != ""]
        nominal = [float(r["nominal_reward"]) for r in rows if r["nominal_reward"] != ""]
        total = sum(int(r["perturbed_worlds"]) for r in rows)
        crossed = sum(int(r["perturbed_crossed"]) for r in rows)
        within = sum(int(r["perturbed_within_3200"]) for r in rows)
        steps = [
            int(w["steps_to_cross"])
            for r in runs
            for w in worlds_of(r, worlds)
            if w["crossed"] == "True"
        ]
        print(
            f"| {cell} | {len(firsts)} / {len(rows)} | {quartiles(firsts)} "
            f"| {quartiles([float(r['final_reward']) for r in rows])} "
            f"| {quartiles([float(r['stuck_share']) for r in rows], 2)} "
            f"| {crossed} / {total} | {within} / {total} "
            f"| {statistics.median(steps) if steps else '-'} "
            f"| {quartiles(nominal) if nominal else '-'} "
            f"| {statistics.median(float(r['wall_s']) for r in rows) / 60:.0f} |"
        )


if __name__ == "__main__":
    run_script(main)
