"""PPO (stable-baselines3) on the Gymnasium env: the standard deep-RL answer, for comparison.

Run:  pip install "proleg[sb3]"      (stable-baselines3 and torch: not in the test extra)
      python scripts/train_ppo.py --scenario climb --episodes 200 --seed 0 --out runs/ppo0

The agent replaces the paper's high level (``proleg/CaterpillarClimb-v0``: it sets λ of
every joint each control step; the generators, the adapter of eq. 4 and the sensor filter
stay). The budget is counted as the learners' is, in episodes of the scenario's length
(4000 control steps: one rollout of PPO is one episode), so ``--episodes 200`` is 800 000
environment steps. Every episode's eq. 10 reward (the sum of the env's per-step rewards),
crossing and distance go to ``OUT/metrics.csv`` as a proleg run writes them (``proleg
plot`` can read it beside a ``config.toml`` of the scenario), the model to
``OUT/ppo.zip``; at the end one deterministic episode is run and reported.

PPO's settings are stable-baselines3's defaults except ``n_steps`` (one episode per
rollout) and ``batch_size`` (400: ten minibatches per rollout); the policy network is SB3's
``MlpPolicy`` (two layers of 64). Seeds: ``--seed`` seeds PPO (torch, its sampling) and
the env.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

from proleg.config import dumps, load_config
from proleg.envs.caterpillar_climb import make_env
from proleg.learning.run_folder import RunFolder


def _require_sb3():
    try:
        import stable_baselines3
        from stable_baselines3.common.callbacks import BaseCallback
    except ImportError:
        sys.exit('train_ppo.py needs stable-baselines3: pip install "proleg[sb3]"')
    return stable_baselines3, BaseCallback


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="climb")
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--steps", type=int, help="control steps per episode (scenario's)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    sb3, base_callback = _require_sb3()
    config = load_config(
        args.scenario, overrides=[f"episode.steps={args.steps}"] * bool(args.steps)
    )
    steps = config.episode.steps
    args.out.mkdir(parents=True, exist_ok=True)
    RunFolder(args.out).write_config(dumps(config))
    env = make_env(scenario=args.scenario, episode_steps=steps)
    metrics = open(RunFolder(args.out).metrics, "w", newline="")
    writer = csv.DictWriter(
        metrics,
        ["episode", "reward", "distance_m", "crossed", "steps_to_cross", "wall_s"],
        lineterminator="\n",
    )
    writer.writeheader()

    class EpisodeLog(base_callback):
        """One metrics row per finished episode (the env's per-step rewards summed)."""

        def __init__(self) -> None:
            super().__init__()
            self.episode, self.reward, self.tick = 0, 0.0, time.perf_counter()

        def _on_step(self) -> bool:
            self.reward += float(self.locals["rewards"][0])
            if self.locals["dones"][0]:
                info = self.locals["infos"][0]
                self.episode += 1
                now = time.perf_counter()
                writer.writerow(
                    {
                        "episode": self.episode,
                        "reward": self.reward,
                        "distance_m": info.get("distance_m"),
                        "crossed": bool(info.get("crossed")),
                        "steps_to_cross": info.get("steps_to_cross", -1)
                        if info.get("crossed")
                        else "",
                        "wall_s": f"{now - self.tick:.3f}",
                    }
                )
                metrics.flush()
                print(
                    f"episode {self.episode}/{args.episodes}  reward {self.reward:.3f}  "
                    f"crossed {bool(info.get('crossed'))}",
                    file=sys.stderr,
                )
                self.reward, self.tick = 0.0, now
            return True

    model = sb3.PPO("MlpPolicy", env, n_steps=steps, batch_size=min(400, steps), seed=args.seed)
    model.learn(total_timesteps=args.episodes * steps, callback=EpisodeLog())
    metrics.close()
    model.save(args.out / "ppo.zip")
    observation, _ = env.reset(seed=args.seed)
    total, info = 0.0, {}
    for _ in range(steps):
        action, _ = model.predict(observation, deterministic=True)
        observation, reward, terminated, truncated, info = env.step(action)
        total += float(reward)
        if terminated or truncated:
            break
    print(
        f"deterministic episode: reward {total:.3f}, distance {info.get('distance_m', 0):.3f} m, "
        f"crossed {bool(info.get('crossed'))} at step {info.get('steps_to_cross')}",
        file=sys.stderr,
    )


if __name__ == "__main__":
    main()
