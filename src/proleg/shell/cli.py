"""The ``proleg`` command: one sub-command per step of the user's workflow."""

from __future__ import annotations

import argparse
import json
import os
import sys
import typing
from collections.abc import Callable, Sequence
from pathlib import Path

from proleg import __version__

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
    """Refuse an integer option outside ``low..high`` (None: not given, accepted)."""
    if value is None:
        return
    if value < low:
        raise UsageError(f"{option} must be >= {low}, got {value}")
    if value > high:
        raise UsageError(f"{option} must be <= {high}, got {value}")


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


def _config_arguments(parser: argparse.ArgumentParser, scenario_help: str | None = None) -> None:
    parser.add_argument(
        "--scenario",
        metavar="NAME|FILE",
        help=scenario_help or "a shipped scenario (climb, paper, flat) or a scenario TOML file",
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


def _load(args: argparse.Namespace):
    from proleg.config import load_config

    return load_config(args.scenario, args.config, args.overrides)


# -- proleg run ---------------------------------------------------------------------------------
def cmd_run(args: argparse.Namespace) -> int:
    """One episode of a controller on a scenario."""
    import numpy as np

    from proleg.shell.report import print_results
    from proleg.world.episode import EpisodeRunner, make_feedback

    controller = args.controller
    if controller not in ("open-loop", "reflex") and Path(controller).is_dir():
        from proleg.shell.commands import evaluation_config, resolve_policy

        policy, run_config = resolve_policy(controller)  # a run folder: its policy and config
        config = evaluation_config(args, run_config)
        controller = str(policy)
    else:
        config = _load(args)
    from proleg.config import MAX_SEED, MAX_STEPS

    check_range("--steps", args.steps, 1, MAX_STEPS)
    check_range("--seed", args.seed, 0, MAX_SEED)
    runner = EpisodeRunner(config, seeds=[args.seed])
    rngs = [np.random.default_rng(args.seed)] if args.stochastic else None
    feedback, trained_with = make_feedback(controller, config.robot.n_segments - 1, 1, rngs)
    result = runner.run(runner.controller(feedback, trained_with), steps=args.steps)[0][0]
    if args.json:
        print(json.dumps(result.as_dict()))
    else:
        print_results(config.scenario.name, {args.controller: result})
    return 0


def cmd_export_xml(args: argparse.Namespace) -> int:
    """Write the generated MJCF of a scenario."""
    from proleg.world.model import to_xml

    config = _load(args)
    if args.output not in (None, "-"):
        check_output_file(Path(args.output))
    xml = to_xml(config.robot, config.terrain, config.physics, config.episode.head_x_m)
    if args.output in (None, "-"):
        sys.stdout.write(xml)
    else:
        try:
            Path(args.output).write_text(xml)
        except OSError as error:
            raise UsageError(f"-o {args.output}: cannot write it ({error.strerror})") from None
        print(f"wrote {args.output}", file=sys.stderr)
    return 0


def cmd_config(args: argparse.Namespace) -> int:
    """Print the resolved configuration as TOML."""
    from proleg.config import dumps, scenario_names

    if args.list_scenarios:
        print("\n".join(scenario_names()))
        return 0
    sys.stdout.write(dumps(_load(args)))
    return 0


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
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    run = sub.add_parser("run", help="run one episode and print its eq. 10 reward and terms")
    _config_arguments(run)
    run.add_argument(
        "--controller",
        default="open-loop",
        metavar="open-loop|reflex|RUN|POLICY",
        help="the high level: open-loop (Ω = 0), reflex (raw-touch reflex), a policy file, or "
        "a run folder (its policy.json, on its own config.toml unless --scenario/--config)",
    )
    run.add_argument("--steps", type=int, help="control steps (default: the scenario's)")
    run.add_argument("--seed", type=int, default=0, help="seed of the exploration noise")
    run.add_argument(
        "--stochastic", action="store_true", help="keep the policy's Gaussian units (exploration)"
    )
    run.add_argument("--json", action="store_true", help="print one JSON object")
    run.set_defaults(func=cmd_run)

    export = sub.add_parser("export-xml", help="write the generated MJCF model")
    _config_arguments(export)
    export.add_argument("-o", "--output", help="file to write (default: standard output)")
    export.set_defaults(func=cmd_export_xml)

    config = sub.add_parser("config", help="print the resolved configuration as TOML")
    _config_arguments(config)
    config.add_argument("--show", action="store_true", help="print it (the default action)")
    config.add_argument("--list-scenarios", action="store_true", help="list shipped scenarios")
    config.set_defaults(func=cmd_config)

    for register in EXTRA_COMMANDS:
        register(sub)
    return parser


#: Functions that add more sub-commands (train, evaluate, plot, ...) to the parser.
EXTRA_COMMANDS: list[Callable[[argparse._SubParsersAction], None]] = []


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``proleg`` console script."""
    from proleg.shell import commands  # noqa: F401  (registers the other sub-commands)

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
