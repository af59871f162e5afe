"""The ``proleg`` command: one sub-command per step of the user's workflow."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from proleg import __version__

EXIT_USAGE = 2
EXIT_FAILURE = 1


class UsageError(ValueError):
    """Bad input from the user: printed as one line, exit status 2."""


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

    config = _load(args)
    if args.steps is not None and args.steps < 1:
        raise UsageError(f"--steps must be >= 1, got {args.steps}")
    runner = EpisodeRunner(config, seeds=[args.seed])
    rngs = [np.random.default_rng(args.seed)] if args.stochastic else None
    feedback, trained_with = make_feedback(args.controller, config.robot.n_segments - 1, 1, rngs)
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
    xml = to_xml(config.robot, config.terrain, config.physics, config.episode.head_x_m)
    if args.output in (None, "-"):
        sys.stdout.write(xml)
    else:
        Path(args.output).write_text(xml)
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


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every sub-command."""
    parser = argparse.ArgumentParser(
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
        metavar="open-loop|reflex|POLICY",
        help="the high level: open-loop (Ω = 0), reflex (raw-touch reflex) or a policy file",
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
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    from proleg.config import ConfigError
    from proleg.world.simulation import SimulationDiverged

    try:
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
    except KeyboardInterrupt:
        print(f"proleg {args.command}: interrupted", file=sys.stderr)
        return 130
