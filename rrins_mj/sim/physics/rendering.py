"""Offscreen pictures of the gimbal: frames at given attitudes, contact sheets and GIFs.

OpenGL backend: MuJoCo's own choice (``MUJOCO_GL``, else GLFW; CGL on macOS) is kept, except
on a headless Linux machine that has EGL, where ``MUJOCO_GL=egl`` is set if it is unset before
MuJoCo is imported (:func:`rrins_mj.sim.physics.gl.prefer_egl_if_headless`). If MuJoCo was imported
first with ``MUJOCO_GL`` unset (e.g. through ``rrins_mj.sim.physics.platform``) on such a machine,
the
renderers made here use MuJoCo's EGL context class; MuJoCo's default is left as it was.
"""

from __future__ import annotations

from rrins_mj.sim.physics.gl import offscreen_renderer, prefer_egl_if_headless

__all__ = [
    "DEFAULT_CAMERA", "MAX_GIF_FPS", "render_frames", "GifOptions", "render_schedule",
]

prefer_egl_if_headless()

import math  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from rrins_mj.core import frames  # noqa: E402
from rrins_mj.core.exceptions import ConfigurationError  # noqa: E402
from rrins_mj.core.progress import progress_bar  # noqa: E402
from rrins_mj.io.files import atomic_path  # noqa: E402
from rrins_mj.io.log import SLEW  # noqa: E402
from rrins_mj.sim.physics.model import JOINT_NAMES  # noqa: E402
from rrins_mj.sim.physics.platform import Platform  # noqa: E402

#: The model's camera a render uses by default.
DEFAULT_CAMERA = "gimbal_view"
#: Highest GIF frame rate: GIF delays are whole centiseconds and viewers slow down shorter ones.
MAX_GIF_FPS = 50.0


def _model_of(platform_or_model):
    model = getattr(platform_or_model, "model", platform_or_model)
    if not isinstance(model, mujoco.MjModel):
        raise ConfigurationError(
            f"render needs a Platform or a mujoco.MjModel, got {type(platform_or_model)!r}")
    return model


def _joint_qadr(model) -> np.ndarray:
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


class _PoseRenderer:
    """Draws the model with its gimbal joints at given angles (one renderer, one MjData)."""
    def __init__(self, model, width, height, camera):
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
            raise ConfigurationError(f"camera={camera!r} is not a camera of the model")
        self.model, self.camera = model, camera
        self.data = mujoco.MjData(model)
        self.qadr = _joint_qadr(model)
        self.renderer = offscreen_renderer(model, width, height)

    def __call__(self, q) -> np.ndarray:
        self.data.qpos[self.qadr] = q
        mujoco.mj_forward(self.model, self.data)
        self.renderer.update_scene(self.data, camera=self.camera)
        return self.renderer.render().copy()

    def close(self):
        self.renderer.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _render_joint_poses(model, q, width, height, camera):
    with _PoseRenderer(model, width, height, camera) as draw:
        return [draw(qk) for qk in q]


def _deg(att_rad) -> str:
    r, p, h = (math.degrees(a) for a in att_rad)
    return f"[{r:.0f}, {p:.0f}, {h:.0f}] deg"


def _caption(img, left: str, right: str = ""):
    """The image as a PIL RGB image with a black caption bar on top (size scales with it)."""
    from PIL import Image, ImageDraw

    tile = Image.fromarray(img)
    w, h = tile.size
    font = max(10, round(h / 24))
    draw = ImageDraw.Draw(tile)
    draw.rectangle([0, 0, w, round(1.7 * font)], fill=(0, 0, 0))
    pad = round(0.3 * font)
    draw.text((pad, pad), left, fill=(255, 255, 255), font_size=font)
    if right:
        draw.text((w - pad, pad), right, fill=(255, 255, 255), font_size=font, anchor="ra")
    return tile


def _centiseconds(durations_s) -> list[int]:
    """GIF delays (ms, whole centiseconds, >= 10 ms) with no drift: cumulative rounding."""
    ends = np.rint(np.cumsum(durations_s) * 100.0)
    cs = np.diff(ends, prepend=0.0)
    return [10 * max(1, int(c)) for c in cs]


def _progress(progress: bool, total: int, desc: str, unit: str, delay: float = 0.0):
    return progress_bar(total=total, desc=desc, unit=unit, enabled=progress, delay=delay)


def _positive_int(name, value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ConfigurationError(f"{name}={value!r} must be a positive integer")
    return int(value)


@dataclass(frozen=True)
class GifOptions:
    """How :func:`render_schedule` plays a GIF.

    Attributes
    ----------
    fps : float
        Playback frame rate, frames per second (at most :data:`MAX_GIF_FPS`).
    stride : int or None
        Draw every ``stride``-th IMU sample of the slews. None: ``round(imu_rate_hz / fps)``,
        the slews play in (about) real time.
    dwell_s : float
        Playback time of the still of each settled stop (and of the start), s.

    Raises
    ------
    ConfigurationError
        If ``fps`` is out of (0, MAX_GIF_FPS], ``stride`` not a positive integer or
        ``dwell_s`` not positive.
    """

    fps: float = 20.0
    stride: int | None = None
    dwell_s: float = 1.0

    def __post_init__(self) -> None:
        if not 0 < self.fps <= MAX_GIF_FPS:
            raise ConfigurationError(f"fps={self.fps!r} must be > 0 and <= {MAX_GIF_FPS:g} "
                                     "(GIF delays are whole centiseconds)")
        if self.stride is not None:
            object.__setattr__(self, "stride", _positive_int("stride", self.stride))
        if not (np.isfinite(self.dwell_s) and self.dwell_s > 0):
            raise ConfigurationError(f"dwell_s={self.dwell_s!r} must be a positive number of "
                                     "seconds")


def render_schedule(stops_attitudes_rad, out_path, *, earth=None, layout=None, platform=None,
                    width: int = 400, height: int = 300, camera: str = DEFAULT_CAMERA,
                    columns: int = 4, gif: GifOptions | None = None, stop_dwells_s=None,
                    dwell_mode: str = "closed", progress: bool = False) -> Path:
    """Slew the gimbal (physics) through a list of stops and save a picture of it.

    Parameters
    ----------
    stops_attitudes_rad : array_like, shape (K, 3)
        (roll, pitch, heading) of each stop, rad.
    out_path : str or Path
        ``*.png``: a contact sheet, one labelled frame per settled stop. ``*.gif``: an
        animation of the slews (see Notes).
    earth, layout
        Passed to :class:`~rrins_mj.sim.physics.platform.Platform` (when ``platform`` is None).
    platform : Platform, optional
        The platform to slew, from its current state (e.g. a scenario's
        :func:`~rrins_mj.sim.simulate.make_platform`); left open. Default: a new
        ``Platform(earth=earth, layout=layout)`` at rest at [0, 0, 0], closed at the end.
    width, height : int
        Frame size, pixels.
    camera : str
        Model camera.
    columns : int
        Contact sheet columns.
    gif : GifOptions or None
        GIF playback (``fps``, ``stride``, ``dwell_s``: the still of each stop); None: the
        defaults.
    stop_dwells_s : array_like, shape (K,), optional
        GIF: simulated dwell at each stop after settling, s (a scenario's ``dwell_s``), run
        with :meth:`~rrins_mj.sim.physics.platform.Platform.dwell` in ``dwell_mode`` as
        :func:`~rrins_mj.sim.simulate.simulate` does, so the captions' times are the log's.
        Default: no dwells.
    dwell_mode : {"closed", "physics"}
        Of those dwells.
    progress : bool
        A tqdm progress bar on stderr: over the frames (GIF), over the stops (PNG, shown
        only if it takes more than a second).

    Returns
    -------
    Path
        ``out_path``.

    Notes
    -----
    Every GIF frame is a simulated state: the start, then per stop every ``stride``-th IMU
    sample of the slew (until every joint is within the platform's ``slew_band_rad`` of the
    target), then the settled state held ``dwell_s``. The settling (sub-``slew_band_rad``
    motion, invisible) and the dwell (the gimbal at rest) are condensed into that still; the
    captions give the simulated time of each frame (of a still: settled to end of dwell).
    All frames share one 256-colour palette (taken from the stills), undithered, so pixels
    that do not change stay the same and the GIF stores only the moving part of each frame.
    """
    from PIL import Image

    out = Path(out_path)
    suffix = out.suffix.lower()
    if suffix not in (".png", ".gif"):
        raise ConfigurationError(f"out_path={str(out_path)!r} must end with .png or .gif")
    stops = np.atleast_2d(np.asarray(stops_attitudes_rad, dtype=float))
    if stops.ndim != 2 or stops.shape[1] != 3 or len(stops) == 0:
        raise ConfigurationError(f"stops_attitudes_rad must have shape (K, 3), got {stops.shape}")
    width, height = _positive_int("width", width), _positive_int("height", height)
    gif = GifOptions() if gif is None else gif
    if not isinstance(gif, GifOptions):
        raise ConfigurationError(f"gif must be a GifOptions or None, got {type(gif).__name__}")
    fps, stride, dwell_s = gif.fps, gif.stride, gif.dwell_s
    if dwell_mode not in ("closed", "physics"):
        raise ConfigurationError(f"dwell_mode={dwell_mode!r}; choose 'closed' or 'physics'")
    if stop_dwells_s is not None:
        stop_dwells_s = np.asarray(stop_dwells_s, dtype=float)
        if stop_dwells_s.shape != (len(stops),):
            raise ConfigurationError(f"stop_dwells_s must have shape ({len(stops)},) (one "
                                     f"dwell per stop), got {stop_dwells_s.shape}")
    own = platform is None
    if own:
        platform = Platform(earth=earth, layout=layout)
    try:
        if suffix == ".png":
            _contact_sheet(platform, stops, out, width, height, camera, columns, progress)
            return out
        if stride is None:
            stride = max(1, int(round(platform.imu_rate_hz / fps)))
        # the frames: (joint angles, caption left, caption right, playback duration)
        start = frames.dcm_to_attitude(platform.C_bn())
        shots = [(platform.encoder(), f"start: {_deg(start)}", f"t = {platform.time:.2f} s",
                  dwell_s)]
        stills = [0]
        for i, (r, p, h) in enumerate(stops):
            seg = platform.slew_to(*np.degrees((r, p, h)))
            n_slew = int(np.count_nonzero(seg.label == SLEW))
            for j in range(stride - 1, n_slew, stride):
                shots.append((seg.encoder[j], f"slewing to stop {i + 1}: {_deg(stops[i])}",
                              f"t = {seg.t[j]:.2f} s", 1.0 / fps))
            if i == 0 and len(shots) == 1:
                shots.pop()  # no visible first slew: the first stop's still is the start
                stills.pop()
            q, text, t0 = platform.encoder(), f"stop {i + 1}: {_deg(stops[i])}", platform.time
            if stop_dwells_s is None:
                text, when = f"{text}, settled", f"t = {t0:.2f} s"
            else:
                platform.dwell(stop_dwells_s[i], mode=dwell_mode)
                text, when = (f"{text}, dwell {stop_dwells_s[i]:g} s",
                              f"t = {t0:.2f}-{platform.time:.2f} s")
            stills.append(len(shots))
            shots.append((q, text, when, dwell_s))
        bar = _progress(progress, len(shots), f"render {out.name}", "frame")
        tiles: list = [None] * len(shots)
        with bar, _PoseRenderer(platform.model, width, height, camera) as draw:
            def tile(k):
                q, left, right, _ = shots[k]
                img = _caption(draw(q), left, right)
                bar.update()
                return img

            # one palette for every frame, from (up to 16 of) the stills
            sample = [stills[k] for k in
                      np.unique(np.linspace(0, len(stills) - 1, min(16, len(stills))).round()
                                .astype(int))]
            for k in stills:
                tiles[k] = tile(k)
            mosaic = Image.new("RGB", (width, height * len(sample)))
            for row, k in enumerate(sample):
                mosaic.paste(tiles[k], (0, row * height))
            palette = mosaic.quantize(256, method=Image.Quantize.MEDIANCUT)
            for k in stills:
                tiles[k] = tiles[k].quantize(palette=palette, dither=Image.Dither.NONE)
            for k in range(len(shots)):
                if tiles[k] is None:
                    tiles[k] = tile(k).quantize(palette=palette, dither=Image.Dither.NONE)
        out.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(out) as tmp:
            tiles[0].save(tmp, format="GIF", save_all=True, append_images=tiles[1:], loop=0,
                          optimize=True, duration=_centiseconds([s[3] for s in shots]))
        return out
    finally:
        if own:
            platform.close()


def _contact_sheet(platform, stops, out, width, height, camera, columns, progress):
    """One captioned frame per settled stop, ``columns`` per row."""
    from PIL import Image

    cols = max(1, min(int(columns), len(stops)))
    rows = int(math.ceil(len(stops) / cols))
    # empty cells dark, like the scene
    sheet = Image.new("RGB", (cols * width, rows * height), (24, 28, 36))
    bar = _progress(progress, len(stops), f"render {out.name}", "stop", delay=1.0)
    with bar, _PoseRenderer(platform.model, width, height, camera) as draw:
        for i, (r, p, h) in enumerate(stops):
            platform.slew_to(*np.degrees((r, p, h)))
            tile = _caption(draw(platform.encoder()), f"stop {i + 1}: {_deg(stops[i])}")
            sheet.paste(tile, ((i % cols) * width, (i // cols) * height))
            bar.update()
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out) as tmp:
        sheet.save(tmp, format="PNG")
