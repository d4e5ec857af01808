"""Offscreen pictures of the gimbal: frames at given attitudes, contact sheets and GIFs.

OpenGL backend: MuJoCo's own choice (``MUJOCO_GL``, else GLFW; CGL on macOS) is kept, except
on a headless Linux machine that has EGL, where ``MUJOCO_GL=egl`` is set if it is unset before
MuJoCo is imported (:func:`rrins_mj._gl.prefer_egl_if_headless`). If MuJoCo was imported
first with ``MUJOCO_GL`` unset (e.g. through ``rrins_mj.platform``) on such a machine, the
renderers made here use MuJoCo's EGL context class; MuJoCo's default is left as it was.
"""

from __future__ import annotations

from ._gl import egl_available, headless, prefer_egl_if_headless

prefer_egl_if_headless()

import math  # noqa: E402
from pathlib import Path  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from . import frames  # noqa: E402
from .exceptions import ConfigurationError, ModelError  # noqa: E402

DEFAULT_CAMERA = "gimbal_view"


def _headless_egl_context():
    """MuJoCo's EGL context class if MuJoCo was imported with ``MUJOCO_GL`` unset (so it
    picked GLFW) on a headless Linux machine that has EGL; else None (use MuJoCo's choice)."""
    try:
        from mujoco.rendering.classic import gl_context
    except ImportError:  # pragma: no cover - other MuJoCo layouts
        return None
    if getattr(gl_context, "_MUJOCO_GL", None) != "" or not headless() or not egl_available():
        return None
    try:
        from mujoco.egl import GLContext
    except Exception:  # pragma: no cover - EGL library present but unusable
        return None
    return GLContext


def _renderer_for(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """An offscreen :class:`mujoco.Renderer`; ModelError if no GL context can be made."""
    if width > model.vis.global_.offwidth or height > model.vis.global_.offheight:
        raise ConfigurationError(
            f"image {width}x{height} exceeds the model's offscreen buffer "
            f"{model.vis.global_.offwidth}x{model.vis.global_.offheight} (scene.xml "
            "<visual><global offwidth offheight>)")
    egl = _headless_egl_context()
    try:
        if egl is None:
            return mujoco.Renderer(model, height=height, width=width)
        from mujoco.rendering.classic import gl_context

        saved = gl_context.GLContext  # swapped for this renderer only
        gl_context.GLContext = egl
        try:
            return mujoco.Renderer(model, height=height, width=width)
        finally:
            gl_context.GLContext = saved
    except Exception as exc:
        raise ModelError(
            f"cannot create an OpenGL context for offscreen rendering ({exc}); on a headless "
            "machine set MUJOCO_GL=egl (or osmesa) before importing mujoco") from exc


def _model_of(platform_or_model):
    model = getattr(platform_or_model, "model", platform_or_model)
    if not isinstance(model, mujoco.MjModel):
        raise ConfigurationError(
            f"render needs a Platform or a mujoco.MjModel, got {type(platform_or_model)!r}")
    return model


def _joint_qadr(model) -> np.ndarray:
    from .platform import JOINT_NAMES

    return np.array([model.jnt_qposadr[model.joint(j).id] for j in JOINT_NAMES])


def render_frames(platform_or_model, attitudes, width: int = 640, height: int = 480,
                  camera: str = DEFAULT_CAMERA) -> list[np.ndarray]:
    """Images of the gimbal posed (kinematically) at each attitude.

    Parameters
    ----------
    platform_or_model : Platform or mujoco.MjModel
        The model to draw (the platform's own state is not changed).
    attitudes : array_like, shape (K, 3)
        (roll, pitch, heading) of each frame, rad.
    width, height : int
        Image size, pixels.
    camera : str
        Name of a model camera ("gimbal_view", "front_view").

    Returns
    -------
    list of ndarray, each shape (height, width, 3), uint8
    """
    model = _model_of(platform_or_model)
    att = np.atleast_2d(np.asarray(attitudes, dtype=float))
    if att.ndim != 2 or att.shape[1] != 3:
        raise ConfigurationError(f"attitudes must have shape (K, 3), got {att.shape}")
    q = frames.gimbal_angles(att[:, 0], att[:, 1], att[:, 2])
    return _render_joint_poses(model, q, width, height, camera)


def _render_joint_poses(model, q, width, height, camera):
    if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
        raise ConfigurationError(f"camera={camera!r} is not a camera of the model")
    data = mujoco.MjData(model)
    qadr = _joint_qadr(model)
    renderer = _renderer_for(model, width, height)
    images = []
    try:
        for qk in q:
            data.qpos[qadr] = qk
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=camera)
            images.append(renderer.render().copy())
    finally:
        renderer.close()
    return images


def _label(att_rad) -> str:
    r, p, h = (math.degrees(a) for a in att_rad)
    return f"[{r:.0f}, {p:.0f}, {h:.0f}] deg"


def render_schedule(stops_attitudes_rad, out_path, *, earth=None, layout=None, fps: float = 30.0,
                    width: int = 640, height: int = 480, camera: str = DEFAULT_CAMERA,
                    columns: int = 4, dwell_s: float = 0.5) -> Path:
    """Slew the gimbal (physics) through a list of stops and save a picture of it.

    Parameters
    ----------
    stops_attitudes_rad : array_like, shape (K, 3)
        (roll, pitch, heading) of each stop, rad.
    out_path : str or Path
        ``*.png``: a contact sheet, one labelled frame per settled stop. ``*.gif``: an
        animation of the slews at ``fps`` (each stop held ``dwell_s``).
    earth, layout
        Passed to :class:`~rrins_mj.platform.Platform`.
    fps : float
        GIF frame rate, frames per simulated second.
    width, height : int
        Frame size, pixels.
    camera : str
        Model camera.
    columns : int
        Contact sheet columns.
    dwell_s : float
        GIF: hold at each stop, s.

    Returns
    -------
    Path
        ``out_path``.
    """
    from PIL import Image, ImageDraw

    from .platform import Platform

    out = Path(out_path)
    suffix = out.suffix.lower()
    if suffix not in (".png", ".gif"):
        raise ConfigurationError(f"out_path={str(out_path)!r} must end with .png or .gif")
    stops = np.atleast_2d(np.asarray(stops_attitudes_rad, dtype=float))
    if stops.ndim != 2 or stops.shape[1] != 3 or len(stops) == 0:
        raise ConfigurationError(f"stops_attitudes_rad must have shape (K, 3), got {stops.shape}")
    if not fps > 0:
        raise ConfigurationError(f"fps={fps!r} must be > 0")
    platform = Platform(earth=earth, layout=layout)
    try:
        if suffix == ".png":
            poses = []
            for r, p, h in stops:
                platform.slew_to(r, p, h)
                poses.append(platform.encoder())
            images = _render_joint_poses(platform.model, np.array(poses), width, height, camera)
            cols = max(1, min(int(columns), len(images)))
            rows = int(math.ceil(len(images) / cols))
            # empty cells dark, like the scene
            sheet = Image.new("RGB", (cols * width, rows * height), (24, 28, 36))
            for i, (img, att) in enumerate(zip(images, stops, strict=True)):
                tile = Image.fromarray(img)
                draw = ImageDraw.Draw(tile)
                text = f"stop {i + 1}: {_label(att)}"
                draw.rectangle([0, 0, width, 34], fill=(0, 0, 0))
                draw.text((10, 6), text, fill=(255, 255, 255), font_size=20)
                sheet.paste(tile, ((i % cols) * width, (i // cols) * height))
            out.parent.mkdir(parents=True, exist_ok=True)
            sheet.save(out)
            return out
        # GIF: joint angles of the whole slewed schedule, resampled at fps
        encs, labels = [platform.encoder()[None]], [0]
        for i, (r, p, h) in enumerate(stops):
            seg = platform.slew_to(r, p, h)
            encs.append(seg.encoder)
            labels += [i + 1] * len(seg)
            hold = platform.dwell(dwell_s, "closed")
            encs.append(np.asarray(hold.encoder))
            labels += [i + 1] * len(hold)
        enc = np.concatenate(encs)
        step = max(1, int(round(platform.imu_rate_hz / fps)))
        idx = np.arange(0, len(enc), step)
        images = _render_joint_poses(platform.model, enc[idx], width, height, camera)
        tiles = []
        for k, img in zip(idx, images, strict=True):
            tile = Image.fromarray(img)
            draw = ImageDraw.Draw(tile)
            stop = labels[k]
            text = "start" if stop == 0 else f"to stop {stop}: {_label(stops[stop - 1])}"
            draw.rectangle([0, 0, width, 34], fill=(0, 0, 0))
            draw.text((10, 6), text, fill=(255, 255, 255), font_size=20)
            tiles.append(tile.convert("P", palette=Image.Palette.ADAPTIVE))
        out.parent.mkdir(parents=True, exist_ok=True)
        tiles[0].save(out, save_all=True, append_images=tiles[1:],
                      duration=int(round(1000.0 * step / platform.imu_rate_hz)), loop=0)
        return out
    finally:
        platform.close()
