"""Videos and still strips of one episode, rendered offscreen through the ``track`` camera.

The GL backend is chosen by ``proleg.world.rendering`` (EGL or OSMesa when there is no
display).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from proleg.config import Config
from proleg.formats.atomic_write import atomic_output
from proleg.world.episode import EpisodeRunner, make_feedback
from proleg.world.rendering import make_renderer
from proleg.world.reward import EpisodeResult

#: Frame rate of a real-time video with one frame per 0.05 s control step.
DEFAULT_FPS = 20.0

#: Camera the frames are rendered through (it follows the centre of mass).
CAMERA = "track"


# -- one episode, with frames -------------------------------------------------------------------
@dataclass(frozen=True)
class Frame:
    """One rendered image of the episode.

    Attributes:
        step: control steps done when it was taken (0: the initial pose).
        time_s: simulated time at that moment.
        com_x_m: x of the centre of mass.
        pixels: RGB image, (height, width, 3) uint8.
    """

    step: int
    time_s: float
    com_x_m: float
    pixels: np.ndarray


@dataclass(frozen=True)
class RenderedEpisode:
    """What a render wrote.

    Attributes:
        path: the file written.
        n_frames: frames rendered.
        render_s: wall time of the episode with its rendering (and encoding).
        result: the episode's eq. 10 reward and terms.
    """

    path: Path
    n_frames: int
    render_s: float
    result: EpisodeResult

    @property
    def frames_per_s(self) -> float:
        """Frames rendered per second of wall time (simulation and encoding included)."""
        return self.n_frames / self.render_s if self.render_s > 0 else float("nan")


def _episode_frames(
    config: Config,
    controller: str | os.PathLike[str],
    steps: int | None,
    capture: Callable[[int], bool],
    on_frame: Callable[[Frame], None],
    width: int,
    height: int,
    progress: bool,
    description: str,
) -> EpisodeResult:
    """Run one deterministic episode (B = 1); render a frame after each step ``capture`` picks.

    ``capture(0)`` asks for the initial pose, ``capture(t)`` for the pose after t steps.
    """
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    if width < 16 or height < 16:
        raise ValueError(f"the image must be at least 16 x 16 pixels, got {width} x {height}")
    runner = EpisodeRunner(config, 1)
    n_joints = config.robot.n_joints
    feedback, trained_with = make_feedback(
        str(controller),
        n_joints,
        1,
        robot=config.robot,
        gravity_m_per_s2=config.physics.gravity_m_per_s2,
    )
    control = runner.controller(feedback, trained_with)
    total = config.episode.steps if steps is None else int(steps)
    if total < 1:
        raise ValueError(f"steps must be >= 1, got {total}")
    sim = runner.simulation
    renderer = make_renderer(sim.model, width, height)
    camera = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_CAMERA, CAMERA)
    if camera < 0:
        renderer.close()
        raise ValueError(f"the model has no camera named {CAMERA!r}")
    columns = (
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("steps"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
    )
    bar = Progress(*columns, console=Console(stderr=True), disable=not progress, transient=False)

    def take(step: int) -> None:
        data = sim.get_data(0)
        renderer.update_scene(data, camera=camera)
        com_x = float(data.subtree_com[sim.index.root_body_id, 0])
        on_frame(Frame(step, step * sim.control_step_s, com_x, renderer.render().copy()))

    try:
        with bar:
            task = bar.add_task(description, total=total)
            sim.reset()
            if capture(0):
                take(0)

            def after_step(_last: object, _active: object) -> None:
                done = sim.step_count
                if capture(done):
                    take(done)
                bar.advance(task)

            results, _ = runner.run(control, steps=total, on_step=after_step)
    finally:
        renderer.close()
    return results[0]


def frame_interval(fps: float, speedup: float, control_step_s: float) -> int:
    """Control steps between frames so that ``fps`` frames play ``speedup`` x real time."""
    if fps <= 0 or speedup <= 0:
        raise ValueError(f"fps and speedup must be > 0, got {fps} and {speedup}")
    return max(1, round(speedup / (fps * control_step_s)))


def render_video(
    config: Config,
    controller_name_or_policy: str | os.PathLike[str],
    out_mp4: str | os.PathLike[str],
    steps: int | None = None,
    fps: float = DEFAULT_FPS,
    width: int = 640,
    height: int = 480,
    frames: int | None = None,
    speedup: float = 1.0,
    progress: bool = True,
) -> RenderedEpisode:
    """Render one episode to an H.264 MP4 through the ``track`` camera.

    A frame is taken every k control steps, k chosen so that the video plays at ``speedup``
    times real time at ``fps`` (0.05 s control steps, 20 fps, speed-up 1: every step). With
    ``frames``, k is instead chosen to spread about that many frames over the episode.

    Args:
        config: the scenario and robot.
        controller_name_or_policy: "open-loop", "reflex" or a policy file (deterministic).
        out_mp4: the video file to write.
        steps: control steps (default: the scenario's).
        fps: frame rate of the video.
        width: image width in pixels (even).
        height: image height in pixels (even).
        frames: about how many frames to render, instead of the real-time rule.
        speedup: how many times faster than real time the video plays.
        progress: show a progress bar (on standard error).

    Returns:
        The file, frame count, wall time and the episode's result.

    Raises:
        RenderingUnavailable: no offscreen OpenGL.
        ValueError: a bad size, frame rate or controller.
    """
    import imageio.v2 as imageio

    if width % 2 or height % 2:
        raise ValueError(f"H.264 needs an even width and height, got {width} x {height}")
    total = config.episode.steps if steps is None else int(steps)
    if frames is not None:
        if frames < 1:
            raise ValueError(f"frames must be >= 1, got {frames}")
        every = max(1, total // frames)
    else:
        every = frame_interval(fps, speedup, config.physics.control_step_s)
    out = Path(out_mp4)
    out.parent.mkdir(parents=True, exist_ok=True)
    count = 0
    start = time.perf_counter()
    with atomic_output(out) as temporary:  # an interrupted render keeps the old video
        writer = imageio.get_writer(
            temporary, fps=fps, codec="libx264", macro_block_size=2, ffmpeg_log_level="error"
        )
        try:

            def write(frame: Frame) -> None:
                nonlocal count
                writer.append_data(frame.pixels)
                count += 1

            result = _episode_frames(
                config,
                controller_name_or_policy,
                total,
                lambda step: step % every == 0 and (frames is None or step // every < frames),
                write,
                width,
                height,
                progress,
                f"rendering {out.name}",
            )
        finally:
            writer.close()
    return RenderedEpisode(out, count, time.perf_counter() - start, result)


def strip_steps(total_steps: int, n_frames: int) -> list[int]:
    """``n_frames`` control-step counts spread evenly from 0 (start) to ``total_steps``."""
    if n_frames < 1:
        raise ValueError(f"frames must be >= 1, got {n_frames}")
    if n_frames == 1:
        return [total_steps]
    return sorted({round(i * total_steps / (n_frames - 1)) for i in range(n_frames)})


def render_strip(
    config: Config,
    controller_name_or_policy: str | os.PathLike[str],
    out_png: str | os.PathLike[str],
    n_frames: int = 6,
    steps: int | None = None,
    width: int = 640,
    height: int = 480,
    columns: int = 3,
    progress: bool = True,
) -> RenderedEpisode:
    """Fig. 7: ``n_frames`` stills of one episode, evenly spaced from start to end, one PNG.

    Each still is labelled with its time and the centre of mass's x; they read left to
    right, then top to bottom.

    Args:
        config: the scenario and robot.
        controller_name_or_policy: "open-loop", "reflex" or a policy file (deterministic).
        out_png: the PNG to write.
        n_frames: number of stills.
        steps: control steps of the episode (default: the scenario's).
        width: width of each still in pixels.
        height: height of each still in pixels.
        columns: stills per row.
        progress: show a progress bar (on standard error).

    Returns:
        The file, frame count, wall time and the episode's result.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    total = config.episode.steps if steps is None else int(steps)
    wanted = set(strip_steps(total, n_frames))
    stills: list[Frame] = []
    start = time.perf_counter()
    result = _episode_frames(
        config,
        controller_name_or_policy,
        total,
        wanted.__contains__,
        stills.append,
        width,
        height,
        progress,
        f"rendering {Path(out_png).name}",
    )
    n_cols = max(1, min(columns, len(stills)))
    n_rows = -(-len(stills) // n_cols)
    panel_in = 3.2
    figure = Figure(
        figsize=(panel_in * n_cols, panel_in * height / width * n_rows + 0.9), layout="constrained"
    )
    FigureCanvasAgg(figure)
    axes = figure.subplots(n_rows, n_cols, squeeze=False)
    for ax in axes.flat:
        ax.set_axis_off()
    for k, (ax, frame) in enumerate(zip(axes.flat, stills, strict=False)):
        ax.imshow(frame.pixels)
        ax.set_title(
            f"({k + 1}) t = {frame.time_s:.1f} s, x = {frame.com_x_m:.2f} m", fontsize="small"
        )
    name = Path(str(controller_name_or_policy)).stem
    crossed = f"crossed at step {result.steps_to_cross}" if result.crossed else "did not cross"
    figure.suptitle(
        f"Fig. 7: scenes of the locomotion, {name} on {config.scenario.name} ({crossed}); "
        "x: centre of mass"
    )
    out = Path(out_png)
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(out) as temporary:
        figure.savefig(temporary, dpi=110)
    return RenderedEpisode(out, len(stills), time.perf_counter() - start, result)
