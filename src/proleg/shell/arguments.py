"""What every sub-command shares: its exit statuses, its refusals and its common options.

Each sub-command module (``run_commands``, ``commands``, ``figure_commands``,
``sweep_command``) imports this module and nothing of ``cli``, which lists them all.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from collections.abc import Collection, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from proleg.control._checks import in_range
from proleg.learners.names import PRESETS

if TYPE_CHECKING:
    from proleg.config import Config

EXIT_USAGE = 2
EXIT_FAILURE = 1


class UsageError(ValueError):
    """Bad input from the user: printed as one line, exit status 2."""

    def __str__(self) -> str:
        from proleg.config import one_line

        return one_line(super().__str__())


#: The most simulation threads per core that ``--threads`` accepts.
THREADS_PER_CORE = 4
THREADS_HELP = (
    f"simulation threads, 1 to {THREADS_PER_CORE} per core of this machine (default: one per core)"
)


def check_range(option: str, value: int | None, low: int, high: int) -> None:
    """Refuse an integer option outside ``low..high`` (None: not given, accepted).

    The same rule and message as every configuration key's (``in_range``), naming the option.
    """
    if value is None:
        return
    try:
        in_range(option, value, low, high)
    except ValueError as error:
        raise UsageError(str(error)) from None


def max_threads() -> int:
    """The most ``--threads``: ``THREADS_PER_CORE`` per core of this machine."""
    return THREADS_PER_CORE * (os.cpu_count() or 1)


def check_threads(value: int | None) -> None:
    """Refuse a ``--threads`` outside 1..``max_threads()`` (None: the default, accepted)."""
    if value is not None and not 1 <= value <= max_threads():
        raise UsageError(
            f"--threads must be in 1..{max_threads()} ({THREADS_PER_CORE} per core of this "
            f"machine's {os.cpu_count() or 1}), got {value}"
        )


def refuse_empty_path(option: str, text: str | None) -> None:
    """Refuse an output path given as ``""`` (a shell variable that was empty, say).

    Left as it is, an empty path is falsy and would be taken for the option not given: the
    default (``./runs``, ``RUN/figures``, ``climb.mp4``) written instead, silently.
    """
    if text == "":
        raise UsageError(
            f"{option} '': an empty path (give a path, or omit {option} for the default)"
        )


def check_output_file(path: Path, option: str = "-o", make_folder: bool = False) -> None:
    """Refuse, before any work, an output file that cannot be written.

    Args:
        path: the file to write.
        option: how the user gave it (for the message).
        make_folder: create a missing folder (else a missing folder is refused).

    Raises:
        UsageError: naming the path and the reason.
    """
    folder = path.parent
    if path.is_dir():
        raise UsageError(f"{option} {path}: a folder; give a file name")
    if not make_folder and not folder.is_dir():
        what = "not a folder" if folder.exists() else "no such folder"
        raise UsageError(f"{option} {path}: no folder {folder} ({what}; create it first)")
    existed = path.exists()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with open(path, "ab"):
            pass
        if not existed:
            path.unlink()
    except OSError as error:
        raise UsageError(f"{option} {path}: cannot write it ({error.strerror or error})") from None
    except ValueError as error:  # a NUL in the name
        raise UsageError(f"{option} {path}: cannot write it ({error})") from None


def make_run_folders(run_dirs: Sequence[Path], what: str = "run folder") -> list[Path]:
    """Create the run folders before anything runs, or refuse with one line naming one.

    Args:
        run_dirs: the folders.
        what: what they are, for the message ("cannot create run folder X: ...").

    Returns:
        The folders it created (those that did not exist, parents included), parents first.

    Raises:
        UsageError: a folder cannot be created (a file in the way, no permission, a path
            through a file, ...); the folders made before it are removed again.
    """
    made: list[Path] = []
    for run_dir in run_dirs:
        missing = [p for p in (run_dir, *run_dir.parents) if not p.exists()]
        try:
            if run_dir.exists() and not run_dir.is_dir():
                raise FileExistsError(17, "a file is in the way")
            run_dir.mkdir(parents=True, exist_ok=True)
            probe = run_dir / ".proleg-write-test"
            probe.touch()
            probe.unlink()
        except (OSError, ValueError) as error:  # ValueError: a NUL in the name
            remove_folders(made)
            reason = getattr(error, "strerror", None) or str(error)
            raise UsageError(f"cannot create {what} {run_dir}: {reason}") from None
        made.extend(reversed(missing))
    return made


def remove_folders(made: Sequence[Path]) -> None:
    """Remove again the (empty) folders that ``make_run_folders`` made, children first."""
    for path in reversed(made):
        with contextlib.suppress(OSError):
            path.rmdir()


def refuse_other_files(root: Path, own: Collection[str], option: str = "--out") -> None:
    """Refuse an output folder that holds files other than ``own`` (names), naming a few.

    A missing or empty folder, or one of ``own`` only (a start that failed, a run to go
    on with), is accepted.

    Raises:
        UsageError: naming the folder and up to three of the other files.
    """
    others = sorted(p.name for p in root.iterdir() if p.name not in own) if root.is_dir() else []
    if others:
        raise UsageError(
            f"{option} {root}: a folder with other files in it ({', '.join(others[:3])}"
            f"{', ...' if len(others) > 3 else ''}); give a new or empty folder"
        )


def sweep_folder_message(folder: Path) -> str | None:
    """What to give instead of a sweep's folder, or one of its cells', where a run is asked.

    A sweep's folder (``proleg sweep --out``, with sweep.json or cells.json) holds a folder
    per cell, each holding run folders: a message naming one of these run folders (or how
    to make them), or None for any other folder.
    """

    def is_sweep(path: Path) -> bool:
        return (path / "sweep.json").is_file() or (path / "cells.json").is_file()

    if is_sweep(folder):
        sweep, runs = folder, sorted(folder.glob("*/*/config.toml"))
        what = "a sweep's folder"
    elif is_sweep(folder.parent):
        sweep, runs = folder.parent, sorted(folder.glob("*/config.toml"))
        what = f"a cell of the sweep {folder.parent}"
    else:
        return None
    if runs:
        where = f"give one of its run folders, e.g. {runs[0].parent}"
    else:
        where = f"it has none yet: proleg sweep {sweep / 'sweep.toml'} --out {sweep} trains them"
    summary = sweep / "summary.csv"
    also = f" (each cell's results: {summary})" if summary.is_file() else ""
    return f"{folder}: {what} (proleg sweep), not a run folder; {where}{also}"


def config_arguments(parser: argparse.ArgumentParser, scenario_help: str | None = None) -> None:
    """Add ``--scenario``, ``--config`` and ``--set`` to a sub-command."""
    parser.add_argument(
        "--scenario",
        metavar="NAME|FILE",
        help=scenario_help or config_arguments_help(),
    )
    parser.add_argument("--config", metavar="FILE", help="a TOML configuration file")
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="override one configuration value (repeatable), e.g. --set terrain.height_m=0.2",
    )


#: ``--learner``'s choices: the learner presets of the registry (``proleg.learners.names``).
LEARNERS = tuple(PRESETS)


def learner_argument(parser: argparse.ArgumentParser) -> None:
    """Add ``--learner NAME``: a learner preset, applied over ``--config`` and under ``--set``."""
    parser.add_argument(
        "--learner",
        choices=LEARNERS,
        help="a learner with its measured settings, applied over --config and under --set: "
        "ars (the default), adaptive (eq. 9, adapted exploration), reinforce (the paper's, "
        "exactly), pgpe, cmaes (docs/learners.md)",
    )


def config_arguments_help() -> str:
    """What ``--scenario`` takes, for help texts."""
    return "a shipped scenario (climb, paper, flat) or a scenario TOML file"


def load_config_from(args: argparse.Namespace, command: str | None = None) -> Config:
    """The configuration that ``--scenario``, ``--config`` and ``--set`` name.

    Args:
        args: the parsed options.
        command: given (``"train"``, ``"config"``), a ``training.episodes`` that is not
            whole updates of a population learner is rounded up and said in one line on
            standard error, ``proleg COMMAND: ...`` (``proleg.config.load_config``'s
            ``round_episodes``); None refuses it.
    """
    from proleg.config import load_config

    def note(message: str) -> None:
        print(f"proleg {command}: {message}", file=sys.stderr)

    return load_config(
        args.scenario,
        args.config,
        args.overrides,
        getattr(args, "learner", None),
        round_episodes=note if command else None,
    )


def note_policy_controller(command: str, overrides: list[str], is_policy: bool) -> None:
    """Say that ``--set controller.*`` does not reach a policy (one line, standard error).

    A policy file carries the controller settings (Table II) it was trained with, and runs
    with them; the ``controller`` section of the configuration applies to ``open-loop`` and
    ``reflex`` only.
    """
    keys = [o.split("=", 1)[0].strip() for o in overrides if o.strip().startswith("controller.")]
    if is_policy and keys:
        whom = (
            "the policy, open-loop or reflex: evaluate runs all three with the controller "
            "settings the policy was trained with"
            if command == "evaluate"
            else "the policy: it runs with the controller settings it was trained with"
        )
        print(
            f"proleg {command}: note: {', '.join(keys)} not applied to {whom} (in its policy file)",
            file=sys.stderr,
        )


def note_version_drift(command: str, run_dir: Path) -> None:
    """Say in one line that ``run_dir`` was recorded under other numpy/MuJoCo versions.

    The command goes on: a continuation or evaluation is still meaningful, only not
    bit-identical to the recorded run (``proleg.learning.run_folder.version_drift``).
    """
    from proleg.learning.run_folder import version_drift

    message = version_drift(run_dir)
    if message:
        print(f"proleg {command}: {message}", file=sys.stderr)
