"""Reference controllers (open loop, reflex, local rules) over perturbed starts, per setting.

Run:  python scripts/reference_controllers.py --scenario paper \
          --set robot.pad_adhesion_per_contact_n=0,0.5,1,2 --episodes 20 --csv OUT.csv

``--controllers`` picks the high levels (default: open-loop,reflex; also the local rules on
the generator, ``tegotae`` (with ``--set controller.generator=phase_oscillator``) and
``touch-amplitude``, see ``proleg.world.episode.make_feedback``). ``--set`` may be given
more than once (e.g. ``--set robot.pad_adhesion_per_contact_n=6 --set
controller.generator=phase_oscillator``): the settings are every combination of the values.

Each setting runs N episodes of each controller in one lockstep batch: the first from the
training start, the others shifted along x by up to ±0.1 m (seed 0), as ``proleg evaluate
--episodes N`` does. Prints and writes one row per (setting, controller): the crossing
rate, the median steps to cross of the episodes that crossed, the median distance, and the
falls.
"""

from __future__ import annotations

import argparse
import itertools
import statistics

import numpy as np

from _csv_rows import write_rows
from proleg.config import load_config
from proleg.shell.interrupts import run_script
from proleg.world.episode import EpisodeRunner, make_feedback


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper")
    parser.add_argument(
        "--set", dest="settings", action="append", required=True, metavar="KEY=V1,V2,..."
    )
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--jitter", type=float, default=0.1)
    parser.add_argument("--csv", help="also write the rows here")
    parser.add_argument("--controllers", default="open-loop,reflex", help="comma-separated")
    args = parser.parse_args()
    keys, value_lists = [], []
    for setting in args.settings:
        key, separator, values = setting.partition("=")
        if not separator or not key or not values:
            parser.error(f"--set {setting!r}: expected KEY=V1,V2,...")
        if key in keys:
            parser.error(f"--set {key}: given twice (list its values in one --set)")
        keys.append(key)
        value_lists.append(values.split(","))
    n = args.episodes
    shifts = np.zeros(n)
    shifts[1:] = np.random.default_rng(0).uniform(-args.jitter, args.jitter, n - 1)
    rows = []
    for combination in itertools.product(*value_lists):
        setting = dict(zip(keys, combination, strict=True))
        config = load_config(args.scenario, overrides=[f"{k}={v}" for k, v in setting.items()])
        runner = EpisodeRunner(config, batch_size=n)
        for name in args.controllers.split(","):
            feedback = make_feedback(
                name,
                config.robot.n_joints,
                n,
                robot=config.robot,
                gravity_m_per_s2=config.physics.gravity_m_per_s2,
            )[0]
            controller = runner.controller(feedback)
            results = runner.run(controller, start_shift_m=shifts)[0]
            crossed = [r.steps_to_cross for r in results if r.crossed]
            rows.append(
                {
                    "scenario": args.scenario,
                    **setting,
                    "controller": name,
                    "episodes": n,
                    "crossing_rate": f"{len(crossed) / n:.2f}",
                    "median_steps_to_cross": statistics.median(crossed) if crossed else "",
                    "median_distance_m": f"{statistics.median(r.distance_m for r in results):.3f}",
                    "falls": sum(r.fell for r in results),
                }
            )
            print(rows[-1], flush=True)
    if args.csv:
        write_rows(args.csv, rows)


if __name__ == "__main__":
    run_script(main)
