"""MuJoCo's OpenGL backend for offscreen rendering, chosen without overriding the user's.

MuJoCo reads ``MUJOCO_GL`` once, when ``mujoco`` is first imported, and defaults to GLFW, which
needs a display. On a headless Linux machine that has ``libEGL`` the EGL backend renders without
one, so :func:`prefer_egl_if_headless` sets ``MUJOCO_GL=egl`` there, and only there: never when
``MUJOCO_GL`` is already set (whatever its value), never with a ``$DISPLAY`` or
``$WAYLAND_DISPLAY``, never on macOS or Windows (MuJoCo's default, CGL or GLFW, is right
there). This module imports nothing heavy, so it can run before the first ``import mujoco``.
"""

from __future__ import annotations

import ctypes.util
import functools
import os
import sys

__all__ = ["egl_available", "headless", "prefer_egl_if_headless"]


def headless() -> bool:
    """True if neither ``$DISPLAY`` nor ``$WAYLAND_DISPLAY`` is set."""
    return not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY")


@functools.cache
def _find_egl() -> str | None:
    return ctypes.util.find_library("EGL")


def egl_available() -> bool:
    """True on Linux when the EGL library can be found (``ctypes.util.find_library``)."""
    return sys.platform.startswith("linux") and _find_egl() is not None


def prefer_egl_if_headless() -> str | None:
    """Set ``MUJOCO_GL=egl`` if it is unset, there is no display and EGL is available (Linux).

    Call it before the first ``import mujoco``: later it changes only what child processes
    see. Idempotent.

    Returns
    -------
    str or None
        ``MUJOCO_GL`` as it now is (None: unset, MuJoCo picks its default).
    """
    if "MUJOCO_GL" not in os.environ and headless() and egl_available():
        os.environ["MUJOCO_GL"] = "egl"
    return os.environ.get("MUJOCO_GL")
