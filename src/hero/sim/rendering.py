"""Offscreen renderers that free their GL objects in their own context and close before the interpreter exits.

MuJoCo's ``Renderer.close`` (also run from ``__del__``) frees its framebuffers and textures in whichever GL context is
current. Several renderers live in one process (one per plant, the recorder, the recognizer's scenes); when an old
plant is garbage-collected after a newer renderer drew, the old one's free deletes the newer one's objects of the same
names and the newer renderer then reads garbage. ``Renderer`` here makes its own context current before freeing.

At interpreter exit MuJoCo's ``__del__`` would run after the EGL bindings are gone and print a traceback, so every
renderer made here is also closed from an ``atexit`` hook registered after MuJoCo's own (so it runs first).
"""

from __future__ import annotations

import atexit
import weakref

import mujoco

from hero.errors import HeroError


class Renderer(mujoco.Renderer):
    """``mujoco.Renderer`` whose ``close`` frees its GL objects in its own context, not the current one."""

    def close(self) -> None:
        gl_context = getattr(self, "_gl_context", None)
        if gl_context is not None and getattr(self, "_mjr_context", None) is not None:
            gl_context.make_current()
        super().close()


def offscreen_renderer(model: mujoco.MjModel, height: int, width: int) -> Renderer:
    """A ``Renderer`` of ``model`` (EGL or OSMesa, headless), closed at exit at the latest."""
    try:
        renderer = Renderer(model, height=height, width=width)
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


_LIVE: weakref.WeakSet[Renderer] = weakref.WeakSet()
_HOOKED = False


def _close_live() -> None:
    for renderer in list(_LIVE):
        renderer.close()
