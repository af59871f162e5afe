"""The ``proleg`` command: one sub-command per step of the user's workflow.

The sub-commands are listed here, in ``COMMANDS``; each module adds its own to the parser
(``register``) and imports only ``proleg.shell.arguments`` of the shell's common parts.
This module imports them (numpy and MuJoCo with them) only inside ``main``, so that a Ctrl-C
while they load ends the command with one line and status 130, as it does later.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import typing
from collections.abc import Sequence

from proleg import __version__

#: The exit status of a command stopped by Ctrl-C (128 + SIGINT), as a shell reports it.
EXIT_INTERRUPTED = 130

#: The modules of the sub-commands (in ``proleg.shell``), in the order ``--help`` lists them.
COMMANDS = (
    "run_commands",
    "commands",
    "figure_commands",
    "sweep_command",
    "export_command",
    "drive_command",
    "bring_up_command",
)


class _Parser(argparse.ArgumentParser):
    """argparse's parser, with its refusals in one line (usage is one ``--help`` away)."""

    def error(self, message: str) -> typing.NoReturn:
        """Print ``proleg <command>: error: ...`` and exit with status 2."""
        from proleg.config import one_line
        from proleg.shell.arguments import EXIT_USAGE

        self.exit(EXIT_USAGE, f"{self.prog}: error: {one_line(message)} (see {self.prog} -h)\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every sub-command."""
    parser = _Parser(
        prog="proleg",
        description="CPG locomotion with sensory feedback for a caterpillar-like robot "
        "(MuJoCo): train, evaluate, plot and render the paper's experiment.",
    )
    parser.add_argument("--version", action="version", version=f"proleg {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMANDS:  # imported here: MuJoCo loads with them (``_check_mujoco`` first)
        importlib.import_module(f"proleg.shell.{name}").register(sub)
    return parser


def _check_mujoco() -> str | None:
    """Why MuJoCo cannot be imported here (one line), or None.

    ``import mujoco`` loads the OpenGL backend that ``MUJOCO_GL`` names and raises when it
    is missing (``osmesa`` without libOSMesa) or unknown; every command imports MuJoCo.
    """
    try:
        import mujoco  # noqa: F401
    except Exception as error:  # noqa: BLE001  (any failure of the import is reported)
        backend = os.environ.get("MUJOCO_GL")
        where = f" with MUJOCO_GL={backend}" if backend else ""
        hint = " (unset MUJOCO_GL, or use egl or glfw where installed)" if backend else ""
        return f"cannot load MuJoCo{where}: {type(error).__name__}: {error}{hint}"
    return None


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``proleg`` console script."""
    try:  # loading MuJoCo and the commands' modules takes about a second
        from proleg.shell.arguments import EXIT_USAGE

        problem = _check_mujoco()
        if problem is not None:
            print(f"proleg: error: {problem}", file=sys.stderr)
            return EXIT_USAGE
        parser = build_parser()
        try:
            args = parser.parse_args(argv)
        except SystemExit as done:  # --help, --version, or argparse's refusal (printed already)
            return done.code if isinstance(done.code, int) else EXIT_USAGE
    except KeyboardInterrupt:
        print("proleg: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    return _run(args)


def _run(args: argparse.Namespace) -> int:
    """Run the parsed command; its refusals and failures in one line, with their status."""
    try:
        from proleg.config import ConfigError
        from proleg.control._checks import MissingOptionalPackage
        from proleg.shell.arguments import EXIT_FAILURE, EXIT_USAGE, UsageError
        from proleg.shell.interrupts import Terminated, terminate_as_interrupt
        from proleg.world.simulation import SimulationDiverged
    except KeyboardInterrupt:
        print(f"proleg {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    try:
        with terminate_as_interrupt():
            return int(args.func(args) or 0)
    except (ConfigError, UsageError, MissingOptionalPackage) as error:
        print(f"proleg {args.command}: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except SimulationDiverged as error:
        print(f"proleg {args.command}: simulation failed: {error}", file=sys.stderr)
        return EXIT_FAILURE
    except ValueError as error:  # bad input found deeper (policy files, arrays)
        print(f"proleg {args.command}: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except Terminated as stop:
        print(f"proleg {args.command}: terminated ({stop.signal_name})", file=sys.stderr)
        return stop.exit_status
    except KeyboardInterrupt:
        print(f"proleg {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except OSError as error:  # the filesystem failed under a running command
        where = f" {error.filename}" if error.filename else ""
        print(
            f"proleg {args.command}: error: cannot write or read{where}: {error.strerror or error}",
            file=sys.stderr,
        )
        return EXIT_FAILURE
