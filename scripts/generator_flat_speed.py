"""Each rhythm generator walking open loop on flat ground, at matched amplitude and period.

Run:  python scripts/generator_flat_speed.py
          [--csv docs/data/generator_flat_speed/generator_flat_speed.csv]

For each ``controller.generator`` (sine, phase_oscillator, hopf, matsuoka) at Table II's
A = 20°, T = 20 steps, θ = 120°, with the open-loop high level (Ω = 0):

- v0: ``proleg.world.episode.flat_speed``, the speed eq. 10 divides by (``reward.flat_steps``
  control steps on flat ground from head x = 0.75 m), m/s; > 0 is head first;
- one recorded episode of the ``flat`` scenario (``proleg run --scenario flat --set
  controller.generator=NAME``): the distance, the targets' peak amplitude, the amplitude
  of their first harmonic and their period, and the joints' measured amplitude (half
  their peak to peak: the servos' response), after the first 5 periods.

Prints one row per generator and writes them to the CSV, with the commit they ran on.
"""

from __future__ import annotations

import argparse
import subprocess
from pathlib import Path

import numpy as np

from _csv_rows import write_rows
from proleg.config import load_config
from proleg.control import GENERATOR_NAMES
from proleg.shell.interrupts import run_script
from proleg.world.episode import EpisodeRunner, flat_speed, make_feedback

ROOT = Path(__file__).resolve().parents[1]


def commit() -> str:
    """The repository's HEAD, with "+changes" when the working tree differs from it."""
    try:
        head = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no", "src"],
            cwd=ROOT,
            capture_output=True,
            text=True,
        ).stdout.strip()
    except OSError:
        return "unknown"
    return f"{head}+changes" if dirty else head


def period_steps(signal: np.ndarray) -> float:
    """Mean period of ``signal`` between its first and last upward zero crossings."""
    k = np.nonzero((signal[:-1] < 0) & (signal[1:] >= 0))[0]
    crossings = k + signal[k] / (signal[k] - signal[k + 1])
    return float((crossings[-1] - crossings[0]) / (len(crossings) - 1))


def fundamental_deg(signal: np.ndarray, period: int) -> float:
    """Amplitude of the first harmonic of ``signal`` over its whole periods, degrees."""
    n = len(signal) // period * period
    spectrum = np.fft.rfft(signal[:n])
    return float(np.rad2deg(2 * np.abs(spectrum[n // period]) / n))


def measure(generator: str, label: str) -> dict[str, object]:
    """v0 and the flat episode's numbers for one generator."""
    config = load_config("flat", overrides=[f"controller.generator={generator}"])
    v0 = flat_speed(config.robot, config.physics, config.controller, config.reward.flat_steps)
    runner = EpisodeRunner(config)
    controller = runner.controller(make_feedback("open-loop", config.robot.n_joints, 1)[0])
    (result,), recording = runner.run(controller, flat_speed_m_per_s=v0, record=True)
    period = config.controller.period_steps
    skip = 5 * period
    target = recording.target_rad[0, skip:]
    joint = recording.joint_angle_rad[0, skip:]
    return {
        "generator": generator,
        "v0_m_per_s": f"{v0:.5f}",
        "flat_distance_m": f"{result.distance_m:.4f}",
        "flat_steps": len(recording.time_s),
        "target_amplitude_deg": f"{np.rad2deg(np.abs(target).max(axis=0).mean()):.2f}",
        "target_fundamental_deg": f"{np.mean([fundamental_deg(t, period) for t in target.T]):.2f}",
        "target_period_steps": f"{np.mean([period_steps(t) for t in target.T]):.3f}",
        "joint_amplitude_deg": f"{np.rad2deg(np.ptp(joint, axis=0).mean() / 2):.2f}",
        "commit": label,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    default_csv = ROOT / "docs" / "data" / "generator_flat_speed" / "generator_flat_speed.csv"
    parser.add_argument("--csv", default=str(default_csv))
    parser.add_argument(
        "--commit",
        help="the commit column (default: this repository's HEAD, +changes if src differs)",
    )
    args = parser.parse_args()
    label = args.commit or commit()
    rows = []
    for generator in GENERATOR_NAMES:
        rows.append(measure(generator, label))
        print(rows[-1], flush=True)
    sine = float(rows[0]["v0_m_per_s"])
    for row in rows:
        row["v0_vs_sine"] = f"{float(row['v0_m_per_s']) / sine:.3f}"
    write_rows(args.csv, rows)


if __name__ == "__main__":
    run_script(main)
