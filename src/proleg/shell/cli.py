"""The ``proleg`` command: one sub-command per step of the user's workflow.

The sub-commands are listed here, in ``COMMANDS``; each module adds its own to the parser
(``register``) and imports only ``proleg.shell.arguments`` of the shell's common parts.
"""

from __future__ import annotations

import argparse
import sys
import typing
from collections.abc import Sequence

from proleg import __version__
from proleg.shell import commands, figure_commands, run_commands, sweep_command
from proleg.shell.arguments import EXIT_FAILURE, EXIT_USAGE, UsageError

#: The modules of the sub-commands, in the order ``proleg --help`` lists them.
COMMANDS = (run_commands, commands, figure_commands, sweep_command)


class _Parser(argparse.ArgumentParser):
    """argparse's parser, with its refusals in one line (usage is one ``--help`` away)."""

    def error(self, message: str) -> typing.NoReturn:
        """Print ``proleg <command>: error: ...`` and exit with status 2."""
        from proleg.config import one_line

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
    for module in COMMANDS:
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``proleg`` console script."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as done:  # --help, --version, or argparse's refusal (printed already)
        return done.code if isinstance(done.code, int) else EXIT_USAGE
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    from proleg.config import ConfigError
    from proleg.shell.interrupts import EXIT_TERMINATED, Terminated, terminate_as_interrupt
    from proleg.world.simulation import SimulationDiverged

    try:
        with terminate_as_interrupt():
            return int(args.func(args) or 0)
    except (ConfigError, UsageError) as error:
        print(f"proleg {args.command}: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except SimulationDiverged as error:
        print(f"proleg {args.command}: simulation failed: {error}", file=sys.stderr)
        return EXIT_FAILURE
    except ValueError as error:  # bad input found deeper (policy files, arrays)
        print(f"proleg {args.command}: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except Terminated:
        print(f"proleg {args.command}: terminated (SIGTERM)", file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        print(f"proleg {args.command}: interrupted", file=sys.stderr)
        return 130
    except OSError as error:  # the filesystem failed under a running command
        where = f" {error.filename}" if error.filename else ""
        print(
            f"proleg {args.command}: error: cannot write or read{where}: {error.strerror or error}",
            file=sys.stderr,
        )
        return EXIT_FAILURE
