"""The choice of MuJoCo's OpenGL backend (MUJOCO_GL)."""

import pytest

from rrins_mj import _gl


# ------------------------------------------------------------------ MUJOCO_GL
@pytest.fixture
def no_gl_env(monkeypatch):
    for var in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setattr(_gl, "_find_egl", lambda: "libEGL.so.1")
    return monkeypatch


def test_mujoco_gl_set_to_egl_only_on_headless_linux_with_egl(no_gl_env):
    import os

    no_gl_env.setattr(_gl.sys, "platform", "linux")
    assert _gl.prefer_egl_if_headless() == "egl" and os.environ["MUJOCO_GL"] == "egl"


@pytest.mark.parametrize("case", ["user value", "macos", "windows", "no libEGL", "display",
                                  "wayland"])
def test_mujoco_gl_left_alone_otherwise(no_gl_env, case):
    import os

    no_gl_env.setattr(_gl.sys, "platform", {"macos": "darwin", "windows": "win32"}.get(case,
                                                                                     "linux"))
    if case == "user value":
        no_gl_env.setenv("MUJOCO_GL", "osmesa")
    elif case == "no libEGL":
        no_gl_env.setattr(_gl, "_find_egl", lambda: None)
    elif case == "display":
        no_gl_env.setenv("DISPLAY", ":0")
    elif case == "wayland":
        no_gl_env.setenv("WAYLAND_DISPLAY", "wayland-0")
    expected = "osmesa" if case == "user value" else None
    assert _gl.prefer_egl_if_headless() == expected
    assert os.environ.get("MUJOCO_GL") == expected


def test_no_module_sets_mujoco_gl_by_itself():
    """Every MUJOCO_GL choice goes through rrins_mj._gl."""
    from pathlib import Path

    import rrins_mj

    root = Path(rrins_mj.__file__).parent
    for py in root.rglob("*.py"):
        if py.name == "_gl.py":
            continue
        text = py.read_text()
        assert 'environ.setdefault("MUJOCO_GL"' not in text, py
        assert 'environ["MUJOCO_GL"]' not in text, py

