"""Headless Chromium driven over the DevTools protocol, for the web viewer's tests.

``chromium --screenshot`` takes its picture when the page's load event has fired (or a
virtual-time budget ran out), long before MuJoCo Studio's WASM client has fetched the model
over its WebSocket and drawn it. Over the DevTools protocol a test takes screenshots at
real times of its choosing instead.
"""

from __future__ import annotations

import base64
import contextlib
import io
import json
import os
import shutil
import signal
import subprocess
import tempfile
import time
import urllib.request
from pathlib import Path

import numpy as np

#: Chromium's options: headless, software WebGL (SwiftShader), nothing fetched from outside.
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--use-angle=swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--no-default-browser-check",
    "--window-size=800,600",
    "--remote-debugging-port=0",
)


def chromium_path() -> str | None:
    """Debian's ``chromium`` (or ``chromium-browser``) on PATH, else None."""
    return shutil.which("chromium") or shutil.which("chromium-browser")


class Browser:
    """One headless Chromium with one page, closed (with its profile) on exit.

    Args:
        executable: the Chromium binary.
    """

    def __init__(self, executable: str) -> None:
        self.profile = Path(tempfile.mkdtemp(prefix="proleg-chromium-"))
        self.process = subprocess.Popen(
            [executable, *CHROMIUM_FLAGS, f"--user-data-dir={self.profile}", "about:blank"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        self.socket = None
        self._stack = contextlib.ExitStack()
        self._id = 0

    def __enter__(self) -> Browser:
        from websockets.sync.client import connect

        active = self.profile / "DevToolsActivePort"
        deadline = time.monotonic() + 30
        while not active.is_file() or not active.read_text().strip():
            if time.monotonic() > deadline or self.process.poll() is not None:
                self.close()
                raise RuntimeError("chromium did not open its DevTools port")
            time.sleep(0.1)
        port = int(active.read_text().split()[0])
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10) as answer:
            pages = [t for t in json.load(answer) if t["type"] == "page"]
        self.socket = self._stack.enter_context(
            connect(pages[0]["webSocketDebuggerUrl"], max_size=None)
        )
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def call(self, method: str, **params: object) -> dict:
        """One DevTools command; its result (events on the way are dropped)."""
        assert self.socket is not None
        self._id += 1
        self.socket.send(json.dumps({"id": self._id, "method": method, "params": params}))
        while True:
            # software WebGL on a loaded 2-core machine took over 60 s for a first frame
            message = json.loads(self.socket.recv(timeout=180))
            if message.get("id") == self._id:
                if "error" in message:
                    raise RuntimeError(f"{method}: {message['error']}")
                return message.get("result", {})

    def open(self, url: str) -> None:
        """Navigate the page to ``url``."""
        self.call("Page.navigate", url=url)

    def screenshot(self) -> np.ndarray:
        """The page now, as an RGB array (height × width × 3, uint8)."""
        from PIL import Image

        for _ in range(50):  # Studio reloads the page when the model arrives: not during that
            try:
                answer = self.call("Page.captureScreenshot", format="png")
                break
            except RuntimeError:
                time.sleep(0.2)
        else:
            answer = self.call("Page.captureScreenshot", format="png")
        png = base64.b64decode(answer["data"])
        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))

    def close(self) -> None:
        """End Chromium (its whole process group) and remove its profile."""
        self._stack.close()
        self.socket = None
        if self.process.poll() is None:
            os.killpg(self.process.pid, signal.SIGTERM)
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(self.process.pid, signal.SIGKILL)
                self.process.wait()
        shutil.rmtree(self.profile, ignore_errors=True)
