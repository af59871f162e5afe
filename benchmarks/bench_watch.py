"""What watching costs: ``proleg train`` against ``proleg train --watch``, interleaved.

Run:  python benchmarks/bench_watch.py [--steps 1000] [--episodes 32] [--repeats 5] [--browser]
      python benchmarks/bench_watch.py --idle-s 30

The same short training (default learner, ``--episodes`` episodes of ``--steps`` control
steps on ``climb``, one seed) as a subprocess, with and without ``--watch`` (MuJoCo Studio's
web viewer, the update's candidates copied 10 times a second), the two interleaved. Timed:
the training itself (the sum of metrics.csv's ``wall_s``, the trainer's own clock from its
first episode to its last), the whole process (start, v0, Studio's start, training), and
the process's CPU time (user + system over all its threads: the work watching adds, which
a busy machine's scheduling noise does not blur as it blurs wall time).
With ``--browser`` a headless Chromium (``tests/browser.py``) is connected to the watched
runs, on this machine's cores too: then the figure includes the browser's own drawing,
which a user's browser does on their own machine. Medians of ``--repeats``, and the load.
"""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import harness

ROOT = Path(__file__).resolve().parents[1]


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@contextlib.contextmanager
def _browser(port: int, when: bool) -> Iterator[None]:
    """A headless Chromium on the watch's page while the block runs (if ``when``)."""
    if not when:
        yield
        return
    sys.path.insert(0, str(ROOT / "tests"))
    from browser import Browser, chromium_path

    executable = chromium_path()
    if executable is None:
        raise SystemExit("bench_watch.py: --browser needs chromium")
    with Browser(executable) as browser:
        browser.open(f"http://localhost:{port}/")
        yield


def train(args, watch: bool, process_s: list[float], cpu_s: list[float]) -> float:
    """One training; its training time (s).

    The process's wall time goes to ``process_s``, its CPU time (user + system, all its
    threads) to ``cpu_s``.
    """
    with tempfile.TemporaryDirectory() as folder:
        run = Path(folder) / "run"
        command = [
            sys.executable, "-m", "proleg", "train", "--quiet", "--out", str(run),
            "--episodes", str(args.episodes), "--set", f"episode.steps={args.steps}",
            *[item for value in args.set for item in ("--set", value)],
        ]  # fmt: skip
        if args.scenario != harness.SCENARIO:
            command += ["--scenario", args.scenario]
        port = _free_port()
        if watch:
            command += ["--watch", "--port", str(port)]
        start = time.perf_counter()
        process = subprocess.Popen(
            command,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )
        assert process.stdout is not None
        if watch:
            process.stdout.readline()  # the URL: Studio listens
        with _browser(port, watch and args.browser):
            _, status, usage = os.wait4(process.pid, 0)
        process.returncode = os.waitstatus_to_exitcode(status)
        process_s.append(time.perf_counter() - start)
        cpu_s.append(usage.ru_utime + usage.ru_stime)
        if process.returncode != 0:
            raise SystemExit(f"bench_watch.py: {' '.join(command)} failed")
        rows = (run / "metrics.csv").read_text().splitlines()
        header = rows[0].split(",")
        column = header.index("wall_s")
        return sum(float(row.split(",")[column]) for row in rows[1:])


def idle_share(args, seconds: float) -> float:
    """The CPU share (of one core) of a watch that serves and syncs with no training beside.

    A watch's cost is per second of wall-clock time (``SYNC_HZ`` copies and syncs, Studio's
    own threads), whatever the training's pace: its share of a training is this share over
    the cores the training gets.
    """
    import resource

    from proleg.shell.train_watch import TrainingWatch

    watch = TrainingWatch(harness.world(args), 8, None, _free_port(), "bench_watch.py idle")
    watch.start()
    before, start = resource.getrusage(resource.RUSAGE_SELF), time.perf_counter()
    time.sleep(seconds)
    after, end = resource.getrusage(resource.RUSAGE_SELF), time.perf_counter()
    watch.close()
    used = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
    return used / (end - start)


def main() -> None:
    parser = harness.parser(__doc__, 1000, 5, "control steps per episode")
    parser.add_argument("--episodes", type=int, default=32)
    parser.add_argument("--browser", action="store_true", help="connect a headless Chromium")
    parser.add_argument(
        "--idle-s",
        type=float,
        metavar="S",
        help="instead: the CPU share of an idle watch (no training) over S seconds",
    )
    args = parser.parse_args()
    if args.idle_s is not None:
        share = idle_share(args, args.idle_s)
        print(harness.machine())
        print(f"command: python benchmarks/bench_watch.py --idle-s {args.idle_s:g}")
        print(f"an idle watch ({args.idle_s:g} s): {100 * share:.2f} % of one core")
        return
    process_s: dict[str, list[float]] = {"train": [], "train --watch": []}
    cpu_s: dict[str, list[float]] = {"train": [], "train --watch": []}
    print(harness.machine(), flush=True)
    cases = {
        name: (lambda name=name: train(args, name != "train", process_s[name], cpu_s[name]))
        for name in process_s
    }
    trained = harness.interleaved(cases, args.repeats)
    print(harness.machine())
    print(harness.command(args, "steps", "episodes", "repeats") + (" --browser" * args.browser))
    for name in trained:
        shown = ", ".join(f"{t:.2f}" for t in trained[name])
        whole = ", ".join(f"{t:.2f}" for t in process_s[name])
        cpu = ", ".join(f"{t:.2f}" for t in cpu_s[name])
        print(f"{name}: training {shown} s; process {whole} s; CPU {cpu} s")
    train_s, watch_s = (harness.medians(trained)[name] for name in trained)
    whole, watched = (harness.medians(process_s)[name] for name in process_s)
    print(
        f"medians: training {train_s:.2f} s, with --watch {watch_s:.2f} s "
        f"({100 * (watch_s / train_s - 1):+.1f} %); process {whole:.2f} s, with --watch "
        f"{watched:.2f} s ({100 * (watched / whole - 1):+.1f} %)"
    )
    plain_cpu, watched_cpu = (harness.medians(cpu_s)[name] for name in cpu_s)
    print(
        f"CPU time (all threads): {plain_cpu:.2f} s, with --watch {watched_cpu:.2f} s "
        f"({100 * (watched_cpu / plain_cpu - 1):+.1f} %)"
    )


if __name__ == "__main__":
    main()
