"""Would a cheaper physics setting keep the measured behaviour? Speed against outcomes.

Run:  python benchmarks/bench_physics_settings.py

For each (timestep, contact time constant): the open-loop distance on flat ground (400
steps), the open-loop and reflex outcomes on ``climb`` (4000 steps), and the wall time of
the climb episodes. A setting is only usable where all three outcomes stay as with the
default (2 ms, 5 ms).
"""

from __future__ import annotations

import argparse
import time

from proleg.config import load_config
from proleg.world.episode import EpisodeRunner, make_feedback

SETTINGS = {
    "2 ms, 5 ms (default)": [],
    "2.5 ms, 5 ms": ["physics.timestep_s=0.0025"],
    "5 ms, 10 ms": ["physics.timestep_s=0.005", "physics.contact_timeconst_s=0.01"],
}


def main() -> None:
    argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0]).parse_args()
    print("command: python benchmarks/bench_physics_settings.py")
    for name, overrides in SETTINGS.items():
        cells = []
        for scenario, controller in (
            ("flat", "open-loop"),
            ("climb", "open-loop"),
            ("climb", "reflex"),
        ):
            steps = ["episode.steps=400"] if scenario == "flat" else []
            config = load_config(scenario, overrides=overrides + steps)
            runner = EpisodeRunner(config, 1, 1)
            feedback, _ = make_feedback(controller, config.robot.n_joints, 1)
            start = time.perf_counter()
            (result,), _ = runner.run(runner.controller(feedback))
            wall = time.perf_counter() - start
            outcome = f"crosses in {result.steps_to_cross}" if result.crossed else "stuck"
            cells.append(
                f"{scenario}/{controller}: {result.distance_m:.3f} m, {outcome}, {wall:.1f} s"
            )
        print(f"{name}: " + "; ".join(cells), flush=True)


if __name__ == "__main__":
    main()
