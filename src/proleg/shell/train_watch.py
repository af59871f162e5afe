"""``proleg train --watch``: the round's candidates in MuJoCo Studio's web viewer, live.

The trainer tells its ``watch`` callback each round's worlds (``proleg.learning.watch``);
this display copies the poses of the first seed's worlds (a population learner's P
candidates of the update, or one world per seed for eq. 9) into a display batch at a fixed
wall-clock rate, ``SYNC_HZ``, from its own thread, and Studio's batch adapter
(``mujoco.studio.batch_source.MjBatchSource``) draws them side by side. It only reads what
the training writes, so the run's results are those of ``proleg train`` bit for bit;
``docs/performance.md`` measures what it costs.

No ``from __future__ import annotations`` here: Studio reads each handler's event type from
its annotation, which must be a class, not a string, where the handler is defined.
"""

import argparse
import sys
import threading
from typing import TYPE_CHECKING

from proleg.shell import web_view
from proleg.shell.arguments import UsageError

if TYPE_CHECKING:
    from proleg.config import Config
    from proleg.learning.trainer import Trainer
    from proleg.learning.watch import RoundView

#: Copies of the poses (and Studio syncs) per second of wall-clock time.
SYNC_HZ = 10.0
#: The most worlds drawn (a population of more shows its first ``MAX_SHOWN``).
MAX_SHOWN = 16
#: Between two worlds' tracks, drawn side by side (y), in metres.
TRACK_GAP_M = 0.2


class TrainingWatch:
    """Studio's web viewer of a training, served from a thread beside it.

    Args:
        config: the run's configuration (its world is built again for the display).
        shown: worlds to draw (the first seed's candidates, at most ``MAX_SHOWN``).
        host: ``None`` for loopback only; else the address others reach this machine at.
        port: the TCP port.
        title: the page's title.
    """

    def __init__(
        self, config: "Config", shown: int, host: str | None, port: int, title: str
    ) -> None:
        self.config = config
        self.shown = max(1, min(shown, MAX_SHOWN))
        self.host, self.port, self.title = host, port, title
        self.view: RoundView | None = None
        self.copies = 0
        self._stop = threading.Event()
        self._ready = threading.Event()
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None

    def __call__(self, view: "RoundView") -> None:
        """The trainer's ``watch`` callback: the round now starting (one assignment)."""
        self.view = view

    def start(self, timeout_s: float = 120.0) -> None:
        """Serve, and return once the URL is printed.

        Raises:
            UsageError: the port is in use, or Studio is missing.
        """
        web_view._studio()  # noqa: SLF001
        web_view.check_port(
            "127.0.0.1" if self.host in (None, *web_view.LOOPBACK) else "0.0.0.0", self.port
        )
        self._thread = threading.Thread(target=self._serve, name="proleg-watch", daemon=True)
        self._thread.start()
        self._ready.wait(timeout_s)
        if self._error is not None:
            raise self._error

    def _serve(self) -> None:
        import mujoco
        import numpy as np
        from mujoco.batch import Batch
        from mujoco.studio import batch_source

        from proleg.world.model import build_model

        try:
            config = self.config
            model = build_model(
                config.robot, config.terrain, config.physics, config.episode.head_x_m
            )
            batch = Batch(model, self.shown, 1)
            qpos = batch.bind("qpos")
            poses = np.array(qpos)
            source = batch_source.MjBatchSource(batch, active_sim=0, default_shown_nsim=self.shown)
            data = mujoco.MjData(model)

            def tick() -> None:  # SYNC_HZ times a second: the poses now, into the display
                view = self.view
                if view is not None:
                    view.copy_poses(poses)
                    qpos[:] = poses
                    self.copies += 1

            spacing_m = config.terrain.width_m + TRACK_GAP_M
            web_view._launch(  # noqa: SLF001
                model=model,
                data=data,
                plugins=[_panel_plugin(self, spacing_m)],
                host=self.host,
                port=self.port,
                title=self.title,
                tick=tick,
                batch=source,
                sync_period_s=1.0 / SYNC_HZ,
                stop=self._stop,
                ready=self._ready,
            )
        except BaseException as error:  # told in the training's thread, or printed
            self._error = error
            if self._ready.is_set():
                print(f"proleg train: warning: the watch stopped: {error}", file=sys.stderr)
            self._ready.set()

    def close(self) -> None:
        """Stop serving (the training goes on or has ended)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=10)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``--watch``, ``--port`` and ``--host`` of ``proleg train``."""
    parser.add_argument(
        "--watch",
        action="store_true",
        help="watch the current update's candidates (one seed's) in a browser while it "
        f"trains (MuJoCo Studio, {SYNC_HZ:g} copies a second; the results are those of "
        "train alone, bit for bit); served on this machine only unless --host",
    )
    parser.add_argument("--port", type=int, metavar="PORT", help="--watch's port (default 8000)")
    parser.add_argument(
        "--host",
        metavar="ADDR",
        help="--watch serves other machines too (every interface, no authentication; ADDR "
        "is how they reach this one)",
    )


def check_options(args: argparse.Namespace) -> None:
    """Refuse ``--port``/``--host`` without ``--watch``, and a port in use, before any work.

    Raises:
        UsageError: one line.
    """
    if not args.watch:
        if args.port is not None or args.host is not None:
            raise UsageError("--port and --host are for --watch; add --watch")
        return
    web_view._studio()  # noqa: SLF001
    web_view.check_port(
        "127.0.0.1" if args.host in (None, *web_view.LOOPBACK) else "0.0.0.0", _port(args)
    )


def _port(args: argparse.Namespace) -> int:
    return web_view.DEFAULT_PORT if args.port is None else args.port


def start(args: argparse.Namespace, trainer: "Trainer") -> "TrainingWatch | None":
    """With ``--watch``: serve the trainer's rounds (its ``watch`` set), else None."""
    if not args.watch:
        return None
    shown = trainer.members if trainer.members > 1 else len(trainer.seeds)
    seed = f"seed {trainer.seeds[0]}'s" if trainer.members > 1 else "each seed's"
    watch = TrainingWatch(
        trainer.config, shown, args.host, _port(args), f"proleg train --watch ({seed} worlds)"
    )
    watch.start()
    trainer.watch = watch
    return watch


def _panel_plugin(watch: "TrainingWatch", spacing_m: float) -> object:
    """A Studio viewer plugin: the worlds on parallel tracks, and a panel naming the round.

    Args:
        watch: the display (its ``view`` is the round now running).
        spacing_m: the distance between two worlds' tracks (one column of tracks along y).
    """
    from mujoco.studio import messages, plugin
    from mujoco.studio.dear_imgui import dear_imgui as imgui

    class Panel(plugin.ViewerPlugin):
        laid_out = False

        @messages.handler
        def _on_build_gui(self, _: messages.BuildGuiEvent) -> None:
            batch = self.viewer.batch
            if not self.laid_out and batch.nsim > 0:  # once: the user may change it
                batch.layout.spacing = spacing_m
                batch.layout.columns = 1
                self.laid_out = True
            self.submit_hosted_gui(
                "training###proleg-training",
                self.build,
                description="the round the worlds run",
                shape_hint=plugin.GuiShapeHint.TALL,
            )

        def build(self) -> None:
            view = watch.view
            if view is None:
                imgui.TextUnformatted("waiting for the first round")
                return
            last = view.first_episode + view.members - 1
            imgui.TextUnformatted(f"learner {view.learner}")
            if view.members > 1:
                imgui.TextUnformatted(
                    f"update of episodes {view.first_episode}-{last} of {view.total}"
                )
                imgui.TextUnformatted(f"seed {view.seeds[0]}: world k is candidate k")
            else:
                imgui.TextUnformatted(f"episode {view.first_episode} of {view.total}")
                imgui.TextUnformatted("world k is seed k's episode")
            imgui.TextUnformatted(f"{watch.shown} worlds, {SYNC_HZ:g} copies a second")

    return Panel()
