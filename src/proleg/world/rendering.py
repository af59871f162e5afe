"""Offscreen rendering of a world: one ``mujoco.Renderer`` on a GL backend that works here.

Where ``MUJOCO_GL`` is unset and there is no display (``DISPLAY`` or ``WAYLAND_DISPLAY``),
importing this module sets ``MUJOCO_GL=egl``. MuJoCo reads the variable once, when it is
first imported; where it was imported before with another choice, :func:`make_renderer`
still builds the renderer on the backend picked here: EGL first, then OSMesa, with one
message naming what each lacked if neither works.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator

_USER_GL = os.environ.get("MUJOCO_GL", "").strip().lower()


def has_display() -> bool:
    """Whether a desktop session is reachable (X11 or Wayland; always true off Linux)."""
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


if not _USER_GL and not has_display():
    os.environ["MUJOCO_GL"] = "egl"

import mujoco  # noqa: E402  (after MUJOCO_GL is chosen)


class RenderingUnavailable(RuntimeError):
    """No offscreen OpenGL backend could be started; the message says what is missing."""


# -- the GL backend -----------------------------------------------------------------------------
def _backends() -> list[str]:
    if _USER_GL:
        return [_USER_GL]
    if has_display():
        return ["glfw", "egl", "osmesa"]
    return ["egl", "osmesa"]


def _context_class(backend: str) -> type:
    if backend == "egl":
        from mujoco.egl import GLContext
    elif backend == "osmesa":
        from mujoco.osmesa import GLContext
    elif backend in ("glfw", "glx", "1", "on", "true", "enable", "enabled"):
        from mujoco.glfw import GLContext
    elif backend == "cgl":
        from mujoco.cgl import GLContext
    else:
        raise ImportError(f"unknown MUJOCO_GL value {backend!r}")
    return GLContext


@contextlib.contextmanager
def _gl_context_class(cls: type) -> Iterator[None]:
    """Make ``mujoco.Renderer`` create its context from ``cls`` while inside the block."""
    try:
        from mujoco.rendering.classic import gl_context
    except ImportError:  # another layout of the bindings: keep MuJoCo's own choice
        yield
        return
    saved = getattr(gl_context, "GLContext", None)
    gl_context.GLContext = cls
    try:
        yield
    finally:
        gl_context.GLContext = saved


def make_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """An offscreen ``mujoco.Renderer`` of ``width`` x ``height`` pixels for ``model``.

    The model's offscreen framebuffer is enlarged when the image needs it.

    Raises:
        RenderingUnavailable: neither EGL nor OSMesa (nor ``MUJOCO_GL``'s choice) works.
    """
    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)
    problems = []
    for backend in _backends():
        try:
            cls = _context_class(backend)
            with _gl_context_class(cls):
                return mujoco.Renderer(model, height=height, width=width)
        except Exception as error:  # any failure: try the next backend
            problems.append(f"{backend}: {type(error).__name__}: {error}".strip())
    tried = "; ".join(problems)
    if _USER_GL:
        hint = f"MUJOCO_GL={_USER_GL} is set: unset it, or set MUJOCO_GL=egl or osmesa"
    else:
        hint = (
            "install EGL (Debian/Ubuntu: libegl1, with Mesa's libegl-mesa0 where there is no "
            "GPU) or OSMesa (libosmesa6)"
        )
    raise RenderingUnavailable(f"no OpenGL for offscreen rendering ({tried}); {hint}")
