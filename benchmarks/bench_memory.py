"""Peak memory of a long training run must not grow with the episode count.

Run:  python benchmarks/bench_memory.py [--episodes 1000] [--steps 40]

Trains one seed for ``--episodes`` short episodes (the per-episode work of a real run, with
fewer physics steps) and prints the process's resident memory (VmRSS) every 10 % of the run
and the peak (VmHWM). A leak shows as RSS rising with the episode count.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import harness
from proleg.learning.trainer import Trainer


def memory_mib(field: str) -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1]) / 1024
    return float("nan")


def main() -> None:
    parser = harness.parser(__doc__)
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--steps", type=int, default=40)
    args = parser.parse_args()
    config = harness.world(
        args, f"training.episodes={args.episodes}", f"episode.steps={args.steps}"
    )
    samples = []

    def progress(report):
        if report.episode % max(1, args.episodes // 10) == 0:
            samples.append((report.episode, memory_mib("VmRSS")))

    with tempfile.TemporaryDirectory() as tmp:
        Trainer.create(config, [0], [Path(tmp) / "run"]).train(progress)
    print(harness.command(args, "episodes", "steps"))
    for episode, rss in samples:
        print(f"  after episode {episode:5d}: RSS {rss:7.1f} MiB")
    first, last = samples[0][1], samples[-1][1]
    print(
        f"RSS growth from 10 % to 100 % of the run: {last - first:+.1f} MiB; "
        f"peak (VmHWM) {memory_mib('VmHWM'):.1f} MiB"
    )


if __name__ == "__main__":
    main()
