"""``proleg run``, ``export-xml`` and ``config``: one episode, the model, the configuration."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from proleg.shell.arguments import (
    UsageError,
    check_output_file,
    check_range,
    config_arguments,
    learner_argument,
    load_config_from,
    note_policy_controller,
    note_version_drift,
    refuse_empty_path,
)


# -- proleg run ---------------------------------------------------------------------------------
def cmd_run(args: argparse.Namespace) -> int:
    """One episode of a controller on a scenario."""
    import numpy as np

    from proleg.shell.report import print_results
    from proleg.world.episode import REFERENCE_CONTROLLERS, EpisodeRunner, make_feedback

    controller = args.controller
    if controller not in REFERENCE_CONTROLLERS and Path(controller).is_dir():
        from proleg.shell.commands import evaluation_config, resolve_policy

        policy, run_config = resolve_policy(controller)  # a run folder: its policy and config
        config = evaluation_config(args, run_config)
        controller = str(policy)
    else:
        config = load_config_from(args)
    from proleg.config import MAX_SEED, MAX_STEPS

    check_range("--steps", args.steps, 1, MAX_STEPS)
    check_range("--seed", args.seed, 0, MAX_SEED)
    if args.record is not None:
        refuse_empty_path("--record", args.record)
        if Path(args.record).suffix != ".npz":
            raise UsageError(f"--record {args.record}: a recording is a .npz file; name it so")
        check_output_file(Path(args.record), "--record")
    runner = EpisodeRunner(config, seeds=[args.seed])
    rngs = [np.random.default_rng(args.seed)] if args.stochastic else None
    feedback, trained_with = make_feedback(
        controller, config.robot.n_joints, 1, rngs, robot=config.robot
    )
    try:
        built = runner.controller(feedback, trained_with)
    except ValueError as error:  # a policy file's settings that the robot cannot run
        if trained_with is None:
            raise
        raise ValueError(f"{controller}: {error}") from None
    if args.record is None:
        result = runner.run(built, steps=args.steps)[0][0]
    else:  # the same episode (recording reads, it changes no bit), kept frame by frame
        from proleg.learning.episode_replay import record_episode

        result, recording = record_episode(runner, built, args.controller, args.steps)
        try:
            recording.save(args.record)
        except OSError as error:
            raise UsageError(
                f"--record {args.record}: cannot write it ({error.strerror})"
            ) from None
        print(f"recorded {recording.steps} steps in {args.record}", file=sys.stderr)
    # the notes once the episode ran (a refusal, e.g. of a world whose v0 is 0, is one line)
    note_policy_controller("run", args.overrides, trained_with is not None)
    if Path(args.controller).is_dir():
        note_version_drift("run", Path(args.controller))
    if args.json:
        print(json.dumps(result.as_dict()))
    else:
        settings = built.config
        caption = f"generator {settings.generator}, feedback {list(settings.feedback)}"
        print_results(config.scenario.name, {args.controller: result}, caption)
    return 0


def cmd_export_xml(args: argparse.Namespace) -> int:
    """Write the generated MJCF of a scenario."""
    from proleg.formats.atomic_write import write_text_atomically
    from proleg.world.model import to_xml

    refuse_empty_path("-o", args.output)
    config = load_config_from(args)
    if args.output not in (None, "-"):
        check_output_file(Path(args.output))
    xml = to_xml(config.robot, config.terrain, config.physics, config.episode.head_x_m)
    if args.output in (None, "-"):
        sys.stdout.write(xml)
    else:
        try:
            write_text_atomically(args.output, xml)
        except OSError as error:
            raise UsageError(f"-o {args.output}: cannot write it ({error.strerror})") from None
        print(f"wrote {args.output}", file=sys.stderr)
    return 0


def cmd_config(args: argparse.Namespace) -> int:
    """Print the resolved configuration as TOML."""
    from proleg.config import dumps, scenario_names
    from proleg.learners.names import preset_listing

    if args.list_scenarios:
        print("\n".join(scenario_names()))
        return 0
    if args.list_learners:
        print(preset_listing())
        return 0
    sys.stdout.write(dumps(load_config_from(args, command="config")))  # what train runs
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``run``, ``export-xml`` and ``config``."""
    run = sub.add_parser("run", help="run one episode and print its eq. 10 reward and terms")
    config_arguments(run)
    run.add_argument(
        "--controller",
        default="open-loop",
        metavar="open-loop|reflex|tegotae|touch-amplitude|RUN|POLICY",
        help="the high level: open-loop (Ω = 0), reflex (raw-touch reflex), tegotae (phase "
        "feedback on controller.generator = phase_oscillator), touch-amplitude, a policy "
        "file, or a run folder (its policy.json, on its own config.toml unless "
        "--scenario/--config)",
    )
    run.add_argument("--steps", type=int, help="control steps (default: the scenario's)")
    run.add_argument("--seed", type=int, default=0, help="seed of the exploration noise")
    run.add_argument(
        "--stochastic", action="store_true", help="keep the policy's Gaussian units (exploration)"
    )
    run.add_argument("--json", action="store_true", help="print one JSON object")
    run.add_argument(
        "--record",
        metavar="FILE",
        help="also write the episode frame by frame (pose, S, λ, eq. 10's terms per step; "
        "a .npz) for proleg view FILE to replay",
    )
    run.set_defaults(func=cmd_run)

    export = sub.add_parser("export-xml", help="write the generated MJCF model")
    config_arguments(export)
    export.add_argument("-o", "--output", help="file to write (default: standard output)")
    export.set_defaults(func=cmd_export_xml)

    config = sub.add_parser("config", help="print the resolved configuration as TOML")
    config_arguments(config)
    learner_argument(config)
    config.add_argument("--show", action="store_true", help="print it (the default action)")
    config.add_argument("--list-scenarios", action="store_true", help="list shipped scenarios")
    config.add_argument(
        "--list-learners",
        action="store_true",
        help="list the learner presets of --learner, each with its learner.kind",
    )
    config.set_defaults(func=cmd_config)
