"""Offscreen renderers that close themselves before the interpreter exits.

MuJoCo's ``Renderer`` frees its GL context in ``__del__``; at interpreter exit that runs after the EGL bindings are
gone and prints a traceback. Every renderer made here is closed from an ``atexit`` hook registered after MuJoCo's
own (so it runs first, while EGL is still there), or earlier when it is garbage-collected or closed by hand.
"""

from __future__ import annotations

import atexit
import weakref

import mujoco

from hero.errors import HeroError


def offscreen_renderer(model: mujoco.MjModel, height: int, width: int) -> mujoco.Renderer:
    """A ``mujoco.Renderer`` of ``model`` (EGL or OSMesa, headless), closed at exit at the latest."""
    try:
        renderer = mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # no EGL / OSMesa: say how to fix it
        raise HeroError(
            f"offscreen rendering is unavailable ({exc}); install libegl1 and libgl1-mesa-dri (MUJOCO_GL=egl) or "
            "libosmesa6 (MUJOCO_GL=osmesa)"
        ) from exc
    _LIVE.add(renderer)
    global _HOOKED
    if not _HOOKED:  # after the first renderer, so after mujoco's GL backend registered its own exit hook
        atexit.register(_close_live)
        _HOOKED = True
    return renderer


_LIVE: weakref.WeakSet[mujoco.Renderer] = weakref.WeakSet()
_HOOKED = False


def _close_live() -> None:
    for renderer in list(_LIVE):
        renderer.close()
