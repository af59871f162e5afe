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

    try:
        from mujoco.studio import app as studio_app
        from mujoco.studio import launch_web, viewer_protocol
    except ImportError as error:
        raise UsageError(f"the web viewer needs MuJoCo Studio (mujoco >= 4.2): {error}") from None
    private = host is None or host in LOOPBACK
    bind = "127.0.0.1" if private else "::"
    check_port("127.0.0.1" if private else "0.0.0.0", port)
    config = viewer_protocol.ViewerConfig(
        gfx="web", http_port=port, private=private, title=title, max_spectators=32
    )
    camera = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "track")
    if camera >= 0:  # Studio opens on the model's home camera: the robot's tracking camera
        model.vis.global_.cameraid = camera
    stepper = _kernel_plugin(kernel, model, source, period_s, total)
    data = mujoco.MjData(model)
    mujoco.mj_copyData(data, model, source())
    launch = launch_web.launch
    bound = threading.Event()
    plugins = [studio_app.App(), _bound_plugin(bound), stepper]
    # Studio's banner is printed by the viewer thread once it has bound the port: quiet
    # for as long as the viewer runs.
    with _quiet_banner(), launch(config, plugins=plugins) as handle:
        handle.set_model(model, data=data)
        while not bound.wait(0.05) and handle.is_running():
            handle.sync()  # the URL is printed once it answers
        if private:
            print(f"{title}: open http://localhost:{port}/ (this machine only; Ctrl-C to quit)")
        else:
            print(
                f"{title}: serving every interface ({bind}), no authentication: "
                f"open http://{host}:{port}/ (Ctrl-C to quit)"
            )
        done = False
        while handle.is_running():
            handle.sync()
            if not done and stepper.steps >= total:  # type: ignore[attr-defined]
                done = True
                if on_done is not None:
                    on_done()
    return 0
