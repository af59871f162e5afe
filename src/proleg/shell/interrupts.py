"""SIGTERM handled like Ctrl-C: what ``timeout``, systemd and batch schedulers send.

Python turns SIGINT into ``KeyboardInterrupt``; SIGTERM would end the process at once,
leaving run.json "running" and every episode since the last checkpoint lost. While
``terminate_as_interrupt`` is active, SIGTERM raises ``Terminated`` (a ``KeyboardInterrupt``)
instead, so the trainer and the sweep save their state and mark the run interrupted, and
the command exits with 143 (128 + SIGTERM) rather than 130.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator


class Terminated(KeyboardInterrupt):
    """SIGTERM arrived; handled wherever a ``KeyboardInterrupt`` is."""


EXIT_INTERRUPTED = 128 + signal.SIGINT
EXIT_TERMINATED = 128 + signal.SIGTERM


def _raise_terminated(signum: int, frame: object) -> None:
    raise Terminated(f"signal {signal.Signals(signum).name}")


@contextlib.contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """SIGTERM raises ``Terminated`` inside the block (main thread only; else no change)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
