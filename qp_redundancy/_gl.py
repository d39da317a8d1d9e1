"""The OpenGL backend MuJoCo is imported with, chosen before anything imports MuJoCo.

MuJoCo reads ``MUJOCO_GL`` when it is imported and refuses to import at all (a long
traceback) when the value is unknown or its library is missing, which would break every
command, ``--help`` included. Here the request is checked first; an unusable one is
remembered in :data:`PROBLEM` and MuJoCo is imported with rendering disabled, so that only
rendering reports it, in one line.
"""

from __future__ import annotations

import ctypes.util
import os

# The backends MuJoCo accepts on Linux, and the shared library each one needs.
_LIBRARIES = {"egl": "EGL", "osmesa": "OSMesa", "glx": "GL", "glfw": None}
_DISABLED = ("disable", "disabled", "off", "false", "0")

PROBLEM: str | None = None
"""Why offscreen rendering cannot work in this process, or None."""


def choose_backend() -> None:
    """Set ``MUJOCO_GL`` for this process: EGL when headless and unset; an unknown or
    unavailable value is replaced by ``disable`` and reported in :data:`PROBLEM`."""
    global PROBLEM
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        os.environ.setdefault("MUJOCO_GL", "egl")
    requested = os.environ.get("MUJOCO_GL", "").strip().lower()
    if not requested or requested in _DISABLED:
        return
    if requested not in _LIBRARIES:
        PROBLEM = f"MUJOCO_GL={requested!r} is not a backend MuJoCo knows (egl, osmesa, glx, glfw)"
    else:
        library = _LIBRARIES[requested]
        if library is not None and ctypes.util.find_library(library) is None:
            PROBLEM = f"MUJOCO_GL={requested} needs lib{library}, which is not installed"
    if PROBLEM is not None:
        os.environ["MUJOCO_GL"] = "disable"
