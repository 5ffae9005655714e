"""The offscreen GL backend a rendering command picks before MuJoCo is imported."""

from __future__ import annotations

import pytest

from contactmimic.utils import gl_backend


def test_the_user_s_setting_wins(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("MUJOCO_GL", "glfw")
    assert gl_backend.choose_offscreen_gl() == "glfw"


@pytest.mark.parametrize(("present", "chosen"), [
    ({"libEGL.so.1", "libOSMesa.so.8"}, "egl"),
    ({"libOSMesa.so.8"}, "osmesa"),
    (set(), None),
])
def test_egl_then_osmesa(monkeypatch: pytest.MonkeyPatch, present: set[str],
                         chosen: str | None) -> None:
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.setattr(gl_backend, "_loads", lambda name: name in present)
    assert gl_backend.choose_offscreen_gl() == chosen
    import os

    assert os.environ.get("MUJOCO_GL") == chosen
