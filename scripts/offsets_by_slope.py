"""Where does a policy bend? Mean offset Ω per joint on uphill, downhill and level ground.

Run:  python scripts/offsets_by_slope.py RUN|POLICY [--scenario climb]

One deterministic episode of the policy; each control step is classed by the terrain's slope
under the robot's centre of mass (up > +5°, down < -5°, else level), and the mean Ω of each
joint (degrees; positive = concave-up "upside" bending, Fig. 2) is printed per class. The
paper reports positive offsets on the inner modules uphill and on both ends downhill.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from proleg.config import load_config, read_config
from proleg.learning.run_folder import RunFolder
from proleg.shell.interrupts import run_script
from proleg.world.episode import EpisodeRunner, make_feedback
from proleg.world.terrain import height_m


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("target", help="a run folder or a policy file")
    parser.add_argument("--scenario", help="default: the run's own configuration")
    parser.add_argument("--module", type=int, default=4, help="joint whose λ spans to list")
    args = parser.parse_args()
    target = Path(args.target)
    policy = RunFolder(target).policy if target.is_dir() else target
    run_config = RunFolder(target).config if target.is_dir() else None
    if args.scenario or run_config is None:
        config = load_config(args.scenario)
    else:
        config = read_config(run_config)
    runner = EpisodeRunner(config)
    feedback, trained_with = make_feedback(str(policy), config.robot.n_joints, 1)
    (result,), rec = runner.run(runner.controller(feedback, trained_with), record=True)
    x = rec.com_m[0, :, 0]
    # the slope of the ground under the centre of mass, from the profile around it
    dx = 0.01
    slope_deg = np.rad2deg(
        np.arctan((height_m(config.terrain, x + dx) - height_m(config.terrain, x - dx)) / (2 * dx))
    )
    omega = np.rad2deg(rec.offset_rad[0])
    print(
        f"{policy}: crossed {result.crossed} in {result.steps_to_cross} steps, "
        f"reward {result.reward:.3f}"
    )
    print("mean offset per joint (deg), joint 1 = head ... joint 6 = tail")
    for name, mask in (
        ("uphill", slope_deg > 5),
        ("downhill", slope_deg < -5),
        ("level", np.abs(slope_deg) <= 5),
    ):
        if mask.any():
            values = " ".join(f"{v:+6.1f}" for v in omega[mask].mean(axis=0))
            print(f"  {name:8s} ({mask.sum():4d} steps): {values}")

    # Fig. 8's reading: where the module's λ rises above its usual level (100-step mean)
    lam = rec.sensory_input[0, :, args.module - 1]
    state = rec.module_state[0]
    smooth = np.convolve(lam, np.ones(100) / 100, mode="same")
    raised = smooth > np.median(lam) + 0.15
    raised[:50] = raised[-50:] = False  # the edges of the moving mean
    edges = np.flatnonzero(np.diff(np.r_[0, raised.astype(int), 0]))
    inner = slice(1, state.shape[1] - 2)
    print(
        f"spans where λ{args.module} rises (its median {np.median(lam):+.2f}; share of inner "
        f"pads in 'loss of touch' elsewhere {1 - state[~raised, inner].mean():.2f}):"
    )
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        print(
            f"  steps {a}-{b}: centre of mass x {x[a]:.2f}-{x[b - 1]:.2f} m, λ mean "
            f"{lam[a:b].mean():+.2f} max {lam[a:b].max():+.2f}, inner pads in loss of touch "
            f"{1 - state[a:b, inner].mean():.2f}"
        )


if __name__ == "__main__":
    run_script(main)
