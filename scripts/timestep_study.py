"""Convergence of the world in the physics timestep, against a fine reference (issue 11).

Run:  python scripts/timestep_study.py [--timesteps 0.00025,0.0005,0.001,0.002,0.0025]
          [--csv docs/data/timestep_study/timestep_study.csv] [--set KEY=VALUE ...]

For each timestep (the control step stays 0.05 s, so the substeps change; the contact time
constant stays at climb's 5 ms, which the code requires to be >= 2 timesteps, so the
contact stiffness is the same at every timestep of the study):
- v0: the open-loop gait's speed on flat ground (``flat_speed``, 800 control steps);
- the open loop's distance on ``climb`` after 4000 control steps, and the reflex's after
  2000 and 4000, with its crossing step;
- the mean pad force of the open loop on flat ground and the fraction of pad-steps in
  contact (R > Θ);
- a fixed policy's body path on ``climb`` (``tests/data/run_before_task_refactor``'s
  policy.json): the largest distance, over the episode, between its centre of mass (x, z)
  and the reference's at the same control step.
Differences are against the first (finest) timestep.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

import numpy as np

from proleg.config import load_config
from proleg.formats.atomic_write import atomic_output
from proleg.learning.run_folder import RunFolder
from proleg.shell.interrupts import run_script
from proleg.world.episode import EpisodeRunner, flat_speed, make_feedback

POLICY = RunFolder(Path(__file__).parents[1] / "tests" / "data" / "run_before_task_refactor").policy


def measure(timestep_s: float, extra_sets: list[str]) -> dict[str, float]:
    """The study's quantities at one timestep, with ``extra_sets`` overrides on both worlds."""
    sets = [f"physics.timestep_s={timestep_s}", *extra_sets]
    climb = load_config("climb", overrides=sets)
    flat = load_config("flat", overrides=sets)
    out: dict[str, float] = {"timestep_s": timestep_s}
    tick = time.perf_counter()
    out["v0_m_per_s"] = flat_speed(flat.robot, flat.physics, flat.controller, 800)
    runner = EpisodeRunner(flat, 1)
    control = runner.controller(make_feedback("open-loop", flat.robot.n_joints, 1)[0])
    recording = runner.run(control, steps=800, record=True, flat_speed_m_per_s=1.0)[1]
    out["flat_mean_pad_force_n"] = float(recording.force_n.mean())
    out["flat_contact_fraction"] = float(recording.contact.mean())
    runner = EpisodeRunner(climb, 1)
    control = runner.controller(make_feedback("open-loop", climb.robot.n_joints, 1)[0])
    out["open_loop_distance_m"] = runner.run(control, flat_speed_m_per_s=1.0)[0][0].distance_m
    for steps in (2000, 4000):
        reflex = runner.controller(make_feedback("reflex", climb.robot.n_joints, 1)[0])
        result = runner.run(reflex, steps=steps, flat_speed_m_per_s=1.0)[0][0]
        out[f"reflex_distance_{steps}_m"] = result.distance_m
    out["reflex_steps_to_cross"] = float(result.steps_to_cross or -1)
    feedback, trained_with = make_feedback(str(POLICY), climb.robot.n_joints, 1)
    recording = runner.run(
        runner.controller(feedback, trained_with), record=True, flat_speed_m_per_s=1.0
    )[1]
    out["_path"] = recording.com_m[0][:, [0, 2]]
    out["wall_s"] = time.perf_counter() - tick
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", default="0.00025,0.0005,0.001,0.002,0.0025")
    parser.add_argument("--csv", help="also write the table here")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="an override for every world of the study (e.g. robot.joint_armature_kgm2=0.003)",
    )
    args = parser.parse_args()
    rows = []
    for text in args.timesteps.split(","):
        rows.append(measure(float(text), args.set))
        print(f"timestep {text} s done in {rows[-1]['wall_s']:.1f} s", file=sys.stderr)
    reference_path = rows[0]["_path"]
    for row in rows:
        path = row.pop("_path")
        row["policy_path_max_dev_m"] = float(np.max(np.linalg.norm(path - reference_path, axis=1)))
    keys = [k for k in rows[0] if k != "wall_s"] + ["wall_s"]
    print(" | ".join(keys))
    for row in rows:
        print(" | ".join(f"{row[k]:.6g}" for k in keys))
    if args.csv:
        with atomic_output(args.csv) as temporary, open(temporary, "w", newline="") as handle:
            writer = csv.DictWriter(handle, keys, lineterminator="\n")
            writer.writeheader()
            writer.writerows({k: f"{row[k]:.6g}" for k in keys} for row in rows)
        print(f"wrote {args.csv}", file=sys.stderr)


if __name__ == "__main__":
    run_script(main)
