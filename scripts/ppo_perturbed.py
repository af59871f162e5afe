"""A PPO model (``scripts/train_ppo.py``) over the standard perturbed worlds.

Run:  pip install "proleg[sb3]"
      python scripts/ppo_perturbed.py runs/ppo0 [runs/ppo1 ...] --episodes 20 --csv OUT.csv

The worlds are ``scripts/perturbed_study.py``'s and ``proleg evaluate --perturbed``'s
(``proleg.world.perturbation.perturbed_worlds`` of the run's scenario with the standard
ranges, ``--seed`` 0): the nominal world first, then N - 1 with the start shifted by up to
±0.1 m, friction and masses scaled by 1 ± 0.1 and the servo armature raised by up to
0.003 kg·m². Each model acts deterministically on ``proleg/CaterpillarClimb-v0`` built for
each world (its robot, its start through ``reset(options={"start_shift_m": ...})``), the
rewards on the nominal world's v0, so that the rows compare with the study's. One CSV row
per (model, world) with ``perturbed_study.py``'s columns; a summary per model on standard
error. An episode ends where the env's does: at ``episode.steps``, or where the robot
leaves the track.
"""

from __future__ import annotations

import argparse
import csv
import statistics
import sys
from pathlib import Path

import numpy as np

from proleg.envs.caterpillar_climb import CaterpillarClimbEnv
from proleg.formats.atomic_write import atomic_output
from proleg.learning.run_folder import RunFolder
from proleg.learning.studies import nominal_flat_speed
from proleg.shell.interrupts import run_script
from proleg.world.perturbation import STANDARD_EPISODES, STANDARD_PERTURBATION, perturbed_worlds


def _require_sb3():
    try:
        import stable_baselines3
    except ImportError:
        sys.exit('ppo_perturbed.py needs stable-baselines3: pip install "proleg[sb3]"')
    return stable_baselines3


def episode(model, env: CaterpillarClimbEnv, start_shift_m: float) -> dict:
    """One deterministic episode of ``model`` from the shifted start: the row's results."""
    observation, info = env.reset(options={"start_shift_m": start_shift_m})
    total = 0.0
    for _ in range(env.episode_steps):
        action, _ = model.predict(observation, deterministic=True)
        observation, reward, terminated, truncated, info = env.step(action)
        total += float(reward)
        if terminated or truncated:
            break
    crossed = bool(info["crossed"])
    return {
        "diverged": False,
        "crossed": crossed,
        "steps_to_cross": info["steps_to_cross"] if crossed else "",
        "distance_m": f"{info['distance_m']:.4f}",
        "reward": f"{total:.4f}",
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="train_ppo.py output folders")
    parser.add_argument("--episodes", type=int, default=STANDARD_EPISODES)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--csv", type=Path)
    args = parser.parse_args()
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")
    for run in args.runs:
        for needed in (run / "ppo.zip", RunFolder(run).config):
            if not needed.is_file():
                parser.error(f"{run}: no {needed.name} (is it a train_ppo.py output folder?)")
    sb3 = _require_sb3()
    config = RunFolder(args.runs[0]).read_config()
    v0 = nominal_flat_speed(config, config.controller)
    worlds = perturbed_worlds(
        config.robot, STANDARD_PERTURBATION, args.episodes, np.random.default_rng(args.seed)
    )
    models = [(str(run), sb3.PPO.load(run / "ppo.zip", device="cpu")) for run in args.runs]
    rows: list[dict] = []
    for index, world in enumerate(worlds):
        env = CaterpillarClimbEnv(config=config.replace(robot=world.robot), flat_speed_m_per_s=v0)
        for name, model in models:
            results = episode(model, env, world.start_shift_m)
            rows.append({"controller": name, "world": index, **world.as_dict(), **results})
        env.close()
        print(f"world {index + 1}/{len(worlds)} done", file=sys.stderr)
    if args.csv:
        with atomic_output(args.csv) as temporary, open(temporary, "w", newline="") as handle:
            writer = csv.DictWriter(handle, list(rows[0]), lineterminator="\n")
            writer.writeheader()
            writer.writerows(rows)
    for name, _ in models:
        mine = [row for row in rows if row["controller"] == name]
        steps = [int(row["steps_to_cross"]) for row in mine if row["crossed"]]
        median = statistics.median(steps) if steps else "-"
        print(f"{name}: crosses {len(steps)}/{len(mine)}, median steps to cross {median}",
              file=sys.stderr)  # fmt: skip


if __name__ == "__main__":
    run_script(main)
