"""The ``train`` and ``evaluate`` sub-commands (listed by ``proleg.shell.cli``)."""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from proleg.learning.run_folder import RunFolder
from proleg.shell import arguments, train_watch
from proleg.shell.arguments import UsageError

if TYPE_CHECKING:
    from proleg.control import Controller, ControllerConfig
    from proleg.learning.trainer import Trainer
    from proleg.world.episode import EpisodeRunner


def parse_seeds(text: str) -> list[int]:
    """``--seeds`` → a list of distinct seeds (``proleg.config.parse_seeds``)."""
    from proleg.config import ConfigError
    from proleg.config import parse_seeds as parse

    try:
        return parse(text)
    except ConfigError as error:
        raise UsageError(f"--{error}") from None


def check_train_options(args: argparse.Namespace) -> None:
    """Refuse a bad ``--episodes``, ``--seed`` or ``--threads`` under its own name.

    (Passed on as ``--set training.episodes=N``, they would be reported as that.)
    """
    from proleg.config import MAX_EPISODES, MAX_SEED

    arguments.refuse_empty_path("--out", args.out)
    arguments.check_range("--episodes", args.episodes, 1, MAX_EPISODES)
    arguments.check_range("--seed", args.seed, 0, MAX_SEED)
    arguments.check_threads(args.threads)
    if args.seed is not None and args.seeds:
        raise UsageError("give --seed N or --seeds LIST, not both")
    if args.resume and args.out:
        raise UsageError("--resume continues runs in their own folders; give no --out")
    if args.resume:
        given = [Path(run).resolve() for run in args.resume]
        twice = sorted({str(run) for run in args.resume if given.count(Path(run).resolve()) > 1})
        if twice:
            raise UsageError(f"--resume: {', '.join(twice)} given more than once")
        for run in args.resume:
            if not Path(run).exists():
                raise UsageError(f"--resume {run}: no such folder")


# -- proleg train -------------------------------------------------------------------------------
def cmd_train(args: argparse.Namespace) -> int:
    """Train the paper's policy (or continue a run with --resume)."""
    from proleg.shell.progress import TrainingProgress

    check_train_options(args)
    train_watch.check_options(args)  # --watch: a port in use is refused before any work
    trainer = _resumed_trainer(args) if args.resume else _new_trainer(args)
    trainer.warn = lambda message: print(f"proleg train: warning: {message}", file=sys.stderr)
    total = trainer.config.training.episodes
    folders = ", ".join(str(d) for d in trainer.run_dirs)
    try:  # from here on a Ctrl-C says how to continue (the run folders hold a run)
        if not args.quiet and trainer.episode < total:
            print(
                f"training {len(trainer.seeds)} seed(s) on '{trainer.config.scenario.name}' "
                f"for {total} episodes of {trainer.config.episode.steps} steps -> {folders}",
                file=sys.stderr,
            )
        progress = (
            None
            if args.quiet
            else TrainingProgress(
                total, trainer.episode, earlier=_earlier(trainer), per_update=trainer.members
            )
        )
        watch = train_watch.start(args, trainer)  # None without --watch
        try:
            with progress if progress else contextlib.nullcontext():
                trainer.train(progress.update if progress else None)
        finally:
            if watch is not None:
                watch.close()
    except KeyboardInterrupt as interrupt:
        return _stopped(trainer, interrupt)
    if not args.quiet:
        print(f"finished {trainer.episode} episodes; policies in {folders}", file=sys.stderr)
    return 0


def _earlier(trainer: Trainer) -> list[float]:
    """The mean reward over seeds of each episode already in metrics.csv (kept on resume)."""
    if not trainer.episode:
        return []
    per_seed = [RunFolder(d).read_metrics()[: trainer.episode] for d in trainer.run_dirs]
    return [
        sum(float(rows[i]["reward"]) for rows in per_seed) / len(per_seed)
        for i in range(min(len(rows) for rows in per_seed))
    ]


def _resumed_trainer(args: argparse.Namespace) -> Trainer:
    """``--resume RUN...``: the runs' own configuration, from their last checkpoints."""
    from proleg.learning.checkpoint import CheckpointError
    from proleg.learning.trainer import Trainer

    if (
        args.scenario
        or args.config
        or args.overrides
        or args.seeds
        or args.seed is not None
        or args.learner
    ):
        raise UsageError(
            "--resume continues a run with its own configuration; "
            "give no other configuration options"
        )
    for run in args.resume:
        if not RunFolder(run).has_config():
            raise UsageError(_no_run(Path(run)))
    episodes, rounded = _resumed_episodes(Path(args.resume[0]), args.episodes)

    def note(message: str) -> None:  # told once the resume holds: the rounding first
        for line in (rounded, message) if rounded else (message,):
            print(f"proleg train: {line}", file=sys.stderr)

    try:
        trainer = Trainer.resume(
            [Path(r) for r in args.resume],
            args.threads,
            warn=lambda m: print(f"proleg train: warning: {m}", file=sys.stderr),
            episodes=episodes,
            note=note,
        )
    except (CheckpointError, ValueError) as error:
        # one line: a refusal of the rounded number says what it was rounded from
        raise UsageError(f"{error} ({rounded})" if rounded else str(error)) from None
    for run in args.resume:  # (after every refusal: a refused resume is one line)
        arguments.note_version_drift("train", Path(run))
    return trainer


def _resumed_episodes(run_dir: Path, episodes: int | None) -> tuple[int | None, str]:
    """``--resume RUN --episodes N``: N rounded up to whole updates of the run's learner.

    Args:
        run_dir: the (first) run folder resumed.
        episodes: ``--episodes``, or None.

    Returns:
        The number of episodes to give ``Trainer.resume``, and the line that says it was
        rounded (``proleg.config.rounding_note``; empty when it was not). A config.toml
        that does not read, or a number past the limit once rounded, is left as it is, for
        ``Trainer.resume`` to refuse.
    """
    from proleg.config import MAX_EPISODES, ConfigError, rounding_note, whole_updates

    if episodes is None:
        return None, ""
    try:
        learner = RunFolder(run_dir).read_config().learner
    except (ConfigError, OSError):
        return episodes, ""
    rounded = whole_updates(episodes, learner)
    if rounded == episodes or rounded > MAX_EPISODES:
        return episodes, ""
    return rounded, rounding_note(f"--episodes {episodes}", episodes, learner)


def _no_run(folder: Path) -> str:
    """Why ``--resume FOLDER`` has nothing to resume (no config.toml), and what to do."""
    names = {p.name for p in folder.iterdir()} if folder.is_dir() else None
    if names is not None and names <= {RunFolder.LOCK}:  # empty, or a start stopped early
        return (
            f"{folder}: no training was started in it (it is empty, or a start was stopped "
            f"before its first episode); start one with proleg train --out {folder} and the "
            "options of that start"
        )
    return f"{folder}: not a proleg run folder (no config.toml)"


def _new_trainer(args: argparse.Namespace) -> Trainer:
    """New run folders for the configuration and seeds the options name."""
    from proleg.config import Override
    from proleg.learning.run_folder import default_run_dir
    from proleg.learning.trainer import Trainer

    overrides: list[str | Override] = list(args.overrides)
    if args.episodes is not None:  # an error names the option as given
        episodes = f"training.episodes={args.episodes}"
        overrides.append(Override(episodes, f"--episodes {args.episodes}"))
    if args.seed is not None:
        overrides.append(Override(f"training.seed={args.seed}", f"--seed {args.seed}"))
    config = arguments.load_config_from(
        argparse.Namespace(
            scenario=args.scenario,
            config=args.config,
            overrides=overrides,
            learner=args.learner,
        ),
        command="train",  # --episodes 10 with ARS: 16, said in one line
    )
    if config.learner.kind == "cmaes":  # before any folder is made
        from proleg.learners.population import import_cma

        import_cma()
    seeds = parse_seeds(args.seeds) if args.seeds else [config.training.seed]
    root = Path(args.out) if args.out else Path("runs")
    if args.out and len(seeds) == 1:
        run_dirs = [root]
        if not RunFolder(root).is_run():  # (a run folder: Trainer.create says)
            arguments.refuse_other_files(root, RunFolder.NAMES)  # a failed start's too
    else:
        if RunFolder(root).is_run():
            raise UsageError(
                f"--out {root}: a run folder; the run folders of --seeds go into a parent folder"
            )
        run_dirs = [default_run_dir(root, config.scenario.name, s) for s in seeds]
    made = arguments.make_run_folders(run_dirs)
    try:
        return Trainer.create(config, seeds, run_dirs, args.threads)
    except BaseException:  # Ctrl-C while v0 is measured: Trainer.create removed its files
        arguments.remove_folders(made)  # and the folders made for it go too: nothing is left behind
        raise


def _stopped(trainer: Trainer, interrupt: KeyboardInterrupt) -> int:
    """Say what Ctrl-C or SIGTERM saved and how to go on; the exit status (130 or 143)."""
    from proleg.shell.interrupts import how_stopped

    resume = " ".join(str(d) for d in trainer.run_dirs)
    saved, reached = trainer.episodes_saved, trainer.episode
    rerun = f" (episode {saved + 1}-{reached} will run again)" if reached > saved else ""
    how, status = how_stopped(interrupt)
    episodes = "1 episode" if saved == 1 else f"{saved} episodes"
    print(
        f"proleg train: {how}; {episodes} saved{rerun}; continue with: "
        f"proleg train --resume {resume}",
        file=sys.stderr,
    )
    return status


# -- proleg evaluate ----------------------------------------------------------------------------
def resolve_policy(target: str) -> tuple[Path, Path | None]:
    """A run folder or a policy file → (policy file, the run's config.toml or None).

    A run folder that is not finished (interrupted, or still training) has no policy.json
    yet: its newest usable checkpoint's weights are written to a temporary policy file
    instead, and a note on standard error says which episode they are from.
    """
    path = Path(target)
    if path.is_dir():
        folder = RunFolder(path)
        config = folder.config
        if not config.is_file():  # its world unknown: not the default world, silently
            raise UsageError(_no_config(path))
        policy = folder.policy
        if not policy.is_file():
            policy = _checkpoint_policy(path)
        return policy, config
    if not path.exists():
        raise UsageError(f"{target}: no such run folder or policy file")
    if path.suffix == ".npz":
        raise UsageError(
            f"{target}: a checkpoint, not a policy file; give its run folder "
            f"({path.parent.parent}): an unfinished run's newest checkpoint is used"
        )
    return path, None


def _no_config(folder: Path) -> str:
    """Why a folder without config.toml is no run folder to take a policy from (one line)."""
    policy = RunFolder(folder).policy
    if policy.is_file():
        return (
            f"{folder}: no config.toml (the world the run was trained in); to run its policy "
            f"on the default world (or --scenario), give the policy file: {policy}"
        )
    return arguments.sweep_folder_message(folder) or (
        f"{folder}: not a proleg run folder (no config.toml)"
    )


def _checkpoint_policy(run_dir: Path) -> Path:
    """The newest usable checkpoint of an unfinished run as a temporary policy file.

    The file's temporary folder is removed when the process exits.
    """
    import atexit
    import shutil
    import tempfile

    from proleg.formats.policy_file import PolicyFile, save_policy
    from proleg.learning.trainer import resume_point

    checkpoint = resume_point(run_dir, warn=lambda message: None)
    if checkpoint is None or not RunFolder(run_dir).has_config():
        raise UsageError(
            f"{run_dir}: no policy.json (is the run finished? continue it with proleg train "
            f"--resume {run_dir}) and no checkpoint to take its weights from yet"
        )
    config = RunFolder(run_dir).read_config()
    metadata = {
        "scenario": config.scenario.name,
        "seed": config.training.seed,
        "episodes": checkpoint.episode,
        "from_checkpoint": str(run_dir),
    }
    folder = Path(tempfile.mkdtemp(prefix="proleg-checkpoint-"))
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    policy = folder / RunFolder.POLICY
    save_policy(policy, PolicyFile(checkpoint.weights, config.policy, config.controller, metadata))
    print(
        f"proleg: note: {run_dir} is not finished (no policy.json): using the weights of "
        f"its checkpoint after episode {checkpoint.episode}",
        file=sys.stderr,
    )
    return policy


def evaluation_config(args: argparse.Namespace, run_config: Path | None):
    """The run's own configuration (with any --set on top), unless --scenario or --config."""
    from proleg.config import read_config

    if run_config is not None and not (args.scenario or args.config):
        return read_config(run_config, args.overrides)
    return arguments.load_config_from(args)


#: The most ``evaluate --episodes``: each is one world of one batch.
MAX_EVALUATION_EPISODES = 1000
#: The largest ``evaluate --jitter``: a shift of the start by more than a metre moves it
#: off the track's run-up (or onto the hills).
MAX_JITTER_M = 1.0
#: ``evaluate --jitter``'s default (m).
DEFAULT_JITTER_M = 0.1


def cmd_evaluate(args: argparse.Namespace) -> int:
    """The deterministic policy beside open-loop and reflex."""
    import numpy as np

    from proleg.shell.report import print_evaluation
    from proleg.world.episode import EpisodeRunner, make_feedback

    policy, run_config = resolve_policy(args.target)
    config = evaluation_config(args, run_config)
    from proleg.config import MAX_SEED, MAX_STEPS

    _standard_perturbation(args)
    arguments.check_range("--episodes", args.episodes, 1, MAX_EVALUATION_EPISODES)
    arguments.check_range("--steps", args.steps, 1, MAX_STEPS)
    arguments.check_range("--seed", args.seed, 0, MAX_SEED)
    jitter_given = args.jitter is not None
    if not jitter_given:
        args.jitter = DEFAULT_JITTER_M
    if not 0 <= args.jitter <= MAX_JITTER_M:  # (NaN fails this too)
        raise UsageError(f"--jitter must be in 0..{MAX_JITTER_M} (metres), got {args.jitter}")
    ranges = _perturbation_ranges(args)
    if ranges.changes_the_robot and args.episodes == 1:
        raise UsageError(
            "--friction-spread, --mass-spread and --armature-max perturb the episodes after "
            "the first (the nominal world): give --episodes N with N >= 2 (e.g. 20)"
        )
    if jitter_given and args.jitter > 0 and args.episodes == 1:
        raise UsageError(
            "--jitter shifts the starts of the episodes after the first (which starts where "
            "training started): give --episodes N with N >= 2 (e.g. 20)"
        )
    n = args.episodes
    # all three with the policy's own controller settings: one gait, three high levels
    trained_with = make_feedback(str(policy), config.robot.n_joints, 1)[1]
    settings = _settings_by_controller(trained_with)
    names = tuple(settings)
    worlds = None
    if not ranges.changes_the_robot:  # one batch: the worlds differ in their start only
        # episode 0 starts where training started; the others up to ±jitter away
        shifts = np.zeros(n)
        shifts[1:] = np.random.default_rng(args.seed).uniform(-args.jitter, args.jitter, n - 1)
        runner = EpisodeRunner(config, batch_size=n)
        results: dict[str, list] = {}
        for name in names:
            source = str(policy) if name == "policy" else name

            def build(
                lane: EpisodeRunner, rows: slice, source: str = source, name: str = name
            ) -> Controller:
                feedback, _ = make_feedback(source, config.robot.n_joints, rows.stop - rows.start)
                return lane.controller(feedback, settings[name])

            # the worlds in lanes, one per core (EpisodeRunner.run_lanes)
            results[name] = runner.run_lanes(build, steps=args.steps, start_shift_m=shifts)
    else:
        results, worlds = _perturbed_episodes(config, policy, settings, ranges, args)
    # the notes once the episodes ran (a refusal, e.g. of a world whose v0 is 0, is one line)
    arguments.note_policy_controller("evaluate", args.overrides, True)
    if run_config is not None:
        arguments.note_version_drift("evaluate", run_config.parent)
    if args.json:
        document = {
            "scenario": config.scenario.name,
            "policy": str(policy),
            "controllers": {
                k: [None if r is None else r.as_dict() for r in v] for k, v in results.items()
            },
        }
        if worlds is not None:
            document["worlds"] = [w.as_dict() for w in worlds]
        print(json.dumps(document))
    else:
        print_evaluation(config.scenario.name, results)
    return 0


def _settings_by_controller(trained_with: ControllerConfig) -> dict[str, ControllerConfig]:
    """The controller settings of evaluate's policy, open-loop and reflex rows.

    All three run the policy's own settings (one gait, three high levels). The reflex
    drives the offset (eq. 4): for a policy whose ``controller.feedback`` does not list
    it, the references run with ``offset`` put first, their other targets at λ = 0.
    """
    import dataclasses

    reference = trained_with
    if "offset" not in trained_with.feedback:
        reference = dataclasses.replace(trained_with, feedback=("offset", *trained_with.feedback))
    return {"policy": trained_with, "open-loop": reference, "reflex": reference}


def _standard_perturbation(args: argparse.Namespace) -> None:
    """Fill in evaluate's options not given: ``--perturbed``'s standard set, else none.

    ``--perturbed`` is ``STANDARD_PERTURBATION`` in ``STANDARD_EPISODES`` worlds (the
    studies' 20); an option given beside it keeps its value.
    """
    from proleg.world.perturbation import STANDARD_EPISODES, STANDARD_PERTURBATION

    standard = STANDARD_PERTURBATION if args.perturbed else None
    if args.episodes is None:
        args.episodes = STANDARD_EPISODES if standard else 1
    if args.jitter is None and standard:
        args.jitter = standard.start_shift_m
    for name, field in (
        ("friction_spread", "friction_spread"),
        ("mass_spread", "mass_spread"),
        ("armature_max", "armature_max_kgm2"),
    ):
        if getattr(args, name) is None:
            setattr(args, name, getattr(standard, field) if standard else 0.0)


def _perturbation_ranges(args: argparse.Namespace):
    """The ``PerturbationRanges`` of evaluate's options (refused in one line if out of range)."""
    from proleg.world.perturbation import PerturbationRanges

    try:
        return PerturbationRanges(
            args.jitter, args.friction_spread, args.mass_spread, args.armature_max
        )
    except ValueError as error:
        option = {
            "friction_spread": "--friction-spread",
            "mass_spread": "--mass-spread",
            "armature_max_kgm2": "--armature-max",
            "start_shift_m": "--jitter",
        }
        message = str(error)
        for key, name in option.items():
            message = message.replace(key, name, 1) if message.startswith(key) else message
        raise UsageError(message) from None


def _perturbed_episodes(config, policy: Path, settings, ranges, args: argparse.Namespace):
    """One episode per perturbed world and controller (``learning.studies``).

    The three controllers of a world run side by side, one lane each; rewards use the
    nominal world's v0. A world that diverges is run again controller by controller, and
    only those that diverge alone count as such (None).
    """
    import numpy as np

    from proleg.learning.studies import Entrants, evaluate_in_worlds, nominal_flat_speed
    from proleg.world.episode import make_feedback
    from proleg.world.perturbation import perturbed_worlds

    v0 = nominal_flat_speed(config, settings["policy"])
    worlds = perturbed_worlds(config.robot, ranges, args.episodes, np.random.default_rng(args.seed))
    names = tuple(settings)
    sources = [str(policy) if name == "policy" else name for name in names]
    per_row = list(settings.values())

    def build(lane: EpisodeRunner, rows: slice) -> Controller:  # world b: controller b
        feedback, _ = make_feedback(sources[rows.start], config.robot.n_joints, 1)
        return lane.controller(feedback, per_row[rows.start])

    group = Entrants(names, build, nthread=len(names))
    table = evaluate_in_worlds(config, worlds, [group], v0, args.steps)
    results = {name: [row[k] for row in table] for k, name in enumerate(names)}
    return results, worlds


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``train`` and ``evaluate``."""
    train = sub.add_parser(
        "train",
        help="train the feedback policy (ARS; the paper's learner: --learner reinforce)",
        description="With no arguments: the paper's experiment on the default scenario "
        "(Table II, eta 0.8, 1000 episodes) with the default learner, 'ars' "
        "(augmented random search: 8 episodes an update, on every core; docs/learners.md "
        "compares the learners); --learner adaptive is eq. 9 with adapted parameter "
        "exploration (one episode an update), --learner reinforce the paper's own "
        "(sigma 0.1 on the outputs, alpha 0.1, b 0).",
    )
    arguments.config_arguments(train)
    train.add_argument("--seed", type=int, help="seed (default: training.seed, 0)")
    train.add_argument(
        "--seeds", metavar="LIST", help="train several seeds in lockstep, e.g. 0-9 or 0,3,5"
    )
    train.add_argument(
        "--episodes",
        type=int,
        help="episodes (default: training.episodes), rounded up to whole updates of a "
        "population learner, said in one line: ARS runs 8 an update, so 10 runs 16 "
        "(and the run folder's config.toml says 16)",
    )
    arguments.learner_argument(train)
    train.add_argument(
        "--out",
        metavar="DIR",
        help="run folder (one seed) or parent of the run folders "
        "(default: runs/<scenario>__<seed>__<time>)",
    )
    train.add_argument(
        "--resume",
        nargs="+",
        metavar="RUN",
        help="continue run folder(s); with --episodes N, extend them to N episodes",
    )
    train.add_argument("--threads", type=int, help=arguments.THREADS_HELP)
    train.add_argument("--quiet", action="store_true", help="no progress display")
    train_watch.add_arguments(train)
    train.set_defaults(func=cmd_train)

    evaluate = sub.add_parser(
        "evaluate", help="the deterministic policy beside open-loop and reflex"
    )
    evaluate.add_argument("target", metavar="RUN|POLICY", help="a run folder or a policy file")
    arguments.config_arguments(evaluate, "evaluate on another scenario (default: the run's own)")
    evaluate.add_argument(
        "--episodes",
        type=int,
        help="episodes per controller, with shifted starts (default 1, with --perturbed "
        f"20; at most {MAX_EVALUATION_EPISODES})",
    )
    evaluate.add_argument(
        "--perturbed",
        action="store_true",
        help="the studies' standard worlds (STANDARD_PERTURBATION): --episodes 20 "
        "--jitter 0.1 --friction-spread 0.1 --mass-spread 0.1 --armature-max 0.003, "
        "each unless given",
    )
    evaluate.add_argument(
        "--jitter",
        type=float,
        metavar="M",
        help="start shift range for episodes after the first (m, "
        f"0..{MAX_JITTER_M}, default {DEFAULT_JITTER_M}; with --episodes N >= 2)",
    )
    evaluate.add_argument(
        "--friction-spread",
        type=float,
        metavar="F",
        help="perturb each episode after the first: friction scaled by 1 ± F (0..0.9, default 0)",
    )
    evaluate.add_argument(
        "--mass-spread",
        type=float,
        metavar="F",
        help="... segment and pad masses scaled by 1 ± F (0..0.9)",
    )
    evaluate.add_argument(
        "--armature-max",
        type=float,
        metavar="KGM2",
        help="... servo armature raised by up to KGM2 (0..0.1 kg m²); any of the three runs "
        "each world on its own model",
    )
    evaluate.add_argument(
        "--seed", type=int, default=0, help="seed of the start shifts and perturbations"
    )
    evaluate.add_argument("--steps", type=int, help="control steps (default: the scenario's)")
    evaluate.add_argument("--json", action="store_true", help="print one JSON object")
    evaluate.set_defaults(func=cmd_evaluate)
