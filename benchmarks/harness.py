"""The benchmarks' one timing harness: options, the timed world, repeats, medians, the machine.

Every benchmark times its cases side by side in one process, the cases interleaved
(``interleaved``: case a, b, c, a, b, c, ...) so that a noisy shared machine slows them
alike, and reports medians of the repeats. The world timed is a scenario's (``--scenario``,
default ``climb``, with ``--set KEY=VALUE`` overrides), no longer hard-coded in each.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable, Mapping
from pathlib import Path

import mujoco
import numpy as np

from proleg.config import Config, load_config

#: The scenario a benchmark times unless ``--scenario`` says otherwise.
SCENARIO = "climb"


def parser(
    doc: str | None,
    steps: int | None = None,
    repeats: int | None = None,
    steps_help: str | None = None,
) -> argparse.ArgumentParser:
    """The options every benchmark shares, described by ``doc``'s first line.

    ``--steps`` (with the default ``steps``) and ``--repeats`` where given, and always
    ``--scenario`` and ``--set`` (the world timed).
    """
    parsed = argparse.ArgumentParser(description=(doc or "").splitlines()[0])
    if steps is not None:
        parsed.add_argument("--steps", type=int, default=steps, help=steps_help)
    if repeats is not None:
        parsed.add_argument("--repeats", type=int, default=repeats)
    parsed.add_argument(
        "--scenario", default=SCENARIO, help=f"the world timed (default {SCENARIO})"
    )
    parsed.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config value of the world timed (repeatable)",
    )
    return parsed


def world(args: argparse.Namespace, *overrides: str) -> Config:
    """The configuration timed: ``--scenario`` with ``--set``, then ``overrides``."""
    return load_config(args.scenario, None, [*args.set, *overrides])


def per_call(function: Callable[[int], object], calls: int) -> float:
    """Seconds per call of ``function(t)`` over ``calls`` calls (t = 0, 1, ...)."""
    start = time.perf_counter()
    for t in range(calls):
        function(t)
    return (time.perf_counter() - start) / calls


def seconds(function: Callable[[], object], clock: Callable[[], float] = time.perf_counter):
    """Seconds of one call of ``function()`` on ``clock`` (wall time by default)."""
    start = clock()
    function()
    return clock() - start


def interleaved(cases: Mapping[str, Callable[[], float]], repeats: int) -> dict[str, list[float]]:
    """Each case's timings: ``repeats`` rounds, each case once a round, in order."""
    times: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(repeats):
        for name, case in cases.items():
            times[name].append(case())
    return times


def medians(times: Mapping[object, list[float]]) -> dict:
    """The median of each case's timings."""
    return {name: statistics.median(values) for name, values in times.items()}


def machine(load: bool = True) -> str:
    """The machine line: processor, cores, (load,) MuJoCo's and numpy's versions."""
    parts = [f"machine: {platform.processor() or platform.machine()}", f"{os.cpu_count()} cores"]
    if load:
        parts.append(f"load {os.getloadavg()[0]:.2f}")
    return ", ".join([*parts, f"mujoco {mujoco.__version__}", f"numpy {np.__version__}"])


def command(args: argparse.Namespace, *options: str) -> str:
    """The command line that ran: the script and ``options`` (dest names) as given."""
    script = Path(sys.argv[0]).name
    shown = [f"--{name.replace('_', '-')} {getattr(args, name)}" for name in options]
    if args.scenario != SCENARIO:
        shown.append(f"--scenario {args.scenario}")
    shown += [f"--set {value}" for value in args.set]
    return " ".join([f"command: python benchmarks/{script}", *shown])
