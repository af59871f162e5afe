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

from proleg.config import load_config
from proleg.world.episode import EpisodeRunner, make_feedback
from proleg.world.terrain import height_m


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("target", help="a run folder or a policy file")
    parser.add_argument("--scenario", help="default: the run's own configuration")
    args = parser.parse_args()
    target = Path(args.target)
    policy = target / "policy.json" if target.is_dir() else target
    run_config = target / "config.toml" if target.is_dir() else None
    if args.scenario or run_config is None:
        config = load_config(args.scenario)
    else:
        config = load_config(None, run_config)
    runner = EpisodeRunner(config)
    feedback, trained_with = make_feedback(str(policy), config.robot.n_segments - 1, 1)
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


if __name__ == "__main__":
    main()
