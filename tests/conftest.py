"""Shared test set-up: no test writes to the user's own cache folder; Ctrl-C is Ctrl-C."""

import signal

import pytest


@pytest.fixture(autouse=True, scope="session")
def _private_cache(tmp_path_factory):
    patch = pytest.MonkeyPatch()
    patch.setenv("PROLEG_CACHE_DIR", str(tmp_path_factory.mktemp("proleg-cache")))
    yield
    patch.undo()


@pytest.fixture(autouse=True, scope="session")
def _ctrl_c_raises():
    """SIGINT raises KeyboardInterrupt here and in the subprocesses, as in a terminal.

    A shell starts a background job (``cmd &``, ``nohup``) with SIGINT ignored, and Python
    then leaves it ignored: the Ctrl-C tests would wait forever for an interrupt that never
    comes. A handler (unlike "ignore") is reset to the default in a child at exec.
    """
    previous = signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


#: Every skip of a golden run for versions says this (tests/test_golden.py and
#: tests/test_old_run_folders.py), so the summary can count them.
VERSION_SKIP = "results may differ in the last bits"


def pytest_terminal_summary(terminalreporter):
    """One line for the golden runs skipped under other numpy/MuJoCo versions, if any."""
    skipped = terminalreporter.stats.get("skipped", [])
    count = sum(VERSION_SKIP in str(report.longrepr) for report in skipped)
    if count:
        import mujoco
        import numpy

        terminalreporter.write_line(
            f"{count} golden run(s) skipped: recorded under other versions than numpy "
            f"{numpy.__version__}, MuJoCo {mujoco.__version__} (the lock, "
            "requirements/lock.txt, runs them)"
        )
