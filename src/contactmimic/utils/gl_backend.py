"""MuJoCo's offscreen GL backend, chosen before MuJoCo is first imported (it reads
``MUJOCO_GL`` once, at import): every command that renders calls ``choose_offscreen_gl``,
so a video needs no setting on a machine without a display."""

from __future__ import annotations

import ctypes
import ctypes.util
import os

BACKENDS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("egl", ("libEGL.so.1", "libEGL.so", "EGL")),
    ("osmesa", ("libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so", "OSMesa")),
)
"""The offscreen backends in order of preference, with the libraries each needs."""


def _loads(name: str) -> bool:
    path = name if name.startswith("lib") else ctypes.util.find_library(name)
    if not path:
        return False
    try:
        ctypes.CDLL(path)
    except OSError:
        return False
    return True


def choose_offscreen_gl() -> str | None:
    """``MUJOCO_GL`` as the user set it; else EGL where its library loads (a GPU driver or
    Mesa), else OSMesa (Mesa's software renderer), written to ``MUJOCO_GL``. None when
    neither loads: MuJoCo's default (GLFW) then needs a display, and the renderer's error
    line says what to install."""
    chosen = os.environ.get("MUJOCO_GL")
    if chosen:
        return chosen
    for backend, libraries in BACKENDS:
        if any(_loads(lib) for lib in libraries):
            os.environ["MUJOCO_GL"] = backend
            return backend
    return None
