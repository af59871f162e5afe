"""The study scripts stopped by Ctrl-C, SIGTERM or SIGHUP: one line, the signal's status.

``proleg.shell.interrupts.run_script`` runs each script's ``main``; here a real
``scripts/perturbed_study.py`` is signalled after its first world, as a user's Ctrl-C or a
batch scheduler's SIGTERM would stop it mid-study.
"""

import signal
import subprocess
import sys
from pathlib import Path

import pytest

from proleg.shell.interrupts import run_script

SCRIPTS = Path(__file__).resolve().parents[1] / "scripts"


def _default_signals() -> None:
    """The child's signals as in a terminal, even under ``nohup`` (which ignores SIGHUP)."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_DFL)


@pytest.mark.parametrize(
    ("sig", "status", "how"),
    [
        (signal.SIGINT, 130, "interrupted"),
        (signal.SIGTERM, 143, "terminated (SIGTERM)"),
    ],
)
def test_a_signalled_study_ends_in_one_line_and_writes_no_csv(tmp_path, sig, status, how):
    out = tmp_path / "worlds.csv"
    command = [sys.executable, str(SCRIPTS / "perturbed_study.py"), "--references"]
    command += ["--episodes", "30", "--csv", str(out)]
    child = subprocess.Popen(
        command, stderr=subprocess.PIPE, text=True, preexec_fn=_default_signals
    )
    assert child.stderr is not None
    first = child.stderr.readline()  # "world 1/30 done": the study is under way
    assert first.startswith("world 1/30"), first
    child.send_signal(sig)
    rest = child.stderr.read()
    assert child.wait(timeout=120) == status
    assert "Traceback" not in rest
    assert rest.splitlines()[-1] == f"perturbed_study.py: {how} (no file written)"
    assert not out.exists()


def test_run_script_passes_a_normal_exit_through(capsys):
    calls = []
    run_script(lambda: calls.append(1))
    assert calls == [1]
    with pytest.raises(SystemExit) as raised:
        run_script(lambda: sys.exit(2))  # a usage error keeps its status
    assert raised.value.code == 2
    assert capsys.readouterr().err == ""


def test_every_study_script_runs_its_main_through_run_script():
    # train_ppo.py writes its run folder as it learns (stable-baselines3's own loop)
    scripts = [p for p in SCRIPTS.glob("*.py") if not p.name.startswith("_")]
    missing = [
        p.name
        for p in scripts
        if p.name != "train_ppo.py" and "\n    run_script(main)\n" not in p.read_text()
    ]
    assert len(scripts) > 10 and missing == []


def test_an_error_that_a_signal_turned_into_counts_as_the_signal(capsys):
    def swallowed() -> None:  # what pybind11 does to an interrupt in argument conversion
        try:
            signal.raise_signal(signal.SIGTERM)
        except KeyboardInterrupt:
            raise TypeError("incompatible function arguments") from None

    with pytest.raises(SystemExit) as raised:
        run_script(swallowed)
    assert raised.value.code == 143
    assert capsys.readouterr().err.endswith(": terminated (SIGTERM) (no file written)\n")
    with pytest.raises(ZeroDivisionError):  # without a signal an error stays an error
        run_script(lambda: 1 / 0)
