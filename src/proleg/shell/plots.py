"""The paper's figures from run folders and recordings (matplotlib, no display needed).

- :func:`plot_learning_curves`: Fig. 6, reward per episode for one run or several seeds;
- :func:`plot_module_signals`: Fig. 8, sensory input λ and output φ of one joint;
- :func:`plot_sensor_filter`: Fig. 3, raw force R, contact s and module state S of one pad;
- :func:`plot_imu`: Fig. 3 for the inertial sensor, each module's pitch from its raw and
  noisy accelerometer, the filtered pitch and the true pitch;
- :func:`plot_path`: the terrain and the centre-of-mass path of one or two controllers.

Every function draws on its own ``matplotlib.figure.Figure`` with the Agg canvas (pyplot and
its global state are never used), writes one PNG, creating its folder, and returns the path.
Joints and pads are numbered from 1, head first, as in the model (``joint_4``, ``pad_4``).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from proleg.formats.atomic_write import atomic_output
from proleg.learning.run_folder import RunFolder, read_metrics
from proleg.world.episode import Recording
from proleg.world.task import success_line_m
from proleg.world.terrain import TerrainConfig, height_m, total_length_m

#: Window of the moving average of Fig. 6, in episodes.
MOVING_AVERAGE_EPISODES = 20

#: Resolution of the written PNGs.
DPI = 120

#: Two-sided 97.5 % quantiles of Student's t for 1..30 degrees of freedom (95 % intervals).
_T_975 = (
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
    2.201, 2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086,
    2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
)  # fmt: skip

PathLike = str | os.PathLike[str]


# -- helpers ------------------------------------------------------------------------------------
def _figure(width_in: float, height_in: float) -> Figure:
    figure = Figure(figsize=(width_in, height_in), layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def _save(figure: Figure, out_png: PathLike) -> Path:
    path = Path(out_png)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(path) as temporary:  # an interrupted plot keeps the old figure
        figure.savefig(temporary, dpi=DPI)
    return path


def t_quantile_975(dof: int) -> float:
    """Student's t quantile for a two-sided 95 % interval with ``dof`` degrees of freedom.

    Exact to 3 decimals for 1-30 degrees of freedom (table), a Cornish-Fisher expansion
    (error < 1e-3) beyond.
    """
    if dof < 1:
        raise ValueError(f"degrees of freedom must be >= 1, got {dof}")
    if dof <= len(_T_975):
        return _T_975[dof - 1]
    z = 1.959964
    return z + (z**3 + z) / (4 * dof) + (5 * z**5 + 16 * z**3 + 3 * z) / (96 * dof**2)


def moving_average(values: np.ndarray, window: int = MOVING_AVERAGE_EPISODES) -> np.ndarray:
    """Trailing mean over the last ``window`` values (fewer at the start), same shape."""
    values = np.asarray(values, dtype=float)
    if window < 1:
        raise ValueError(f"window must be >= 1, got {window}")
    sums = np.cumsum(np.concatenate([[0.0], values]))
    index = np.arange(1, len(values) + 1)
    start = np.maximum(index - window, 0)
    return (sums[index] - sums[start]) / (index - start)


def _world(recording: Recording, world: int) -> int:
    batch = recording.com_m.shape[0]
    if not 0 <= world < batch:
        raise ValueError(f"world {world} is not in the recording's {batch} worlds")
    return world


def _index(number: int, count: int, what: str) -> int:
    if not 1 <= number <= count:
        raise ValueError(f"{what} {number} does not exist: the robot has {what}s 1..{count}")
    return number - 1


# -- Fig. 6 -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LearningCurve:
    """The per-episode rewards of one run folder.

    Attributes:
        label: how the run is named in legends ("seed 3", or the folder's name).
        episode: episode numbers, from 1.
        reward: eq. 10 reward of each episode.
        crossed: whether each episode crossed the terrain.
        scenario: the run's scenario name ("" if unknown).
        exploration_std: the mean σ of the Gaussian units in each episode (NaN in runs
            written before metrics.csv had the column).
    """

    label: str
    episode: np.ndarray
    reward: np.ndarray
    crossed: np.ndarray
    scenario: str = ""
    exploration_std: np.ndarray | None = None

    @classmethod
    def read(cls, run_dir: PathLike) -> LearningCurve:
        """Read ``metrics.csv`` (and the seed and scenario if present) of a run folder.

        Raises:
            ValueError: the folder has no ``metrics.csv``, or no finished episode.
        """
        run_dir = Path(run_dir)
        folder = RunFolder(run_dir)
        metrics = folder.metrics
        if not metrics.is_file():
            raise ValueError(f"{run_dir}: no metrics.csv (is this a proleg run folder?)")
        try:
            rows = read_metrics(metrics)
            episode = np.array([int(row["episode"]) for row in rows], dtype=int)
            reward = np.array([float(row["reward"]) for row in rows])
            crossed = np.array([row["crossed"] == "True" for row in rows], dtype=bool)
            std = np.array([float(row.get("exploration_std") or "nan") for row in rows])
        except (KeyError, TypeError, ValueError, csv.Error) as error:
            raise ValueError(f"{metrics}: unreadable metrics ({error})") from None
        if len(rows) == 0:
            raise ValueError(f"{metrics}: no finished episode yet")
        label, scenario = run_dir.name, ""
        try:
            label = f"seed {json.loads(folder.run_json.read_text())['seed']}"
        except (OSError, ValueError, KeyError, TypeError):
            pass
        try:
            config = tomllib.loads(folder.config.read_text())
            scenario = str(config.get("scenario", {}).get("name", ""))
        except (OSError, tomllib.TOMLDecodeError):
            pass
        return cls(label, episode, reward, crossed, scenario, std)


def plot_exploration_std(run_dirs: Sequence[PathLike], out_png: PathLike) -> Path | None:
    """The mean σ of each run's exploration per episode, when the learner adapts it.

    Args:
        run_dirs: run folders (each with ``metrics.csv``).
        out_png: the PNG to write.

    Returns:
        The path written, or None when no run's σ changed (nothing worth a figure).
    """
    curves = [LearningCurve.read(run_dir) for run_dir in run_dirs]
    varying = [
        c
        for c in curves
        if c.exploration_std is not None
        and np.isfinite(c.exploration_std).any()
        and np.nanmax(c.exploration_std) > np.nanmin(c.exploration_std)
    ]
    if not varying:
        return None
    figure = _figure(9.0, 3.6)
    axes = figure.add_subplot()
    for i, curve in enumerate(varying):
        color = f"C{(i + 1) % 10}" if len(varying) > 1 else "C0"
        axes.plot(curve.episode, curve.exploration_std, color=color, lw=1.0, label=curve.label)
        if curve.crossed.any():
            axes.plot(
                curve.episode[curve.crossed],
                curve.exploration_std[curve.crossed],
                "^",
                color=color,
                ms=3,
            )
    axes.set_xlabel("episode")
    axes.xaxis.set_major_locator(MaxNLocator(integer=True))
    axes.set_ylabel("mean σ of the weight perturbations")
    axes.set_title("exploration adapted by the reward (triangles: crossing episodes)")
    axes.grid(alpha=0.3)
    axes.legend(loc="upper right", fontsize="small", ncol=2)
    return _save(figure, out_png)


def plot_learning_curves(run_dirs: Sequence[PathLike], out_png: PathLike) -> Path:
    """Fig. 6: the reward of the episodic learning, for one run or several seeds.

    One run: the reward of every episode, its trailing moving average over
    ``MOVING_AVERAGE_EPISODES`` episodes (over all of them in a shorter run; the legend or
    title says which), a marker on each episode that crossed the terrain and, if any did, a
    dashed line at the least reward of a crossing episode (the paper's dashed line).

    Several runs: a thin moving-average line per seed (crossing episodes marked on it), their
    mean and a 95 % confidence band of that mean over seeds (Student's t interval,
    mean ± t(0.975, n-1) · sd / √n), drawn over the episodes that every run has finished;
    the dashed line is the least reward of any crossing episode of any run.

    Args:
        run_dirs: run folders (each with ``metrics.csv``).
        out_png: the PNG to write.

    Returns:
        The path written.

    Raises:
        ValueError: no run folder, or one without finished episodes.
    """
    if not run_dirs:
        raise ValueError("no run folder given")
    curves = [LearningCurve.read(run_dir) for run_dir in run_dirs]
    labels = [curve.label for curve in curves]
    if len(set(labels)) < len(labels):  # the same seed in several folders: name the folders
        curves = [
            dataclasses.replace(curve, label=f"{curve.label} ({Path(run_dir).name})")
            for curve, run_dir in zip(curves, run_dirs, strict=True)
        ]
    figure = _figure(9.0, 5.0)
    axes = figure.add_subplot()
    window = min(MOVING_AVERAGE_EPISODES, max(len(curve.episode) for curve in curves))
    if len(curves) == 1:
        title = _draw_one_run(axes, curves[0], window)
    else:
        title = _draw_seeds(axes, curves, window)
    crossing = [curve.reward[curve.crossed] for curve in curves if curve.crossed.any()]
    if crossing:
        least = float(min(r.min() for r in crossing))
        axes.axhline(
            least,
            color="k",
            ls="--",
            lw=1.0,
            label=f"least reward of a crossing episode: {least:.3f}",
        )
    scenarios = sorted({curve.scenario for curve in curves if curve.scenario})
    if scenarios:
        title += f", scenario {', '.join(scenarios)}"
    axes.set_title(f"Fig. 6: {title}")
    axes.set_xlabel("episode")
    axes.xaxis.set_major_locator(MaxNLocator(integer=True))
    axes.set_ylabel("reward (eq. 10)")
    axes.grid(alpha=0.3)
    axes.legend(loc="best", fontsize="small")
    return _save(figure, out_png)


def _draw_one_run(axes, curve: LearningCurve, window: int) -> str:
    """Fig. 6 of one run: every episode, the moving average, the crossings; the title."""
    axes.plot(curve.episode, curve.reward, color="0.6", lw=0.8, label="reward per episode")
    axes.plot(
        curve.episode,
        moving_average(curve.reward, window),
        color="C0",
        lw=2.0,
        label=f"moving average ({window} episodes)",
    )
    if curve.crossed.any():
        axes.plot(
            curve.episode[curve.crossed],
            curve.reward[curve.crossed],
            "^",
            color="C2",
            ms=4,
            label=f"crossed the terrain ({int(curve.crossed.sum())} episodes)",
        )
    return f"reward of the episodic learning ({curve.label})"


def _draw_seeds(axes, curves: Sequence[LearningCurve], window: int) -> str:
    """Fig. 6 of several seeds: each one's moving average, their mean and 95 % band."""
    n_common = min(len(curve.episode) for curve in curves)
    averages = []
    for i, curve in enumerate(curves):
        average = moving_average(curve.reward, window)
        averages.append(average[:n_common])
        color = f"C{(i + 1) % 10}"
        axes.plot(curve.episode, average, color=color, lw=0.8, alpha=0.7, label=curve.label)
        if curve.crossed.any():
            axes.plot(curve.episode[curve.crossed], average[curve.crossed], "^", color=color, ms=3)
    stacked = np.stack(averages)
    n = stacked.shape[0]
    mean = stacked.mean(axis=0)
    half = t_quantile_975(n - 1) * stacked.std(axis=0, ddof=1) / math.sqrt(n)
    episodes = curves[0].episode[:n_common]
    axes.fill_between(
        episodes,
        mean - half,
        mean + half,
        color="C0",
        alpha=0.25,
        lw=0,
        label="95 % CI of the mean (t)",
    )
    axes.plot(episodes, mean, color="C0", lw=2.2, label=f"mean of {n} seeds")
    if any(curve.crossed.any() for curve in curves):
        axes.plot([], [], "^", color="0.3", ms=3, label="crossing episodes")
    return f"reward of the episodic learning: {n} seeds, moving average ({window} episodes)"


def plot_cell_comparison(
    cells: dict[str, Sequence[PathLike]], out_png: PathLike, window: int = 20
) -> Path:
    """All cells' learning curves in one figure: against episodes, and against wall time.

    Per cell: the mean over its seeds of each seed's trailing moving average (``window``
    episodes) with a 95 % confidence band of that mean (Student's t; a cell of one seed
    has no band), over the episodes every seed of the cell has finished. On the right the
    same curves against the cumulative wall time of training (the median over the cell's
    seeds of the sum of ``wall_s`` up to each episode), so a learner that is faster per
    episode (population batches) shows it.

    Args:
        cells: cell name -> its run folders.
        out_png: the PNG to write.
        window: the moving average's length in episodes.

    Raises:
        ValueError: no cell, or a run folder without finished episodes.
    """
    if not cells:
        raise ValueError("no cell given")
    figure = _figure(13.0, 5.0)
    by_episode, by_time = figure.subplots(1, 2, sharey=True)
    for i, (name, run_dirs) in enumerate(cells.items()):
        curves = [LearningCurve.read(run_dir) for run_dir in run_dirs]
        walls = [_cumulative_wall_s(run_dir) for run_dir in run_dirs]
        n_common = min(len(curve.episode) for curve in curves)
        stacked = np.stack([moving_average(c.reward, window)[:n_common] for c in curves])
        mean = stacked.mean(axis=0)
        n = stacked.shape[0]
        half = (
            t_quantile_975(n - 1) * stacked.std(axis=0, ddof=1) / math.sqrt(n)
            if n > 1
            else np.zeros_like(mean)
        )
        episodes = curves[0].episode[:n_common]
        minutes = np.median(np.stack([w[:n_common] for w in walls]), axis=0) / 60.0
        color = f"C{i % 10}"
        for axes, x in ((by_episode, episodes), (by_time, minutes)):
            axes.fill_between(x, mean - half, mean + half, color=color, alpha=0.2, lw=0)
            seeds = "1 seed" if n == 1 else f"{n} seeds"
            axes.plot(x, mean, color=color, lw=1.8, label=f"{name} ({seeds})")
    by_episode.set_xlabel("episode (every simulated episode counts)")
    by_episode.xaxis.set_major_locator(MaxNLocator(integer=True))
    by_time.set_xlabel("wall time of training (minutes, median over seeds)")
    by_episode.set_ylabel(f"reward (eq. 10), moving average over {window} episodes")
    for axes in (by_episode, by_time):
        axes.grid(alpha=0.3)
    by_episode.legend(loc="best", fontsize="small")
    figure.suptitle("The cells side by side: mean over seeds and its 95 % CI")
    return _save(figure, out_png)


def _cumulative_wall_s(run_dir: PathLike) -> np.ndarray:
    """The wall time of training up to each episode of a run (s), from ``metrics.csv``."""
    rows = RunFolder(run_dir).read_metrics()
    return np.cumsum([float(row.get("wall_s") or 0.0) for row in rows])


# -- Fig. 8 -------------------------------------------------------------------------------------
def plot_module_signals(
    recording: Recording, out_png: PathLike, module: int = 4, world: int = 0
) -> Path:
    """Fig. 8: (a) the sensory input λ of one joint, (b) its output φ and measured angle.

    Args:
        recording: an episode's recording.
        out_png: the PNG to write.
        module: the joint, from 1 at the head (the paper tracks module 4).
        world: which of the recording's worlds.

    Returns:
        The path written.
    """
    b = _world(recording, world)
    j = _index(module, recording.target_rad.shape[2], "joint")
    steps = np.arange(1, len(recording.time_s) + 1)
    figure = _figure(9.0, 6.0)
    top, bottom = figure.subplots(2, 1, sharex=True)
    top.plot(steps, recording.sensory_input[b, :, j], color="C0", lw=0.9)
    top.set_ylim(-1.1, 1.1)
    top.set_ylabel(f"sensory input λ{module}")
    top.set_title(f"(a) sensory input of joint {module}")
    top.grid(alpha=0.3)
    bottom.plot(
        steps, np.degrees(recording.target_rad[b, :, j]), color="C1", lw=0.9, label="output φ"
    )
    bottom.plot(
        steps,
        np.degrees(recording.joint_angle_rad[b, :, j]),
        color="C2",
        lw=0.9,
        alpha=0.8,
        label="measured angle",
    )
    bottom.plot(
        steps, np.degrees(recording.offset_rad[b, :, j]), color="k", lw=1.0, ls="--", label="Ω"
    )
    bottom.set_ylabel(f"angle of joint {module} (°)")
    bottom.set_xlabel(f"control step ({recording.time_s[0]:.3g} s each)")
    bottom.set_title(f"(b) output of joint {module}")
    bottom.grid(alpha=0.3)
    # below the panels: inside, any corner covers the oscillating curves somewhere
    figure.legend(
        *bottom.get_legend_handles_labels(), loc="outside lower center", ncol=3, fontsize="small"
    )
    figure.suptitle(f"Fig. 8: tracked data of module {module}")
    return _save(figure, out_png)


# -- Fig. 3 -------------------------------------------------------------------------------------
def plot_sensor_filter(
    recording: Recording,
    out_png: PathLike,
    module: int = 4,
    world: int = 0,
    threshold_n: float | None = None,
) -> Path:
    """Fig. 3: raw pad force R, instantaneous contact s (eq. 2), module state S (eq. 3).

    Args:
        recording: an episode's recording.
        out_png: the PNG to write.
        module: the pad, from 1 at the head.
        world: which of the recording's worlds.
        threshold_n: Θ of eq. 2, drawn on the force panel if given.

    Returns:
        The path written.
    """
    b = _world(recording, world)
    i = _index(module, recording.force_n.shape[2], "pad")
    steps = np.arange(1, len(recording.time_s) + 1)
    figure = _figure(9.0, 6.5)
    force, contact, state = figure.subplots(3, 1, sharex=True)
    force.plot(steps, recording.force_n[b, :, i], color="C0", lw=0.8)
    if threshold_n is not None:
        force.axhline(threshold_n, color="k", ls="--", lw=0.9, label=f"Θ = {threshold_n:g} N")
        force.legend(loc="upper right", fontsize="small")
    force.set_ylabel("force R (N)")
    force.set_title(f"(a) raw touch data of pad {module}")
    contact.step(steps, recording.contact[b, :, i], where="post", color="C1", lw=0.8)
    contact.set_ylabel("contact s")
    contact.set_title("instantaneous contact s (eq. 2)")
    state.step(steps, recording.module_state[b, :, i], where="post", color="C2", lw=1.2)
    state.set_ylabel("module state S")
    state.set_title("(b) module state S (eq. 3): 1 periodic touch, 0 loss of touch")
    state.set_xlabel(f"control step ({recording.time_s[0]:.3g} s each)")
    for axes in (contact, state):
        axes.set_ylim(-0.1, 1.1)
        axes.set_yticks([0, 1])
    for axes in (force, contact, state):
        axes.grid(alpha=0.3)
    figure.suptitle(f"Fig. 3: sensor data processing, pad {module}")
    return _save(figure, out_png)


# -- Fig. 3 for the IMU ------------------------------------------------------------------------
def plot_imu(
    recording: Recording,
    out_png: PathLike,
    world: int = 0,
    window: tuple[int, int] | None = None,
) -> Path:
    """Fig. 3 for the inertial sensor: per module, raw, noisy and filtered pitch, and the truth.

    One panel per module, head first: θ_a of the noise-free accelerometer ("raw"), θ_a of
    the noisy one ("noisy", noise and bias added), the complementary filter's θ
    ("filtered", ``proleg.control.imu``) and the segment's true pitch, in degrees, with the
    filter's RMS error in each panel's title.

    Args:
        recording: an episode's recording with the IMU (``robot.imu = true``).
        out_png: the PNG to write.
        world: which of the recording's worlds.
        window: draw control steps ``start + 1 .. stop`` only (0-based ``(start, stop)``
            of the recording's steps); None: all.

    Returns:
        The path written.

    Raises:
        ValueError: the recording has no IMU data.
    """
    if not recording.has_imu:
        raise ValueError("the recording has no IMU data (robot.imu = false)")
    assert recording.pitch_rad is not None and recording.segment_pitch_rad is not None
    assert recording.accel_pitch_raw_rad is not None and recording.accel_pitch_rad is not None
    b = _world(recording, world)
    n_modules = recording.pitch_rad.shape[2]
    start, stop = window if window is not None else (0, len(recording.time_s))
    if not 0 <= start < stop <= len(recording.time_s):
        raise ValueError(f"window {window} is not within the {len(recording.time_s)} steps")
    steps = np.arange(start + 1, stop + 1)
    figure = _figure(9.0, 1.3 * n_modules + 1.2)
    panels = figure.subplots(n_modules, 1, sharex=True, squeeze=False)[:, 0]
    for i, axes in enumerate(panels):
        true = np.degrees(recording.segment_pitch_rad[b, start:stop, i])
        filtered = np.degrees(recording.pitch_rad[b, start:stop, i])
        raw = np.degrees(recording.accel_pitch_raw_rad[b, start:stop, i])
        noisy = np.degrees(recording.accel_pitch_rad[b, start:stop, i])
        axes.plot(steps, noisy, color="C1", lw=0.6, alpha=0.7, label="noisy accelerometer")
        axes.plot(steps, raw, color="0.35", lw=0.5, label="raw accelerometer")
        axes.plot(steps, filtered, color="C0", lw=1.0, label="filtered θ")
        axes.plot(steps, true, color="k", ls="--", lw=0.9, label="true pitch")
        rms = float(np.sqrt(np.mean((filtered - true) ** 2)))
        axes.set_title(f"module {i + 1}: filtered - true RMS {rms:.2f}°", fontsize="small")
        axes.set_ylabel("pitch (°)")
        low, high = np.min(true), np.max(true)
        margin = max(10.0, 0.3 * (high - low))
        axes.set_ylim(low - margin, high + margin)  # the accelerometer's jolts go beyond
        axes.grid(alpha=0.3)
    panels[-1].set_xlabel(f"control step ({recording.time_s[0]:.3g} s each)")
    figure.legend(
        *panels[0].get_legend_handles_labels(), loc="outside lower center", ncol=4,
        fontsize="small",
    )  # fmt: skip
    figure.suptitle("Fig. 3 for the IMU: accelerometer pitch, complementary filter, truth")
    return _save(figure, out_png)


# -- path on the terrain ------------------------------------------------------------------------
def plot_path(
    recording: Recording,
    terrain_config: TerrainConfig,
    out_png: PathLike,
    compare: Recording | None = None,
    label: str = "policy",
    compare_label: str = "open-loop",
    success_x_m: float | None = None,
    world: int = 0,
) -> Path:
    """The terrain profile with the centre-of-mass path, and the tail's progress over time.

    Top: z(x) of the terrain and the x-z path of the centre of mass of ``recording`` (and of
    ``compare``), the success line as a vertical line. Bottom: the tail's x over time, the
    success line as a horizontal line; crossing is the tail passing it.

    Args:
        recording: the episode to show.
        terrain_config: the terrain it ran on.
        out_png: the PNG to write.
        compare: another controller's episode on the same terrain, or None.
        label: legend name of ``recording``.
        compare_label: legend name of ``compare``.
        success_x_m: the success line (default: the end of the obstacles).
        world: which world of each recording.

    Returns:
        The path written.
    """
    success = success_line_m(-1.0 if success_x_m is None else success_x_m, terrain_config)
    episodes = [(recording, label, "C0")]
    if compare is not None:
        episodes.append((compare, compare_label, "C3"))
    x_max = max(float(r.com_m[_world(r, world), :, 0].max()) for r, _, _ in episodes)
    x_min = min(float(r.segment_pos_m[world, :, -1, 0].min()) for r, _, _ in episodes)
    x_ground = np.linspace(
        min(x_min - 0.2, 0.0), max(x_max + 0.3, total_length_m(terrain_config)), 800
    )
    z_ground = height_m(terrain_config, x_ground)
    figure = _figure(10.0, 6.5)
    top, bottom = figure.subplots(2, 1, height_ratios=[3, 2])
    top.fill_between(x_ground, z_ground.min() - 0.05, z_ground, color="0.85", lw=0)
    top.plot(x_ground, z_ground, color="0.35", lw=1.2, label="terrain")
    for rec, name, color in episodes:
        com = rec.com_m[world]
        top.plot(com[:, 0], com[:, 2], color=color, lw=1.4, label=f"centre of mass, {name}")
        top.plot(com[-1, 0], com[-1, 2], "o", color=color, ms=5)
        tail_x = rec.segment_pos_m[world, :, -1, 0]
        step = int(rec.crossed_at[world])  # the Task's crossing rule, not a copy of it
        when = f", crossed at {rec.time_s[step - 1]:.1f} s" if step > 0 else ", not crossed"
        bottom.plot(rec.time_s, tail_x, color=color, lw=1.4, label=f"tail, {name}{when}")
    top.axvline(success, color="C2", ls="--", lw=1.0, label=f"success line x = {success:.2f} m")
    top.set_xlabel("x (m)")
    top.set_ylabel("z (m)")
    top.set_xlim(x_ground[0], x_ground[-1])
    top.set_title(f"terrain ({terrain_config.kind}) and centre-of-mass path")
    top.legend(loc="upper left", fontsize="small")
    bottom.axhline(success, color="C2", ls="--", lw=1.0, label="success line")
    bottom.set_xlabel("time (s)")
    bottom.set_ylabel("tail x (m)")
    bottom.set_title("progress: the episode crosses when the tail passes the success line")
    bottom.legend(loc="upper left", fontsize="small")
    for axes in (top, bottom):
        axes.grid(alpha=0.3)
    return _save(figure, out_png)
