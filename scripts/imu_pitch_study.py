"""How well the IMU's filtered pitch follows each segment's true pitch over one episode.

Run:  python scripts/imu_pitch_study.py [--scenario climb] [--controller reflex]
      [--steps 4000] [--seed 0] [--csv docs/data/imu_pitch/imu_pitch_climb_reflex.csv]
      [--png FILE]
      [--set imu.filter_time_constant_s=2 ...]

One deterministic episode of the controller with ``robot.imu = true`` (the IMU only reads:
the trajectory is that of the robot without it). Per module: the RMS, 95th percentile and
largest |error| of the filtered pitch θ and of the noisy accelerometer's pitch θ_a alone
against the true pitch, in degrees; and over all modules. Writes the CSV and, with --png,
the Fig. 3-like figure (``proleg.shell.plots.plot_imu``).
"""

from __future__ import annotations

import argparse
import csv
import subprocess
from pathlib import Path

import numpy as np

from proleg.config import load_config
from proleg.formats.atomic_write import atomic_output
from proleg.shell.interrupts import run_script
from proleg.world.episode import EpisodeRunner, make_feedback


def errors_deg(estimate: np.ndarray, truth: np.ndarray) -> tuple[float, float, float]:
    """RMS, 95th percentile and maximum of |estimate - truth| (wrapped to ±180°), degrees."""
    error = np.abs(np.degrees(np.mod(estimate - truth + np.pi, 2 * np.pi) - np.pi))
    return float(np.sqrt(np.mean(error**2))), float(np.percentile(error, 95)), float(error.max())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="climb")
    parser.add_argument("--controller", default="reflex")
    parser.add_argument("--steps", type=int, default=4000)
    parser.add_argument("--seed", type=int, default=0, help="the world's IMU noise stream")
    parser.add_argument("--csv", default="docs/data/imu_pitch/imu_pitch_climb_reflex.csv")
    parser.add_argument("--png", default=None)
    parser.add_argument(
        "--window", default=None, help="START:STOP, the control steps the figure draws"
    )
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    args = parser.parse_args()
    config = load_config(args.scenario, None, ["robot.imu=true", *args.overrides])
    runner = EpisodeRunner(config, 1, seeds=[args.seed])
    feedback, trained_with = make_feedback(args.controller, config.robot.n_joints, 1)
    controller = runner.controller(feedback, trained_with)
    results, recording = runner.run(controller, steps=args.steps, record=True)
    assert recording is not None and recording.pitch_rad is not None
    truth = recording.segment_pitch_rad[0]
    filtered, accel = recording.pitch_rad[0], recording.accel_pitch_rad[0]
    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=False
    ).stdout.strip()
    rows = []
    for i in [*range(truth.shape[1]), None]:
        pick = slice(None) if i is None else i
        row = {"module": "all" if i is None else i + 1}
        for name, estimate in (("filtered", filtered), ("accelerometer", accel)):
            rms, p95, peak = errors_deg(estimate[:, pick], truth[:, pick])
            row.update({f"{name}_rms_deg": f"{rms:.3f}", f"{name}_p95_deg": f"{p95:.3f}",
                        f"{name}_max_deg": f"{peak:.3f}"})  # fmt: skip
        row["true_pitch_range_deg"] = f"{np.degrees(np.ptp(truth[:, pick])):.1f}"
        rows.append(row)
    path = Path(args.csv)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(path) as temporary, open(temporary, "w", newline="") as handle:
        handle.write(
            f"# {args.controller} on {args.scenario}, {args.steps} steps, IMU seed {args.seed}, "
            f"[imu] {config.imu}, set {args.overrides}, commit {commit}; crossed "
            f"{results[0].crossed} at {results[0].steps_to_cross}\n"
        )
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    for row in rows:
        print(", ".join(f"{k} {v}" for k, v in row.items()))
    print(f"crossed {results[0].crossed} at {results[0].steps_to_cross}; wrote {path}")
    if args.png:
        from proleg.shell.plots import plot_imu

        window = tuple(int(v) for v in args.window.split(":")) if args.window else None
        print(plot_imu(recording, args.png, window=window))


if __name__ == "__main__":
    run_script(main)
