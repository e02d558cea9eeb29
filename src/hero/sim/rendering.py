"""Offscreen renderers that close themselves before the interpreter exits.

MuJoCo's ``Renderer`` frees its GL context in ``__del__``; at interpreter exit that runs after the EGL bindings are
gone and prints a traceback. Every renderer made here is closed by a finalizer that runs at exit while EGL is still
there (``weakref.finalize`` runs from ``atexit``), or earlier when it is garbage-collected or closed by hand.
"""

from __future__ import annotations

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
    weakref.finalize(renderer, renderer.close)
    return renderer
