"""Crossing rates over perturbed worlds: a study's policies and the reference controllers.

Run:  python scripts/perturbed_study.py [RUN ...] --scenario climb --episodes 20 \
          [--friction-spread 0.1 --mass-spread 0.1 --armature-max 0.003 --jitter 0.1]
          [--seed 0] [--references] [--set SECTION.KEY=VALUE ...] [--csv OUT.csv]

The worlds are ``proleg evaluate``'s (``proleg.world.perturbation.perturbed_worlds``,
seed 0): the nominal world first, then N - 1 with the start shifted by up to ±jitter,
friction and masses scaled by 1 ± spread and the servo armature raised by up to
``--armature-max``. In each world the deterministic policies of all RUNs (one study: the
same controller settings) run in one lockstep batch, and with ``--references`` the open
loop and the touch reflex run too. Rewards use the nominal world's v0. A world whose
batch diverges runs again controller by controller, as in ``proleg evaluate``
(``proleg.learning.studies``): only a controller that diverges alone counts as diverged.
One CSV row per (controller, world); the summary per controller on standard error:
crossing rate, median steps to cross. The defaults are the standard set
(``STANDARD_PERTURBATION``, ``proleg evaluate --perturbed``): 20 worlds, jitter 0.1,
friction and mass spread 0.1, armature up to 0.003.
"""

from __future__ import annotations

import argparse
import csv
import statistics
import sys
from pathlib import Path

import numpy as np

from proleg.config import load_config
from proleg.control import Controller, GaussianPolicy, NeuralFeedback
from proleg.formats.atomic_write import atomic_output
from proleg.formats.policy_file import load_policy
from proleg.learning.run_folder import RunFolder
from proleg.learning.studies import Entrants, evaluate_in_worlds, nominal_flat_speed
from proleg.shell.interrupts import run_script
from proleg.world.episode import EpisodeRunner, make_feedback
from proleg.world.perturbation import (
    STANDARD_EPISODES,
    STANDARD_PERTURBATION,
    PerturbationRanges,
    PerturbedWorld,
    perturbed_worlds,
)

REFERENCES = ("open-loop", "reflex")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="*", type=Path, help="run folders of one study")
    parser.add_argument("--scenario", help="default: the first run's (or climb)")
    standard = STANDARD_PERTURBATION
    parser.add_argument("--episodes", type=int, default=STANDARD_EPISODES)
    parser.add_argument("--jitter", type=float, default=standard.start_shift_m)
    parser.add_argument("--friction-spread", type=float, default=standard.friction_spread)
    parser.add_argument("--mass-spread", type=float, default=standard.mass_spread)
    parser.add_argument("--armature-max", type=float, default=standard.armature_max_kgm2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--references", action="store_true", help="open loop and reflex too")
    parser.add_argument("--csv", help="write the per-world rows here")
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="override one value of the world (repeatable); with RUNs the robot section "
        "is then the scenario's with these values, not the run's",
    )
    args = parser.parse_args()
    if args.runs:
        config = RunFolder(args.runs[0]).read_config()
        if args.scenario or args.overrides:
            world = load_config(args.scenario or config.scenario.name, overrides=args.overrides)
            robot = world.robot if args.overrides else config.robot
            config = world.replace(robot=robot, controller=config.controller, policy=config.policy)
    else:
        config = load_config(args.scenario or "climb", overrides=args.overrides)
    files = [load_policy(RunFolder(run).policy) for run in args.runs]
    controller_config = files[0].controller if files else config.controller
    ranges = PerturbationRanges(
        args.jitter, args.friction_spread, args.mass_spread, args.armature_max
    )
    worlds = perturbed_worlds(config.robot, ranges, args.episodes, np.random.default_rng(args.seed))
    v0 = nominal_flat_speed(config, controller_config)
    weights = np.stack([f.weights for f in files]) if files else None

    def policies(lane: EpisodeRunner, members: slice) -> Controller:
        assert weights is not None
        policy = GaussianPolicy(weights[members], files[0].policy, deterministic=True)
        return lane.controller(NeuralFeedback(policy), controller_config)

    def references(lane: EpisodeRunner, members: slice) -> Controller:
        feedback = make_feedback(REFERENCES[members.start], config.robot.n_joints, 1)[0]
        return lane.controller(feedback, controller_config)

    groups = []
    if files:  # the policies in lanes, one per core (EpisodeRunner.run_lanes)
        groups.append(Entrants(tuple(str(run) for run in args.runs), policies))
    if args.references:  # one lane each: member b runs REFERENCES[b]
        groups.append(Entrants(REFERENCES, references, nthread=len(REFERENCES)))
    names = [name for group in groups for name in group.names]

    def done(index: int, world: PerturbedWorld, results: list) -> None:
        print(f"world {index + 1}/{len(worlds)} done", file=sys.stderr)

    table = evaluate_in_worlds(config, worlds, groups, v0, on_world=done)
    rows: list[dict] = []
    for index, (world, results) in enumerate(zip(worlds, table, strict=True)):
        for name, result in zip(names, results, strict=True):
            rows.append(
                {
                    "controller": name,
                    "world": index,
                    **world.as_dict(),
                    "diverged": result is None,
                    "crossed": bool(result and result.crossed),
                    "steps_to_cross": (result.steps_to_cross if result else None) or "",
                    "distance_m": f"{result.distance_m:.4f}" if result else "",
                    "reward": f"{result.reward:.4f}" if result else "",
                }
            )
    if args.csv:
        with atomic_output(args.csv) as temporary, open(temporary, "w", newline="") as handle:
            writer = csv.DictWriter(handle, list(rows[0]), lineterminator="\n")
            writer.writeheader()
            writer.writerows(rows)
    for name in dict.fromkeys(row["controller"] for row in rows):
        mine = [row for row in rows if row["controller"] == name]
        steps = [int(row["steps_to_cross"]) for row in mine if row["crossed"]]
        median = statistics.median(steps) if steps else "-"
        print(
            f"{name}: crosses {len(steps)}/{len(mine)}, median steps to cross {median}, "
            f"diverged {sum(row['diverged'] for row in mine)}",
            file=sys.stderr,
        )


if __name__ == "__main__":
    run_script(main)
