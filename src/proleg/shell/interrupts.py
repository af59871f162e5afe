"""SIGTERM and SIGHUP handled like Ctrl-C.

SIGTERM is what ``timeout``, systemd and batch schedulers send; SIGHUP what a closed
terminal or a dropped ssh connection sends. Python turns SIGINT into ``KeyboardInterrupt``;
the other two would end the process at once, leaving run.json "running" and every episode
since the last checkpoint lost. While ``terminate_as_interrupt`` is active they raise
``Terminated`` (a ``KeyboardInterrupt``) instead, so the trainer and the sweep save their
state and mark the run interrupted, and the command exits with 128 + the signal's number
(143 for SIGTERM, 129 for SIGHUP) rather than 130.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from pathlib import Path


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP arrived; handled wherever a ``KeyboardInterrupt`` is.

    Args:
        signum: the signal's number.
    """

    def __init__(self, signum: int = signal.SIGTERM) -> None:
        super().__init__(f"signal {signal.Signals(signum).name}")
        self.signum = int(signum)

    @property
    def signal_name(self) -> str:
        """``SIGTERM`` or ``SIGHUP``."""
        return signal.Signals(self.signum).name

    @property
    def exit_status(self) -> int:
        """128 + the signal's number, as a shell reports a process the signal killed."""
        return 128 + self.signum


EXIT_INTERRUPTED = 128 + signal.SIGINT
EXIT_TERMINATED = 128 + signal.SIGTERM
#: The signals turned into ``Terminated`` (SIGHUP only where the platform has it).
SIGNALS = tuple(s for s in (signal.SIGTERM, getattr(signal, "SIGHUP", None)) if s is not None)


def _raise_terminated(signum: int, frame: object) -> None:
    raise Terminated(signum)


@contextlib.contextmanager
def _handled(signals: tuple[int, ...], handler: Callable[[int, object], None]) -> Iterator[None]:
    """``handler`` for ``signals`` in the block (main thread only; else no change).

    A signal whose disposition is "ignore" when the block starts (``nohup`` ignores SIGHUP)
    stays ignored; the previous handlers come back at the end.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {}
    for sig in signals:
        if signal.getsignal(sig) is not signal.SIG_IGN:
            previous[sig] = signal.signal(sig, handler)
    try:
        yield
    finally:
        for sig, handler_before in previous.items():
            signal.signal(sig, handler_before)


def terminate_as_interrupt() -> contextlib.AbstractContextManager[None]:
    """SIGTERM and SIGHUP raise ``Terminated`` in the block (main thread only; else no change).

    A signal whose disposition is "ignore" when the block starts (``nohup`` ignores SIGHUP)
    stays ignored.
    """
    return _handled(SIGNALS, _raise_terminated)


def how_stopped(interrupt: KeyboardInterrupt) -> tuple[str, int]:
    """("interrupted", 130) for Ctrl-C, ("terminated (SIGTERM)", 143) and so on for signals."""
    if isinstance(interrupt, Terminated):
        return f"terminated ({interrupt.signal_name})", interrupt.exit_status
    return "interrupted", EXIT_INTERRUPTED


def run_script(main: Callable[[], object]) -> None:
    """Run a study script's ``main``; Ctrl-C, SIGTERM or SIGHUP end it in one line.

    The scripts under ``scripts/`` write their CSV or figure when their work is done, so a
    stopped script leaves what was there before untouched. Instead of Python's traceback
    the user reads ``NAME: interrupted (no file written)`` on stderr, and the exit status is
    130 (Ctrl-C), 143 (SIGTERM) or 129 (SIGHUP), as for ``proleg`` itself. A signal that
    arrives while a C extension converts a call's arguments can surface as another error
    (pybind11, under MuJoCo's ``MjSpec``, turns the raised interrupt into a ``TypeError``),
    so any error after a signal counts as that signal. Signals ignored at the start (as
    under ``nohup``) stay ignored.

    Args:
        main: the script's entry point, called with no arguments.
    """
    received: list[int] = []

    def on_signal(signum: int, frame: object) -> None:
        received.append(signum)
        raise KeyboardInterrupt if signum == signal.SIGINT else Terminated(signum)

    try:
        with _handled((signal.SIGINT, *SIGNALS), on_signal):
            main()
    except (KeyboardInterrupt, Exception) as error:
        if not received and not isinstance(error, KeyboardInterrupt):
            raise
        first = received[0] if received else signal.SIGINT
        stop = KeyboardInterrupt() if first == signal.SIGINT else Terminated(first)
        how, status = how_stopped(stop)
        print(f"{Path(sys.argv[0]).name}: {how} (no file written)", file=sys.stderr)
        raise SystemExit(status) from None
