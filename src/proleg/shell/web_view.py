"""``proleg view --web``: the controller stepping the robot in MuJoCo Studio's web viewer.

MuJoCo Studio (``mujoco.studio``, MuJoCo >= 4.2) serves the scene to a browser over one
HTTP/WebSocket port, with no desktop needed. proleg binds loopback only unless ``--host``
asks otherwise (Studio's own default is every interface); a remote user forwards the port
(``ssh -L 8000:localhost:8000 host``).

The physics is proleg's, not Studio's: a sim-side plugin replaces Studio's ``StepControl``
and runs one ``StepKernel`` step (the episode runner's own control step) per control period
of wall-clock time, so the browser shows exactly what ``proleg run`` computes. The browser's
pause, single step and reset drive the kernel.

No ``from __future__ import annotations`` here: Studio reads each handler's event type from
its annotation, which must be a class, not a string, where the handler is defined.
"""

import contextlib
import errno
import socket
import threading
import time
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING

from proleg.shell.arguments import UsageError

if TYPE_CHECKING:
    import mujoco
    import numpy as np

    from proleg.config import Config
    from proleg.formats.episode_recording import EpisodeRecording
    from proleg.world.task import StepKernel

#: The port ``proleg view --web`` serves on unless ``--port`` says otherwise.
DEFAULT_PORT = 8000

#: Addresses that mean "this machine only".
LOOPBACK = ("127.0.0.1", "localhost", "::1")


def check_port(host: str, port: int) -> None:
    """Refuse a port that another process holds, before Studio tries to bind it.

    Args:
        host: the address to bind (``127.0.0.1`` for loopback, else every interface).
        port: the TCP port.

    Raises:
        UsageError: the port is out of range or in use.
    """
    if not 1 <= port <= 65535:
        raise UsageError(f"--port must be in 1..65535, got {port}")
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as Studio binds
        try:
            probe.bind((host, port))
        except OSError as error:
            if error.errno == errno.EADDRINUSE:
                raise UsageError(
                    f"port {port} is in use on {host}; choose another with --port"
                ) from None
            raise UsageError(f"cannot serve on {host}:{port}: {error.strerror or error}") from None


@contextlib.contextmanager
def _quiet_banner() -> Iterator[None]:
    """Studio's multi-line URL banner replaced by proleg's own line while the viewer starts."""
    from mujoco.studio import web_viewer

    saved = web_viewer._print_url_banner  # noqa: SLF001  (no public switch for it)
    web_viewer._print_url_banner = lambda host, port: None  # noqa: SLF001
    try:
        yield
    finally:
        web_viewer._print_url_banner = saved  # noqa: SLF001


def _kernel_plugin(
    kernel: "StepKernel",
    model: "mujoco.MjModel",
    source: Callable[[], "mujoco.MjData"],
    period_s: float,
    total: int,
) -> object:
    """A Studio sim plugin that steps ``kernel`` in real time and shows its world.

    Args:
        kernel: the episode's step kernel (reset already).
        model: the model the viewer shows.
        source: returns the kernel's world-0 state (a fresh ``MjData``) after a step.
        period_s: one control step in seconds (the real-time pace).
        total: control steps of one episode; stepping stops there until a reset.
    """
    import mujoco
    from mujoco.studio import messages, plugin, sim

    class KernelStep(plugin.SimPlugin):
        """Steps proleg's kernel instead of ``mj_step``; pause, single step and reset."""

        def __init__(self) -> None:
            self.steps = 0
            self.paused = False
            self.single = False
            self.next_s = time.perf_counter()

        @messages.handler(priority=messages.Priority.INTERNAL)
        def _on_pause(self, event: messages.RequestPauseEvent) -> bool:
            self.paused = event.pause_state != sim.PauseState.UNPAUSED
            self.next_s = time.perf_counter()
            return True

        @messages.handler(priority=messages.Priority.INTERNAL)
        def _on_step_control(self, event: messages.StepControlSnapshot) -> bool:
            self.paused = event.pause_state != sim.PauseState.UNPAUSED
            self.next_s = time.perf_counter()
            return True

        @messages.handler(priority=messages.Priority.INTERNAL)
        def _on_single_step(self, _: messages.SingleStepEvent) -> bool:
            self.single = True
            return True

        @messages.handler(priority=messages.Priority.INTERNAL)
        def _on_reset(self, _: messages.ResetEvent) -> None:
            kernel.reset()
            self.steps = 0
            self.next_s = time.perf_counter()
            if self.handle.data is not None:  # the handle reset it first; show the kernel's
                mujoco.mj_copyData(self.handle.data, model, source())

        @messages.handler(priority=messages.Priority.INTERNAL)
        def _on_step(self, event: messages.StepEvent) -> None:
            now = time.perf_counter()
            due = self.single or (not self.paused and now >= self.next_s)
            if due and self.steps < total:
                kernel.step()
                self.steps += 1
                self.single = False
                self.next_s = max(self.next_s + period_s, now - period_s)
                mujoco.mj_copyData(event.data, model, source())
            time.sleep(0.001)  # Studio's pacing rule: yield to the viewer threads

    return KernelStep()


def _bound_plugin(bound: threading.Event) -> object:
    """A Studio viewer plugin that sets ``bound`` once the viewer listens on its port.

    Studio binds and listens before it dispatches ``ViewerInitEvent``, in its own thread.
    """
    from mujoco.studio import messages, plugin, viewer_protocol

    class Bound(plugin.ViewerPlugin):
        @messages.handler
        def _on_init(self, _: viewer_protocol.ViewerInitEvent) -> None:
            bound.set()

    return Bound()


def _studio() -> None:
    """Refuse, in one line, a MuJoCo without Studio."""
    try:
        import mujoco.studio.launch_web  # noqa: F401
    except ImportError as error:
        raise UsageError(f"the web viewer needs MuJoCo Studio (mujoco >= 4.2): {error}") from None


def _launch(
    *,
    model: "mujoco.MjModel",
    data: "mujoco.MjData",
    plugins: list[object],
    host: str | None,
    port: int,
    title: str,
    tick: Callable[[], None] | None = None,
    batch: object | None = None,
    sync_period_s: float = 0.0,
    stop: threading.Event | None = None,
    ready: threading.Event | None = None,
) -> None:
    """Studio's web viewer on ``port`` with ``plugins``, until the viewer ends or Ctrl-C.

    Prints the URL in one line once the viewer listens, then calls ``handle.sync()`` (and
    ``tick``) until the viewer ends or ``stop`` is set; with ``sync_period_s`` at most that
    often (between syncs the thread sleeps). ``ready`` is set once the URL is printed.
    """
    import mujoco
    from mujoco.studio import app as studio_app
    from mujoco.studio import launch_web, viewer_protocol

    private = host is None or host in LOOPBACK
    bind = "127.0.0.1" if private else "::"
    check_port("127.0.0.1" if private else "0.0.0.0", port)
    config = viewer_protocol.ViewerConfig(
        gfx="web", http_port=port, private=private, title=title, max_spectators=32
    )
    camera = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "track")
    if camera >= 0:  # Studio opens on the model's home camera: the robot's tracking camera
        model.vis.global_.cameraid = camera
    bound = threading.Event()
    everything = [studio_app.App(), _bound_plugin(bound), *plugins]
    # Studio's banner is printed by the viewer thread once it has bound the port: quiet
    # for as long as the viewer runs.
    with _quiet_banner(), launch_web.launch(config, plugins=everything) as handle:
        handle.set_model(model, data=data)
        if batch is not None:
            handle.batch = batch
        while not bound.wait(0.05) and handle.is_running():
            handle.sync()  # the URL is printed once it answers
        if private:
            print(f"{title}: open http://localhost:{port}/ (this machine only; Ctrl-C to quit)")
        else:
            print(
                f"{title}: serving every interface ({bind}), no authentication: "
                f"open http://{host}:{port}/ (Ctrl-C to quit)"
            )
        if ready is not None:
            ready.set()
        next_s = time.perf_counter()
        while handle.is_running() and not (stop is not None and stop.is_set()):
            handle.sync()
            if tick is not None:
                tick()
            if sync_period_s > 0:
                next_s = max(next_s + sync_period_s, time.perf_counter() - sync_period_s)
                time.sleep(max(0.0, next_s - time.perf_counter()))


def serve(
    *,
    kernel: "StepKernel",
    model: "mujoco.MjModel",
    source: Callable[[], "mujoco.MjData"],
    period_s: float,
    total: int,
    host: str | None,
    port: int,
    title: str,
    on_done: Callable[[], None] | None = None,
) -> int:
    """Serve the kernel's episode to browsers until Ctrl-C.

    Args:
        kernel: the episode's step kernel.
        model: the compiled model.
        source: the kernel's world-0 state after a step (a fresh ``MjData``).
        period_s: one control step in seconds.
        total: control steps of the episode.
        host: ``None`` for loopback only; else the address others reach this machine at.
        port: the TCP port.
        title: the page's title.
        on_done: called once when the episode's last step is done.

    Returns:
        0 (Ctrl-C raises ``KeyboardInterrupt`` to the caller, which exits 130).

    Raises:
        UsageError: the port is in use, or Studio is missing.
    """
    import mujoco

    _studio()
    stepper = _kernel_plugin(kernel, model, source, period_s, total)
    data = mujoco.MjData(model)
    mujoco.mj_copyData(data, model, source())
    done = []

    def tick() -> None:
        if not done and stepper.steps >= total:  # type: ignore[attr-defined]
            done.append(True)
            if on_done is not None:
                on_done()

    _launch(model=model, data=data, plugins=[stepper], host=host, port=port, title=title, tick=tick)
    return 0


# -- replays ------------------------------------------------------------------------------------
def userdata_layout(n_modules: int, n_outputs: int) -> dict[str, slice]:
    """Where a replay frame's controller quantities sit in the display model's ``userdata``.

    ``userdata`` is part of MuJoCo's integration state: Studio sends it to the browser with
    every pose, so the panel beside the robot shows the values of the frame on screen (a
    scrubbed one too).

    Args:
        n_modules: I, the touch pads (S of eq. 3).
        n_outputs: the network's outputs (λ of eq. 7, J per feedback target).
    """
    s = 1 + n_modules
    lam = s + n_outputs
    return {
        "step": slice(0, 1),
        "module_state": slice(1, s),
        "sensory_input": slice(s, lam),
        "speed_term": slice(lam, lam + 1),  # eq. 10's terms summed up to the frame
        "touch_term": slice(lam + 1, lam + 2),
    }


def replay_frames(recording: "EpisodeRecording") -> "np.ndarray":
    """The ``userdata`` of every frame of a recording, (steps + 1, width) (``userdata_layout``).

    Frame t (after control step t) carries step t's S and λ and eq. 10's terms of steps
    1..t; frame 0 (the initial pose) carries zeros.
    """
    import numpy as np

    layout = userdata_layout(recording.module_state.shape[1], recording.sensory_input.shape[1])
    width = layout["touch_term"].stop
    frames = np.zeros((recording.steps + 1, width))
    frames[:, 0] = np.arange(recording.steps + 1)
    frames[1:, layout["module_state"]] = recording.module_state
    frames[1:, layout["sensory_input"]] = recording.sensory_input
    frames[1:, layout["speed_term"].start] = np.cumsum(recording.speed_term)
    frames[1:, layout["touch_term"].start] = np.cumsum(recording.touch_term)
    return frames


def display_model(config: "Config", n_userdata: int) -> "mujoco.MjModel":
    """The scenario's model with ``n_userdata`` numbers of ``userdata`` for the panel."""
    from proleg.world.model import build_spec

    spec = build_spec(config.robot, config.terrain, config.physics, config.episode.head_x_m)
    spec.nuserdata = n_userdata
    return spec.compile()


def _replay_plugin(
    model: "mujoco.MjModel",
    qpos: "np.ndarray",
    time_s: "np.ndarray",
    userdata: "np.ndarray",
    period_s: float,
) -> object:
    """A Studio sim plugin that plays recorded frames, its history the whole episode.

    Studio's timeline (``SimHistorySnapshot``, the message its scrubber speaks) covers every
    frame from the start: index 0 is the last frame, ``-steps`` the first. Playing moves
    along it in real time (Studio's speed setting applies); scrubbing, Studio's arrow
    keys and single steps pause on a frame, and play goes on from there; reset goes back
    to frame 0.

    Args:
        model: the display model (``display_model``).
        qpos: the pose of every frame, (frames, nq).
        time_s: the simulated time of every frame, (frames,).
        userdata: every frame's panel values, (frames, nuserdata) (``replay_frames``).
        period_s: one control step in seconds (the real-time pace).
    """
    import mujoco
    from mujoco.studio import messages, plugin, sim, sim_history

    last = len(qpos) - 1

    class ReplayStep(plugin.SimPlugin):
        """Shows frame ``frame`` of the recording; pause, single step, reset and scrub."""

        def __init__(self) -> None:
            self.frame = 0
            self.shown = -1
            self.paused = False
            self.single = False
            self.speed = 1.0
            self.next_s = time.perf_counter()

        def show(self, data: "mujoco.MjData") -> None:
            """Write the frame into ``data`` and tell the viewer where the timeline is."""
            data.qpos[:] = qpos[self.frame]
            data.qvel[:] = 0.0
            data.time = time_s[self.frame]
            data.userdata[:] = userdata[self.frame]
            mujoco.mj_kinematics(model, data)
            self.shown = self.frame
            self.handle.send_to_viewer(
                sim_history.SimHistorySnapshot(
                    size=last + 1,
                    index=self.frame - last,
                    head_time=float(time_s[last]),
                    tail_time=float(time_s[0]),
                )
            )

        def pause(self, paused: bool) -> None:
            self.paused = paused
            self.next_s = time.perf_counter()

        @messages.handler(priority=messages.Priority.INTERNAL)
        def _on_pause(self, event: messages.RequestPauseEvent) -> bool:
            self.pause(event.pause_state != sim.PauseState.UNPAUSED)
            return True

        @messages.handler(priority=messages.Priority.INTERNAL)
        def _on_step_control(self, event: messages.StepControlSnapshot) -> bool:
            self.pause(event.pause_state != sim.PauseState.UNPAUSED)
            self.speed = max(event.speed, 1.0) / 100.0
            return True

        @messages.handler(priority=messages.Priority.INTERNAL)
        def _on_single_step(self, _: messages.SingleStepEvent) -> bool:
            self.single = True
            return True

        @messages.handler(priority=messages.Priority.INTERNAL)
        def _on_reset(self, _: messages.ResetEvent) -> None:
            self.frame = 0
            self.next_s = time.perf_counter()
            if self.handle.data is not None:  # the handle reset it first: show frame 0
                self.show(self.handle.data)

        @messages.handler(priority=messages.Priority.INTERNAL)
        def _on_scrub(self, snapshot: sim_history.SimHistorySnapshot) -> bool:
            self.frame = min(max(last + int(snapshot.index), 0), last)
            self.pause(True)
            self.handle.send_to_viewer(
                messages.RequestPauseEvent(pause_state=sim.PauseState.NORMAL_PAUSED)
            )
            if self.handle.data is not None:
                self.show(self.handle.data)
            return True

        @messages.handler(priority=messages.Priority.INTERNAL)
        def _on_step(self, event: messages.StepEvent) -> None:
            now = time.perf_counter()
            due = self.single or (not self.paused and now >= self.next_s)
            if due and self.frame < last and self.shown >= 0:
                self.frame += 1
                self.single = False
                pace = period_s / self.speed
                self.next_s = max(self.next_s + pace, now - pace)
            if self.shown != self.frame:
                self.show(event.data)
            time.sleep(0.001)  # Studio's pacing rule: yield to the viewer threads

    return ReplayStep()


def _panel_plugin(layout: dict[str, slice], eta: float, result: dict[str, object]) -> object:
    """A Studio viewer plugin: a "proleg" panel with the frame's S, λ and eq. 10 so far.

    It reads the browser's mirror of the state (``userdata``, ``userdata_layout``), so it
    shows the frame on screen, a scrubbed one too. (Studio's font has no Greek letters:
    the panel spells them.)

    Args:
        layout: ``userdata_layout``.
        eta: η of eq. 10.
        result: the episode's result (its reward is shown beside the running sum).
    """
    from mujoco.studio import messages, plugin
    from mujoco.studio.dear_imgui import dear_imgui as imgui

    reward = result.get("reward")

    class Panel(plugin.ViewerPlugin):
        @messages.handler
        def _on_build_gui(self, _: messages.BuildGuiEvent) -> None:
            self.submit_hosted_gui(
                "proleg###proleg",
                self.build,
                description="module states S, lambda and eq. 10 of the frame shown",
                shape_hint=plugin.GuiShapeHint.TALL,
            )

        def build(self) -> None:
            data = self.viewer.data
            if data is None or data.userdata.size < layout["touch_term"].stop:
                imgui.TextUnformatted("no frame yet")
                return
            values = data.userdata
            imgui.TextUnformatted(
                f"control step {int(values[0])}, t = {data.time:.2f} s (simulated)"
            )
            imgui.SeparatorText("module states S (eq. 3)")
            for i, value in enumerate(values[layout["module_state"]], start=1):
                imgui.ProgressBar(float(value), overlay=f"S{i} = {value:.2f}")
            imgui.SeparatorText("lambda, the network's outputs (eq. 7)")
            for j, value in enumerate(values[layout["sensory_input"]], start=1):
                imgui.ProgressBar(float((value + 1.0) / 2.0), overlay=f"lambda{j} = {value:+.3f}")
            speed = float(values[layout["speed_term"].start])
            touch = float(values[layout["touch_term"].start])
            imgui.SeparatorText(f"eq. 10 up to this step (eta = {eta:g})")
            imgui.TextUnformatted(f"speed term  {speed:.4f}")
            imgui.TextUnformatted(f"touch term  {touch:.4f}")
            whole = f" of {reward:.4f}" if isinstance(reward, float) else ""
            imgui.TextUnformatted(f"reward      {speed + touch:.4f}{whole}")

    return Panel()


def serve_replay(
    recording: "EpisodeRecording",
    config: "Config",
    *,
    host: str | None,
    port: int,
    title: str,
) -> int:
    """Serve a recorded episode to browsers until Ctrl-C, its timeline to scrub.

    Args:
        recording: the episode.
        config: the configuration it ran on (its world is built again for the display).
        host: ``None`` for loopback only; else the address others reach this machine at.
        port: the TCP port.
        title: the page's title.

    Returns:
        0 (Ctrl-C raises ``KeyboardInterrupt`` to the caller, which exits 130).

    Raises:
        UsageError: the port is in use, Studio is missing, or the recording's poses do not
            fit the world its configuration builds.
    """
    import mujoco

    _studio()
    frames = replay_frames(recording)
    model = display_model(config, frames.shape[1])
    if recording.qpos.shape[1] != model.nq:
        raise UsageError(
            f"{title}: the recording has {recording.qpos.shape[1]} joint coordinates, its "
            f"configuration's robot {model.nq}"
        )
    layout = userdata_layout(recording.module_state.shape[1], recording.sensory_input.shape[1])
    stepper = _replay_plugin(
        model, recording.qpos, recording.time_s, frames, config.physics.control_step_s
    )
    panel = _panel_plugin(layout, config.reward.eta, recording.result)
    data = mujoco.MjData(model)
    data.qpos[:] = recording.qpos[0]
    mujoco.mj_kinematics(model, data)
    _launch(model=model, data=data, plugins=[stepper, panel], host=host, port=port, title=title)
    return 0
