"""A one-episode check that each feedback target acts (issue 13, item 2), measured.

Run:  python scripts/feedback_targets_check.py [--steps 400] [--terrains flat,climb]

Each row is one deterministic episode of a hand-set policy under ``controller.feedback =
["offset", TARGET]`` (2J outputs): its bias unit holds one target's block at λ = +1 or -1
(tanh(±20), ±1 to 1e-17) and the offset block at 0, so the row shows that target alone,
settled after its adapter (τ = 5 steps). The first rows are the open-loop gait (all λ = 0)
on eq. 1's sine and on the phase-oscillator chain. Columns: the speed of the centre of
mass (m/s), the measured joint amplitude (the half range of joint 3's angle over the last
2 periods, degrees), the neighbour lag of joints 3-4 (degrees, from the targets' phases),
the gait period (control steps, from the targets' upward zero crossings), eq. 10's reward
and whether the tail crossed the line.
"""

from __future__ import annotations

import argparse

import numpy as np

from proleg.config import load_config
from proleg.control import GaussianPolicy, NeuralFeedback, PolicyConfig
from proleg.shell.interrupts import run_script
from proleg.world.episode import EpisodeRunner

#: (label, generator, target, λ of the target's block)
ROWS = [
    ("open loop, sine", "sine", None, 0.0),
    ("amplitude +1", "sine", "amplitude", 1.0),
    ("amplitude -1", "sine", "amplitude", -1.0),
    ("phase_difference +1", "sine", "phase_difference", 1.0),
    ("phase_difference -1", "sine", "phase_difference", -1.0),
    ("open loop, phase_oscillator", "phase_oscillator", None, 0.0),
    ("phase +1 (phase_oscillator)", "phase_oscillator", "phase", 1.0),
    ("phase -1 (phase_oscillator)", "phase_oscillator", "phase", -1.0),
]


def measure(terrain: str, generator: str, target: str | None, value: float, steps: int):
    """One episode's (speed, amplitude°, lag°, period, reward, crossed)."""
    feedback = ["offset"] if target is None else ["offset", target]
    overrides = [
        f"controller.generator='{generator}'",
        f"controller.feedback={feedback!r}",
        "controller.amplitude_gain=0.5",
        "controller.phase_difference_gain_deg=30.0",
        "controller.phase_gain=0.25",
    ]
    config = load_config(terrain, overrides=overrides)
    n_joints, n_pads = config.robot.n_joints, config.robot.n_segments
    weights = np.zeros((1, n_pads + 1, n_joints * len(feedback)))
    if target is not None:
        weights[0, n_pads, n_joints:] = 20.0 * value  # the bias unit: λ = tanh(±20) = ±1
    policy = GaussianPolicy(weights, PolicyConfig(use_bias=True), deterministic=True)
    runner = EpisodeRunner(config)
    result, recording = runner.run(
        runner.controller(NeuralFeedback(policy)), steps=steps, record=True
    )
    assert recording is not None
    period = config.controller.period_steps
    angle = recording.joint_angle_rad[0, -2 * period :, 2]
    amplitude_deg = float(np.degrees(angle.max() - angle.min()) / 2)
    phi = recording.target_rad[0, steps // 2 :]  # settled targets, (t, J)
    crossings = []
    for j in (2, 3):
        s = phi[:, j]  # the offset block is 0: Ω = 0, the targets oscillate about 0
        up = np.flatnonzero((s[:-1] < 0) & (s[1:] >= 0))
        crossings.append(up + s[up] / (s[up] - s[up + 1]))
    gait = float(np.mean(np.diff(crossings[0])))
    # joint 4 leads joint 3 by the lag: its crossing comes lag / 2π of a period earlier
    lead = crossings[0][1:, None] - crossings[1][None, :]
    lead = np.where(lead > 0, lead, np.inf).min(axis=1)
    lag_deg = float(np.mean(lead) / gait * 360.0)
    r = result[0]
    return r.speed_m_per_s, amplitude_deg, lag_deg, gait, r.reward, r.crossed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--terrains", default="flat,climb")
    args = parser.parse_args()
    columns = "speed (m/s) | amplitude (°) | lag 3-4 (°) | period | reward | crossed"
    print(f"| terrain | row | {columns} |")
    print("|" + "---|" * 8)
    for terrain in args.terrains.split(","):
        for label, generator, target, value in ROWS:
            speed, amplitude, lag, period, reward, crossed = measure(
                terrain, generator, target, value, args.steps
            )
            print(
                f"| {terrain} | {label} | {speed:.4f} | {amplitude:.2f} | {lag:.1f} | "
                f"{period:.2f} | {reward:.3f} | {crossed} |"
            )


if __name__ == "__main__":
    run_script(main)
