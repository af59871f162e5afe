"""``proleg plot``, ``proleg render`` and ``proleg view``: the paper's figures, videos, viewer.

Listed by ``proleg.shell.cli`` (``register``). A controller SOURCE is a run folder (its
``policy.json`` on its ``config.toml``), a policy file, ``open-loop`` or ``reflex``; policies
run deterministically, as in the paper's evaluation.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from proleg.learning.run_folder import RunFolder
from proleg.shell import arguments
from proleg.shell.arguments import UsageError

if TYPE_CHECKING:
    from proleg.config import Config
    from proleg.world.reward import EpisodeResult

SOURCE_METAVAR = "RUN|POLICY|open-loop|reflex"

_NO_POLICY = (
    "{path}: no policy.json (is the run finished? continue it with proleg train --resume {path})"
)


# -- resolving what to run ----------------------------------------------------------------------
def _is_run_folder(path: Path) -> bool:
    return path.is_dir() and RunFolder(path).metrics.is_file() and RunFolder(path).has_config()


def _check_run_folder(path: Path) -> Path:
    if path.is_file():
        if path.suffix == ".json":
            raise UsageError(
                f"{path}: a policy file, but plot needs run folders (their metrics.csv); "
                f"for a policy file: proleg render {path} or proleg evaluate {path}"
            )
        raise UsageError(f"{path}: a file, not a run folder")
    if not path.is_dir():
        raise UsageError(f"{path}: no such run folder")
    if not _is_run_folder(path):
        raise UsageError(
            arguments.sweep_folder_message(path)
            or f"{path}: not a proleg run folder (it needs metrics.csv and config.toml)"
        )
    return path


def run_config(args: argparse.Namespace, run_dir: Path) -> Config:
    """A run folder's own configuration with any --set on top, unless --scenario or --config."""
    if args.scenario or args.config:
        return arguments.load_config_from(args)
    return RunFolder(run_dir).read_config(args.overrides)


@dataclass(frozen=True)
class Source:
    """A controller to run and the configuration to run it on.

    Attributes:
        controller: a name of ``REFERENCE_CONTROLLERS`` or a policy file's path (for
            ``make_feedback``).
        config: the resolved configuration.
        name: how to name it in messages and titles.
    """

    controller: str
    config: Config
    name: str


def resolve_source(text: str, args: argparse.Namespace) -> Source:
    """The controller and configuration named by a SOURCE argument.

    A run folder runs on its own ``config.toml`` (``--set`` applies on top) unless
    ``--scenario`` or ``--config`` is given; everything else runs on those options (default:
    the ``climb`` scenario).

    Raises:
        UsageError: the SOURCE is none of the four kinds, or a run folder lacks its policy.
    """
    from proleg.world.episode import REFERENCE_CONTROLLERS

    if text in REFERENCE_CONTROLLERS:
        return Source(text, arguments.load_config_from(args), text)
    path = Path(text)
    if path.is_dir():
        _check_run_folder(path)
        policy = RunFolder(path).policy
        if not policy.is_file():
            raise UsageError(_NO_POLICY.format(path=path))
        return Source(str(policy), run_config(args, path), path.name)
    if path.is_file():
        return Source(str(path), arguments.load_config_from(args), path.stem)
    names = ", ".join(f"'{name}'" for name in REFERENCE_CONTROLLERS)
    raise UsageError(f"{text}: not a run folder, a policy file or one of {names}")


def _positive(name: str, value: float | None, high: float | None = None) -> None:
    if value is None:
        return
    if not math.isfinite(value):
        raise UsageError(f"{name} must be a finite number > 0, got {value}")
    if value <= 0:
        raise UsageError(f"{name} must be > 0, got {value}")
    if high is not None and value > high:
        raise UsageError(f"{name} must be <= {high}, got {value}")


def _steps(value: int | None) -> None:
    from proleg.config import MAX_STEPS

    arguments.check_range("--steps", value, 1, MAX_STEPS)  # as run and evaluate check it


#: The largest ``--width`` and ``--height`` of a rendered image.
MAX_PIXELS = 4096


#: The most stills of a ``render --frames`` strip (a larger PNG is no longer a figure).
MAX_STRIP_FRAMES = 100


def _make_folder(folder: Path, option: str) -> None:
    try:
        if folder.exists() and not folder.is_dir():
            raise FileExistsError(17, "a file is in the way")
        folder.mkdir(parents=True, exist_ok=True)
    except (OSError, ValueError) as error:  # ValueError: a NUL in the name
        reason = getattr(error, "strerror", None) or str(error)
        raise UsageError(f"{option} {folder}: cannot create the folder ({reason})") from None


# -- proleg plot --------------------------------------------------------------------------------
def cmd_plot(args: argparse.Namespace) -> int:
    """Fig. 6 for all runs; Figs. 8 and 3 and the path from the first run's final policy."""
    from proleg.shell import plots
    from proleg.world.episode import EpisodeRunner, make_feedback

    # every input is checked before the first file is written (into the run folder, by
    # default): a refused plot leaves it as it was
    arguments.refuse_empty_path("-o", args.output)
    _steps(args.steps)
    runs = [_check_run_folder(Path(run)) for run in args.runs]
    first = runs[0]
    policy = RunFolder(first).policy
    config = run_config(args, first)
    n_joints = config.robot.n_joints
    module = args.module
    if not 1 <= module <= n_joints:
        raise UsageError(f"--module must be a joint number 1..{n_joints}, got {module}")
    loaded = make_feedback(str(policy), n_joints, 1) if policy.is_file() else None
    arguments.note_policy_controller("plot", args.overrides, loaded is not None)
    for run in runs:
        plots.LearningCurve.read(run)  # refuses an unreadable metrics.csv
    for message in _incomparable(runs):
        print(f"proleg plot: warning: {message}", file=sys.stderr)
    out_dir = Path(args.output) if args.output else RunFolder(first).figures
    _make_folder(out_dir, "-o" if args.output else "figures folder")
    written = [plots.plot_learning_curves(runs, out_dir / "learning_curve.png")]
    sigma = plots.plot_exploration_std(runs, out_dir / "exploration_std.png")
    if sigma is not None:
        written.append(sigma)
    if loaded is None:  # a run still training: its training curves only
        print(
            f"{first}: no policy.json yet (the run is not finished): training curves only",
            file=sys.stderr,
        )
        print("\n".join(str(path) for path in written))
        return 0
    runner = EpisodeRunner(config, 1)
    feedback, trained_with = loaded
    control = runner.controller(feedback, trained_with)
    results, evaluation = runner.run(control, steps=args.steps, record=True)
    arguments.note_version_drift("plot", first)  # its episode's figures are computed anew
    print(f"policy: {_summary(results[0])}", file=sys.stderr)
    open_loop = runner.controller(make_feedback("open-loop", n_joints, 1)[0], trained_with)
    results, reference = runner.run(open_loop, steps=args.steps, record=True)
    print(f"open-loop: {_summary(results[0])}", file=sys.stderr)
    threshold_n = control.config.touch_threshold_n
    written.append(
        plots.plot_module_signals(evaluation, out_dir / f"module{module}.png", module=module)
    )
    written.append(
        plots.plot_sensor_filter(
            evaluation, out_dir / "sensor_filter.png", module=module, threshold_n=threshold_n
        )
    )
    if evaluation.has_imu:  # robot.imu = true: Fig. 3 for the inertial sensor too
        written.append(plots.plot_imu(evaluation, out_dir / "imu.png"))
    written.append(
        plots.plot_path(
            evaluation,
            config.terrain,
            out_dir / "path.png",
            compare=reference,
            label=f"policy of {first.name}",
            success_x_m=runner.success_x_m,
        )
    )
    for path in written:
        print(path)
    return 0


def _incomparable(runs: list[Path]) -> list[str]:
    """Why Fig. 6's mean over ``runs`` may mix things, one message each.

    A folder given twice, a seed in several folders, or configurations that differ in more
    than their seed and number of episodes.
    """
    from proleg.config import to_dict

    messages = []
    if len({run.resolve() for run in runs}) < len(runs):
        messages.append("a run folder is given twice: it counts as two seeds")
    configs = [RunFolder(run).read_config() for run in runs]
    seeds = [c.training.seed for c in configs]
    repeated = sorted({seed for seed in seeds if seeds.count(seed) > 1})
    if repeated and len({run.resolve() for run in runs}) == len(runs):
        messages.append(f"seed {', '.join(map(str, repeated))} appears in several run folders")

    def flat(config) -> dict[str, object]:
        tables = to_dict(config)
        tables["training"] = {
            k: v for k, v in tables["training"].items() if k not in ("seed", "episodes")
        }
        tables.pop("scenario", None)
        return {f"{t}.{k}": v for t, table in tables.items() for k, v in table.items()}

    base = flat(configs[0])
    for run, config in zip(runs[1:], configs[1:], strict=True):
        other = flat(config)
        keys = sorted(k for k in base if base[k] != other.get(k))
        if keys:
            shown = ", ".join(f"{k} {other[k]!r} (not {base[k]!r})" for k in keys[:3])
            more = f" and {len(keys) - 3} more" if len(keys) > 3 else ""
            messages.append(
                f"{run} differs from {runs[0]} in {shown}{more}: the mean and band of Fig. 6 "
                "mix two experiments"
            )
    return messages


def _summary(result: EpisodeResult) -> str:
    crossed = f"crossed at step {result.steps_to_cross}" if result.crossed else "did not cross"
    return f"{crossed}, reward {result.reward:.3f}, distance {result.distance_m:.3f} m"


# -- proleg render ------------------------------------------------------------------------------
def cmd_render(args: argparse.Namespace) -> int:
    """An MP4 of one episode, or with --frames a strip of stills (PNG) instead."""
    from proleg.shell import video

    arguments.refuse_empty_path("-o", args.output)
    _steps(args.steps)
    _positive("--fps", args.fps)
    _positive("--speedup", args.speedup)
    _positive("--width", args.width, MAX_PIXELS)
    _positive("--height", args.height, MAX_PIXELS)
    _positive("--frames", args.frames, MAX_STRIP_FRAMES)
    out = Path(args.output or ("strip.png" if args.frames is not None else "climb.mp4"))
    if args.frames is not None and out.suffix.lower() != ".png":
        raise UsageError(f"-o {out}: with --frames the output is a strip of stills, a .png")
    if args.frames is None and out.suffix.lower() != ".mp4":
        raise UsageError(f"-o {out}: the video is written as H.264 MP4, give a .mp4 file")
    arguments.check_output_file(out, make_folder=True)
    source = resolve_source(args.source, args)
    is_policy = Path(source.controller).is_file()
    arguments.note_policy_controller("render", args.overrides, is_policy)
    if args.frames is not None:
        total = source.config.episode.steps if args.steps is None else args.steps
        available = len(video.strip_steps(total, args.frames))
        if available < args.frames:
            print(
                f"proleg render: note: only {available} frames: the episode has {total} steps",
                file=sys.stderr,
            )
        rendered = video.render_strip(
            source.config,
            source.controller,
            out,
            n_frames=args.frames,
            steps=args.steps,
            width=args.width,
            height=args.height,
        )
    else:
        if args.width % 2 or args.height % 2:
            raise UsageError(
                f"H.264 needs an even width and height, got {args.width}x{args.height}"
            )
        rendered = video.render_video(
            source.config,
            source.controller,
            out,
            steps=args.steps,
            fps=args.fps,
            width=args.width,
            height=args.height,
            speedup=args.speedup,
        )
    speed = "" if args.frames is not None else f" ({rendered.frames_per_s:.1f} frames/s)"
    print(
        f"{source.name} on {source.config.scenario.name}: {_summary(rendered.result)}; "
        f"{rendered.n_frames} frames in {rendered.render_s:.1f} s{speed}",
        file=sys.stderr,
    )
    print(rendered.path)
    return 0


def _render_failed(error: Exception) -> int:
    print(f"proleg render: error: {error}", file=sys.stderr)
    return arguments.EXIT_FAILURE


def _cmd_render_checked(args: argparse.Namespace) -> int:
    from proleg.world.rendering import RenderingUnavailable

    try:
        return cmd_render(args)
    except RenderingUnavailable as error:
        return _render_failed(error)


# -- proleg view --------------------------------------------------------------------------------
def _start_glfw(source: str) -> None:
    """Start GLFW here, so that a display it cannot open is one line, not GLFW's own output.

    MuJoCo's viewer starts GLFW in its own thread, where a failure prints GLFW's warning and
    ends the process; started once here, GLFW stays up for the viewer.

    Args:
        source: what the user asked to view (named in the message's advice).

    Raises:
        UsageError: GLFW cannot start (no library, a display that does not answer).
    """
    try:
        import glfw
    except ImportError as error:
        raise UsageError(f"cannot open the viewer: {error}") from None
    display = os.environ.get("WAYLAND_DISPLAY") or os.environ.get("DISPLAY") or "?"
    saved = glfw.ERROR_REPORTING
    glfw.ERROR_REPORTING = "raise"
    try:
        started = glfw.init()
        reason = "GLFW could not start"
    except glfw.GLFWError as error:
        started = False
        reason = _glfw_reason(error)
    finally:
        glfw.ERROR_REPORTING = saved
    if not started:
        raise UsageError(
            f"cannot open the viewer on display {display}: {reason}; watch it in a browser "
            f"(proleg view {source} --web) or write a video (proleg render {source} -o climb.mp4)"
        )


def _glfw_reason(error: Exception) -> str:
    """GLFW's description out of ``GLFWError("(65550) b'X11: Failed to open display :99'")``."""
    text = str(error)
    match = re.search(r"b['\"](.*)['\"]\s*$", text)
    return match.group(1) if match else text


def cmd_view(args: argparse.Namespace) -> int:
    """MuJoCo's viewer, the controller stepping the robot in real time.

    The desktop viewer where a display exists; else, or with ``--web`` or ``--host``, MuJoCo
    Studio's web viewer (``proleg.shell.web_view``), on loopback unless ``--host``.
    """
    from proleg.world.rendering import has_display

    _steps(args.steps)
    if args.episode is not None or args.source.endswith(".npz"):
        return _view_replay(args)
    web = args.web or args.host is not None or not has_display()
    if args.port is not None and not web:
        raise UsageError("--port is for the web viewer; add --web")
    source = resolve_source(args.source, args)  # what to show first, then where
    if web:
        from proleg.shell import web_view

        web_view.check_port(
            "127.0.0.1" if args.host in (None, *web_view.LOOPBACK) else "0.0.0.0",
            web_view.DEFAULT_PORT if args.port is None else args.port,
        )
    else:
        _start_glfw(args.source)
    import mujoco

    from proleg.world.episode import EpisodeRunner, flat_speed, make_feedback
    from proleg.world.task import StepKernel

    config = source.config
    runner = EpisodeRunner(config, 1)
    sim = runner.simulation
    feedback, trained_with = make_feedback(
        source.controller, config.robot.n_joints, 1, robot=config.robot
    )
    arguments.note_policy_controller("view", args.overrides, trained_with is not None)
    control = runner.controller(feedback, trained_with)
    v0 = flat_speed(config.robot, config.physics, control.config, config.reward.flat_steps)
    total = config.episode.steps if args.steps is None else args.steps
    kernel = StepKernel(sim, control, runner.task(v0, total))  # the runner's own step
    kernel.reset()
    if web:
        from proleg.shell import web_view

        def done() -> None:
            result = kernel.results()[0]
            print(f"{source.name}: {_summary(result)} ({total} steps); Ctrl-C to quit")

        return web_view.serve(
            kernel=kernel,
            model=sim.model,
            source=lambda: sim.get_data(0),
            period_s=sim.control_step_s,
            total=total,
            host=args.host,
            port=web_view.DEFAULT_PORT if args.port is None else args.port,
            title=f"proleg view {source.name}",
            on_done=done,
        )
    import mujoco.viewer

    model, data = sim.model, sim.get_data(0)
    try:
        handle = mujoco.viewer.launch_passive(model, data)
    except RuntimeError as error:  # e.g. macOS outside ``mjpython``, or no usable display
        raise UsageError(f"cannot open the viewer: {error}") from None
    with handle as viewer:
        viewer.cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        viewer.cam.fixedcamid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "track")
        step, next_s = 0, time.perf_counter()
        while viewer.is_running() and step < total:
            kernel.step()
            with viewer.lock():  # show the world the kernel stepped
                mujoco.mj_copyData(data, model, sim.get_data(0))
            viewer.sync()
            step += 1
            next_s += sim.control_step_s
            time.sleep(max(0.0, next_s - time.perf_counter()))
        if viewer.is_running():
            result = kernel.results()[0]
            print(f"{source.name}: {_summary(result)} ({step} steps); close the window to quit")
        while viewer.is_running():
            time.sleep(0.05)
    return 0


def _view_replay(args: argparse.Namespace) -> int:
    """``proleg view FILE.npz`` or ``proleg view RUN --episode N``: a replay in the browser.

    A recording (``proleg run --record``) plays as it is; episode N of a run folder is run
    again from the run's seed, configuration and checkpoints (``resimulate_episode``),
    checked bit for bit against its row of metrics.csv, then played.
    """
    import tomllib

    from proleg.config import MAX_EPISODES, from_dict
    from proleg.formats.episode_recording import RecordingError, load_recording
    from proleg.learning.episode_replay import ReplayError, resimulate_episode
    from proleg.shell import web_view

    if args.steps is not None:
        raise UsageError("--steps is for a live episode; a replay plays the episode it holds")
    if args.scenario or args.config or args.overrides:
        raise UsageError(
            "a replay plays on the world it was recorded in; give no --scenario, --config or --set"
        )
    path = Path(args.source)
    port = web_view.DEFAULT_PORT if args.port is None else args.port
    web_view.check_port("127.0.0.1" if args.host in (None, *web_view.LOOPBACK) else "0.0.0.0", port)
    if args.episode is not None:
        if path.suffix == ".npz" or not path.is_dir():
            raise UsageError(f"--episode N is for a run folder; {path} is not one")
        _check_run_folder(path)
        arguments.check_range("--episode", args.episode, 1, MAX_EPISODES)
        try:
            result, recording = resimulate_episode(
                path, args.episode, note=lambda m: print(f"proleg view: {m}", file=sys.stderr)
            )
        except ReplayError as error:
            raise UsageError(str(error)) from None
        arguments.note_version_drift("view", path)
        title = f"proleg view {path.name} episode {args.episode}"
        print(f"{title}: {_summary(result)} (as metrics.csv logged it)", file=sys.stderr)
    else:
        try:
            recording = load_recording(path)
        except RecordingError as error:
            raise UsageError(str(error)) from None
        title = f"proleg view {path.name}"
    try:
        config = from_dict(tomllib.loads(recording.config_toml), f"{path} (its configuration)")
    except (tomllib.TOMLDecodeError, ValueError) as error:
        raise UsageError(f"{path}: its configuration does not read: {error}") from None
    return web_view.serve_replay(recording, config, host=args.host, port=port, title=title)


# -- registration -------------------------------------------------------------------------------
def register(sub: argparse._SubParsersAction) -> None:
    """Add ``plot``, ``render`` and ``view`` to the ``proleg`` sub-commands."""
    plot = sub.add_parser(
        "plot",
        help="write Fig. 6 (learning curves), Fig. 8, Fig. 3 and the path of trained runs",
        description="Fig. 6 from every RUN's metrics.csv; Fig. 8 (module4.png), Fig. 3 "
        "(sensor_filter.png), with robot.imu its IMU version (imu.png) and path.png "
        "(policy vs open loop) from one deterministic episode of the first RUN's "
        "policy.json on its config.toml (or --scenario).",
    )
    plot.add_argument("runs", nargs="+", metavar="RUN", help="run folders (seeds of one study)")
    plot.add_argument("-o", "--output", metavar="DIR", help="folder (default: RUN/figures)")
    plot.add_argument(
        "--steps", type=int, metavar="N", help="control steps of the evaluation episode"
    )
    plot.add_argument(
        "--module",
        type=int,
        default=4,
        metavar="J",
        help="joint/pad tracked in Figs. 8 and 3 (default 4)",
    )
    arguments.config_arguments(plot, "evaluate on this scenario instead of the run's own")
    plot.set_defaults(func=cmd_plot)

    render = sub.add_parser(
        "render",
        help="render an episode to MP4 (or, with --frames, a strip of stills as PNG)",
        description="One deterministic episode through the robot's tracking camera, "
        "offscreen (EGL or OSMesa where there is no display). With --frames N, a PNG strip of "
        "N stills (Fig. 7) is written instead of the video.",
    )
    render.add_argument("source", metavar=SOURCE_METAVAR, help="what controls the robot")
    render.add_argument("-o", "--output", metavar="FILE", help="climb.mp4 (or strip.png)")
    render.add_argument(
        "--frames",
        type=int,
        metavar="N",
        help=f"write a strip of N stills instead (PNG; N <= {MAX_STRIP_FRAMES}, and at most "
        "one still per step and the start)",
    )
    render.add_argument(
        "--steps", type=int, metavar="N", help="control steps (default: the scenario's)"
    )
    render.add_argument(
        "--fps", type=float, default=20.0, metavar="F", help="video frame rate (default 20)"
    )
    render.add_argument(
        "--speedup",
        type=float,
        default=1.0,
        metavar="S",
        help="times real time; a frame every round(speedup / (fps · control step)) steps",
    )
    render.add_argument(
        "--width", type=int, default=640, metavar="W", help=f"pixels, <= {MAX_PIXELS} (default 640)"
    )
    render.add_argument(
        "--height",
        type=int,
        default=480,
        metavar="H",
        help=f"pixels, <= {MAX_PIXELS} (default 480)",
    )
    arguments.config_arguments(render)
    render.set_defaults(func=_cmd_render_checked)

    view = sub.add_parser(
        "view",
        help="watch the controller in MuJoCo's interactive viewer (in a browser without a "
        "desktop, or with --web)",
        description="The controller steps the robot in real time: in MuJoCo's desktop viewer "
        "where a display exists, else (or with --web) in MuJoCo Studio's web viewer, served "
        "on this machine only (127.0.0.1) unless --host. From another machine: "
        "ssh -L 8000:localhost:8000 HOST, then open http://localhost:8000/.",
    )
    view.add_argument(
        "source",
        metavar=SOURCE_METAVAR + "|FILE.npz",
        help="what controls the robot, or a recording (proleg run --record FILE.npz) to replay",
    )
    view.add_argument(
        "--web", action="store_true", help="serve the browser viewer even where a desktop exists"
    )
    view.add_argument(
        "--port",
        type=int,
        metavar="PORT",
        help="web viewer port (default 8000)",
    )
    view.add_argument(
        "--host",
        metavar="ADDR",
        help="serve other machines too (every interface; ADDR is how they reach this one); "
        "there is no authentication: by default only this machine can connect",
    )
    view.add_argument(
        "--steps", type=int, metavar="N", help="control steps (default: the scenario's)"
    )
    view.add_argument(
        "--episode",
        type=int,
        metavar="N",
        help="replay episode N of the RUN (its metrics.csv's numbering), run again from the "
        "run's seed, configuration and checkpoints and checked bit for bit against its row; "
        "in the browser, with Studio's timeline to scrub and a panel of S, λ and eq. 10",
    )
    arguments.config_arguments(view)
    view.set_defaults(func=cmd_view)
