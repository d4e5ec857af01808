"""Recorded IMU logs in and out: CSV (and HDF5 with the optional ``h5py``), sensor layouts.

CSV format (an optional metadata block, one header row, then one row per sample; ``#`` starts
a comment line)::

    # rrins-mj IMU log, format 1
    # kind: "increments"
    # axes: [[0.9428, 0, -0.3333], ...]
    # ...
    t_s, gyro_1, ..., gyro_n, accel_1, ..., accel_n [, stop, label, encoder_outer,
    encoder_middle, encoder_inner]

``t_s`` is the end of each sample's interval (s, strictly increasing); the sensors are in the
layout's order. ``kind = "increments"``: rad and m/s over the interval ending at ``t_s``;
``kind = "rates"``: rad/s and m/s^2 (means over the interval). The first sample's interval is
taken as long as the second's. The optional columns: ``stop`` the stop number (1-based),
``label`` 0 slew, 1 settle, 2 dwell (default: every sample is a dwell of stop 1), the gimbal's
encoder angles in rad. A recorded log has no truth (``C_bn`` is NaN) and needs none.

The metadata block: comment lines before the header, after a first line that starts
``# rrins-mj IMU log``; each further line is ``# key: value`` with the value in JSON and SI
units (any other comment line is a comment). The keys, all optional, are those of
:data:`STATED_KEYS`: ``kind``; ``layout`` (its name); ``axes`` (n, 3), each sensor's sensing
axis in the body frame; ``sites_m`` (n, 3), each accelerometer's site (lever arm) from the
IMU's reference point, body frame, m; ``imu_rate_hz``; ``earth``, the site (the keys of
:meth:`~rrins_mj.core.earth.Earth.to_dict`: ``latitude_rad``, ``gravity_mps2``, ``rate_radps``,
optionally ``height_m`` and ``name``); ``accel_noise_mps2``, ``gyro_noise_radps`` (n,), the
sensors' stated per-sample white-noise std; ``slew_time_s``, ``settle_time_s`` (K,), per stop.
:func:`write_imu_csv` writes every one the log has, so that a log written and read back gives
every estimator the same answer and 1-sigma; a file without the block (a recorder's) needs its
layout and kind from the caller, and its site from whatever uses the log. Given with such a
file, a layout or kind must agree with the file's.

Layouts: a name (``tetrahedron``, ``dodecahedron``, ``cone``, ``triad``) or a CSV of the
``n x 3`` axis matrix (one sensing axis per row, body frame x right, y forward, z up), with an
optional header row and optionally three more columns: each sensor's site (where its
accelerometer sits) from the IMU's reference point, m.

HDF5 (``pip install rrins-mj[hdf5]``): datasets ``t_s`` (N,), ``gyro`` and ``accel``
(N, n), optionally ``stop``, ``label`` (N,) and ``encoder`` (N, 3); the root attribute
``kind``, and the other keys of the CSV metadata block as root attributes (arrays as arrays,
``earth`` as a JSON string). Every problem is one
:class:`~rrins_mj.core.exceptions.ConfigurationError` naming the file, the line or column and
what is allowed.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable, Sequence
from pathlib import Path
from types import ModuleType
from typing import Any, Literal, TypeAlias, get_args

import numpy as np
from numpy.typing import ArrayLike

from rrins_mj.core.earth import Earth
from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.geometry import LAYOUTS, SensorLayout, get_layout
from rrins_mj.core.units import G0
from rrins_mj.io.files import PathArg, atomic_path, output_file
from rrins_mj.io.log import DWELL, ENCODER_COLUMNS, LABEL_NAMES, ImuLog
from rrins_mj.io.resources import package_version

__all__ = ["KINDS", "LOG_SUFFIXES", "STATED_KEYS", "load_log", "read_imu_csv", "read_imu_hdf5",
           "read_layout_csv", "resolve_layout", "stated_metadata", "write_imu_csv",
           "write_imu_hdf5"]

#: What the sensor columns hold: increments (rad, m/s per interval) or rates (rad/s, m/s^2).
LogKind = Literal["increments", "rates"]
#: The kinds, as :data:`LogKind` lists them.
KINDS: tuple[LogKind, ...] = get_args(LogKind)
#: A sensor layout as the readers take it: a name, a layout CSV, a SensorLayout, (n, 3) axes.
LayoutSpec: TypeAlias = "str | Path | SensorLayout | ArrayLike"
#: Suffixes of the log files :func:`load_log` reads.
LOG_SUFFIXES = {".npz": "npz", ".csv": "csv", ".h5": "hdf5", ".hdf5": "hdf5"}
_ENCODER = ENCODER_COLUMNS
_OPTIONAL = ("stop", "label") + _ENCODER
#: Largest gap between samples, in median sample intervals, before the log is refused.
MAX_GAP = 5.0
#: The first line of a CSV log's metadata block.
MARKER = "# rrins-mj IMU log, format 1"
#: The keys of the metadata a CSV or HDF5 log carries (module docstring), in writing order.
STATED_KEYS = ("kind", "layout", "axes", "sites_m", "imu_rate_hz", "earth",
               "accel_noise_mps2", "gyro_noise_radps", "slew_time_s", "settle_time_s")
#: How far the stated sample rate may be from the one of the times (relative).
RATE_TOLERANCE = 0.01


# ------------------------------------------------------------------------------ layouts
def read_layout_csv(path: PathArg) -> tuple[SensorLayout, np.ndarray | None]:
    """A sensor layout from a CSV of its axis matrix (module docstring).

    Returns
    -------
    layout : SensorLayout
        Named after the file.
    sites_b : ndarray, shape (n, 3), or None
        The sites, m, when the file has six columns.
    """
    path = Path(path)
    text = _read_text(path, "layout")
    rows = [r for r in (line.split("#", 1)[0].strip() for line in text.splitlines()) if r]
    if rows and not _numeric(rows[0].split(",")[0]):
        rows = rows[1:]                                     # a header row
    if not rows:
        raise ConfigurationError(f"{path}: the layout file has no rows; give one sensing axis "
                                 "per row (x, y, z in the body frame)")
    try:
        A = np.array([[float(v) for v in r.split(",")] for r in rows])
    except ValueError:
        raise ConfigurationError(f"{path}: every layout row must be 3 numbers (axis x, y, z) "
                                 "or 6 (axis, then the site in m), comma-separated") from None
    if A.ndim != 2 or A.shape[1] not in (3, 6):
        raise ConfigurationError(f"{path}: layout rows must all have 3 columns (the axis) or "
                                 "6 (axis, then the site in m)")
    try:
        layout = SensorLayout(A[:, :3], name=path.stem)
    except ConfigurationError as exc:
        raise ConfigurationError(f"{path}: {exc}") from None
    sites = A[:, 3:] if A.shape[1] == 6 else None
    if sites is not None and not np.all(np.isfinite(sites)):
        raise ConfigurationError(f"{path}: the sites must be finite numbers (m)")
    return layout, sites


def resolve_layout(spec: LayoutSpec | None) -> tuple[SensorLayout, np.ndarray | None]:
    """A layout and its sites (or None) from a name, a layout CSV, a SensorLayout or axes."""
    if isinstance(spec, (str, Path)) and str(spec) not in LAYOUTS:
        p = Path(spec)
        if p.suffix.lower() == ".csv" or p.exists():
            return read_layout_csv(p)
        raise ConfigurationError(f"unknown layout {str(spec)!r}: give one of {sorted(LAYOUTS)} "
                                 "or a CSV file of the n x 3 axis matrix")
    return get_layout(str(spec) if isinstance(spec, Path) else spec), None


# ------------------------------------------------------------------------------ metadata
def stated_metadata(log: ImuLog, kind: LogKind) -> dict[str, Any]:
    """What a log written as CSV or HDF5 states about itself (module docstring).

    Parameters
    ----------
    log : ImuLog
    kind : {"increments", "rates"}
        What the file's sensor columns hold.

    Returns
    -------
    dict
        The keys of :data:`STATED_KEYS` that the log has, as plain (JSON) values in SI:
        ``axes`` and ``sites_m`` (n, 3) lists, ``earth`` a dict, the noise (n,) lists, the
        slew and settle times (K,) lists.
    """
    _check_kind(kind)
    m = log.meta
    out: dict[str, Any] = {"kind": kind}
    if isinstance(m.get("layout"), str):
        out["layout"] = m["layout"]
    if log.axes is not None:
        out["axes"] = log.axes.tolist()
    if m.get("sites_m") is not None:
        out["sites_m"] = np.asarray(m["sites_m"], float).tolist()
    out["imu_rate_hz"] = log.rate_hz
    if m.get("earth") is not None:
        out["earth"] = dict(m["earth"])
    err = m.get("errors") or {}
    if "accel_noise" in err and "gyro_noise" in err:
        for key, name in (("accel_noise", "accel_noise_mps2"), ("gyro_noise", "gyro_noise_radps")):
            out[name] = np.broadcast_to(np.asarray(err[key], float), (log.n_sensors,)).tolist()
    out["slew_time_s"] = np.asarray(log.slew_time_s, float).tolist()
    out["settle_time_s"] = np.asarray(log.settle_time_s, float).tolist()
    return out


def _csv_block(stated: dict[str, Any]) -> str:
    """The CSV metadata block of :func:`stated_metadata` (one ``# key: JSON`` line each)."""
    lines = [MARKER + " (python -m pydoc rrins_mj.io.imu_files)"]
    lines += [f"# {k}: {json.dumps(stated[k])}" for k in STATED_KEYS if k in stated]
    return "\n".join(lines)


def _parse_csv_block(path: Path, comments: Sequence[tuple[int, str]]) -> dict[str, Any]:
    """The metadata block among the comment lines ``(line number, text)`` before the header;
    {} when the file has none."""
    if not comments or not comments[0][1].lstrip().startswith(MARKER[:17]):
        return {}
    m = re.search(r"format (\d+)", comments[0][1])
    if m is None or int(m.group(1)) != 1:
        raise ConfigurationError(f"{path}: line {comments[0][0]}: an rrins-mj IMU log of "
                                 "another format than 1; this rrins-mj reads format 1")
    out: dict[str, Any] = {}
    for no, text in comments[1:]:
        m = re.fullmatch(r"#\s*(\w+)\s*:\s*(.*?)\s*", text)
        if m is None or m.group(1) not in STATED_KEYS:
            continue                                        # a comment
        key = m.group(1)
        if key in out:
            raise ConfigurationError(f"{path}: line {no}: {key} is stated twice")
        try:
            out[key] = json.loads(m.group(2))
        except ValueError:
            raise ConfigurationError(f"{path}: line {no}: the value of {key} is not JSON "
                                     f"({m.group(2)[:40]!r})") from None
    return out


def _array(source: Path, key: str, value: Any, shape: tuple[int, ...],
           finite: bool = True) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        a = None
    if a is None or a.shape != shape or (finite and not np.all(np.isfinite(a))):
        raise ConfigurationError(f"{source}: {key} must be {shape} "
                                 f"{'finite ' if finite else ''}numbers (SI), as the log has "
                                 f"{shape[0]} {'stops' if key.endswith('time_s') else 'sensors'}")
    return a


def _layout_and_kind(source: Path, spec: LayoutSpec | None, kind: str | None,
                     stated: dict[str, Any]) -> tuple[SensorLayout, np.ndarray | None, LogKind]:
    """The layout (with the layout file's sites, or None) and kind of a log: the caller's, else
    the file's; both given, they must agree."""
    file_kind = stated.get("kind")
    if file_kind is not None:
        if file_kind not in KINDS:
            raise ConfigurationError(f"{source} states kind = {file_kind!r}; allowed: "
                                     f"{', '.join(KINDS)}")
        if kind is not None and kind != file_kind:
            raise ConfigurationError(f"{source} says kind = {file_kind!r}, not {kind!r}")
        kind = file_kind
    if kind is None:
        raise ConfigurationError(f"{source}: say what the sensor columns hold: --kind "
                                 "increments (rad, m/s per interval) or --kind rates "
                                 "(rad/s, m/s^2)")
    _check_kind(kind)
    log_kind: LogKind = "increments" if kind == "increments" else "rates"
    file_lay = None
    if stated.get("axes") is not None:
        try:
            A = np.asarray(stated["axes"], dtype=float)
        except (TypeError, ValueError):
            A = np.zeros(0)
        if A.ndim != 2 or A.shape[1] != 3 or not np.all(np.isfinite(A)):
            raise ConfigurationError(f"{source}: axes must be (n, 3) finite numbers, one "
                                     "sensing axis per sensor")
        try:
            file_lay = SensorLayout(A, name=str(stated.get("layout") or "custom"))
        except ConfigurationError as exc:
            raise ConfigurationError(f"{source}: axes: {exc}") from None
    if spec is None:
        if file_lay is None:
            raise ConfigurationError(f"{source}: a recorded log needs its sensor layout "
                                     f"(--layout {'|'.join(sorted(LAYOUTS))} or a CSV of the "
                                     "n x 3 axes)")
        return file_lay, None, log_kind
    lay, sites = resolve_layout(spec)
    if file_lay is not None and (lay.H.shape != file_lay.H.shape
                                 or not np.allclose(lay.H, file_lay.H, atol=1e-9)):
        raise ConfigurationError(f"{source} states other sensor axes than the {lay.name} "
                                 "layout; leave --layout out (the file carries its axes)")
    return lay, sites, log_kind


def _stated_meta(source: Path, stated: dict[str, Any], n: int, K: int,
                 median_dt: float) -> dict[str, Any]:
    """The log metadata of a file's stated keys, each checked (sites, rate, Earth, noise,
    slew and settle times)."""
    meta: dict[str, Any] = {}
    if stated.get("sites_m") is not None:
        meta["sites_m"] = _array(source, "sites_m", stated["sites_m"], (n, 3)).tolist()
    rate = stated.get("imu_rate_hz")
    if rate is not None:
        if isinstance(rate, bool) or not isinstance(rate, (int, float)) or \
                not (math.isfinite(rate) and rate > 0):
            raise ConfigurationError(f"{source}: imu_rate_hz = {rate!r} must be a positive "
                                     "number of Hz")
        if abs(rate * median_dt - 1.0) > RATE_TOLERANCE:
            raise ConfigurationError(f"{source}: imu_rate_hz = {rate:g} but the times are "
                                     f"{1.0 / median_dt:.6g} Hz apart; the rate must match "
                                     "the times")
        meta["imu_rate_hz"] = float(rate)
    if stated.get("earth") is not None:
        try:
            Earth.from_dict(stated["earth"])
        except ConfigurationError as exc:
            raise ConfigurationError(f"{source}: earth: {exc}") from None
        meta["earth"] = dict(stated["earth"])
    noise = [stated.get(k) for k in ("accel_noise_mps2", "gyro_noise_radps")]
    if (noise[0] is None) != (noise[1] is None):
        raise ConfigurationError(f"{source}: state both accel_noise_mps2 and "
                                 "gyro_noise_radps, or neither")
    if noise[0] is not None:
        sf, sw = (_array(source, k, v, (n,)) for k, v in
                  zip(("accel_noise_mps2", "gyro_noise_radps"), noise, strict=True))
        if np.any(sf < 0) or np.any(sw < 0):
            raise ConfigurationError(f"{source}: the noise stds must be >= 0")
        meta["errors"] = {"accel_noise": sf.tolist(), "gyro_noise": sw.tolist()}
    for key in ("slew_time_s", "settle_time_s"):
        if stated.get(key) is not None:
            meta[key] = _array(source, key, stated[key], (K,), finite=False)
    return meta


# ------------------------------------------------------------------------------ helpers
def _numeric(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def _read_text(path: Path, what: str) -> str:
    if not path.exists():
        raise ConfigurationError(f"{path}: no such file")
    if path.is_dir():
        raise ConfigurationError(f"{path} is a directory, not a {what} file")
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise ConfigurationError(f"{path} is not a text (UTF-8) CSV file") from None


def _check_kind(kind: str) -> None:
    if kind not in KINDS:
        raise ConfigurationError(f"kind = {kind!r} is not allowed: the sensor columns hold "
                                 "'increments' (rad, m/s per interval) or 'rates' "
                                 "(rad/s, m/s^2)")


def _header_columns(path: Path, names: list[str], n: int, layout_name: str) -> list[str]:
    if not names or names[0] != "t_s":
        raise ConfigurationError(f"{path}: the header must start with t_s (sample end time, "
                                 f"s), got {names[:1]}")
    sensors = [f"gyro_{i}" for i in range(1, n + 1)] + [f"accel_{i}" for i in range(1, n + 1)]
    found_g = [c for c in names if re.fullmatch(r"gyro_\d+", c)]
    found_a = [c for c in names if re.fullmatch(r"accel_\d+", c)]
    if len(found_g) != n or len(found_a) != n:
        raise ConfigurationError(
            f"{path}: the header has {len(found_g)} gyro and {len(found_a)} accel columns, "
            f"the {layout_name} layout has {n} sensors of each kind (gyro_1..gyro_{n}, "
            f"accel_1..accel_{n})")
    if names[1:1 + 2 * n] != sensors:
        raise ConfigurationError(f"{path}: after t_s the header must be {', '.join(sensors)} "
                                 "in this order (the layout's sensor order)")
    extra = names[1 + 2 * n:]
    bad = [c for c in extra if c not in _OPTIONAL]
    if bad or len(set(extra)) != len(extra):
        raise ConfigurationError(f"{path}: unknown or repeated column(s) {bad or extra} in the "
                                 f"header; after the sensors only {', '.join(_OPTIONAL)} may "
                                 "follow")
    enc = [c for c in extra if c in _ENCODER]
    if enc and len(enc) != 3:
        raise ConfigurationError(f"{path}: give all three encoder columns "
                                 f"({', '.join(_ENCODER)}) or none")
    return extra


def _parse_rows(path: Path, text_lines: Sequence[str], first_line: int,
                ncol: int) -> np.ndarray:
    try:
        data = np.loadtxt(text_lines, delimiter=",", ndmin=2, dtype=float)
    except ValueError as exc:
        msg = str(exc)
        m = re.search(r"from (\d+) to (\d+) at row (\d+)", msg)
        if m:
            row = int(m.group(3))
            raise ConfigurationError(f"{path}: line {first_line + row - 1} has {m.group(2)} "
                                     f"columns, the header {ncol}") from None
        m = re.search(r"could not convert string '([^']*)' to float64 at row (\d+), column "
                      r"(\d+)", msg)
        if m:
            raise ConfigurationError(f"{path}: line {first_line + int(m.group(2))}, column "
                                     f"{m.group(3)}: {m.group(1)!r} is not a number") from None
        raise ConfigurationError(f"{path}: not a numeric CSV ({' '.join(msg.split())[:120]})"
                                 ) from None
    if data.shape[1] != ncol:
        raise ConfigurationError(f"{path}: the rows have {data.shape[1]} columns, the header "
                                 f"{ncol}")
    return data


def _build_log(source: Path, t: np.ndarray, gyro_cols: np.ndarray, accel_cols: np.ndarray,
               kind: str, layout: SensorLayout, sites: np.ndarray | None,
               extra_cols: dict[str, np.ndarray], stated: dict[str, Any],
               line_of: Callable[[int], int] | None = None) -> ImuLog:
    """ImuLog from the columns of a recorded file (shared by the CSV and HDF5 readers);
    ``stated`` is the file's metadata (module docstring), ``sites`` the caller's (which win)."""
    def where(i: int) -> str:
        return f"line {line_of(i)}" if line_of else f"sample {i + 1}"
    if t.size < 2:
        raise ConfigurationError(f"{source}: the log has {t.size} sample(s); at least 2 are "
                                 "needed")
    bad_t = ~np.isfinite(t)
    if np.any(bad_t):
        raise ConfigurationError(f"{source}: {where(int(np.argmax(bad_t)))}: t_s is not a "
                                 "finite number")
    d = np.diff(t)
    if np.any(d <= 0):
        i = int(np.argmax(d <= 0)) + 1
        raise ConfigurationError(f"{source}: {where(i)}: t_s = {t[i]!r} does not increase "
                                 f"(previous {t[i - 1]!r}); times must be strictly increasing")
    for name, X in (("gyro", gyro_cols), ("accel", accel_cols)):
        bad = ~np.isfinite(X)
        if np.any(bad):
            i, j = np.argwhere(bad)[0]
            raise ConfigurationError(f"{source}: {where(int(i))}: {name}_{j + 1} = {X[i, j]!r} "
                                     "is not a finite number (NaN or inf: a dropout?); fill "
                                     "or cut such samples before use")
    med = float(np.median(d))
    if np.any(d > MAX_GAP * med):
        i = int(np.argmax(d > MAX_GAP * med)) + 1
        raise ConfigurationError(f"{source}: {where(i)}: a gap of {d[i - 1]:.6g} s after "
                                 f"t = {t[i - 1]:.6g} s ({d[i - 1] / med:.1f} sample intervals)"
                                 ": the log must be continuous; split it there")
    dt = np.r_[d[0], d]
    rate = stated.get("imu_rate_hz")
    if isinstance(rate, (int, float)) and not isinstance(rate, bool) and rate > 0 and \
            np.allclose(d, 1.0 / rate, rtol=1e-9, atol=0.0):
        dt = np.full(t.size, 1.0 / rate)    # uniform: the stated interval, not the rounding
    if kind == "increments":                # of differences of the times
        dtheta, dvel = gyro_cols, accel_cols
        gyro, accel = gyro_cols / dt[:, None], accel_cols / dt[:, None]
    else:
        gyro, accel = gyro_cols, accel_cols
        dtheta, dvel = gyro_cols * dt[:, None], accel_cols * dt[:, None]
    # the median magnitude of the samples' specific force: a log that turns through stops
    # (a calibration schedule) averages the vector itself towards zero
    f = float(np.median(np.linalg.norm(accel @ layout.pinv.T, axis=1)))
    if not 4.0 < f < 25.0:
        other = f * med if kind == "increments" else f / med
        hint = (f"; read as '{'rates' if kind == 'increments' else 'increments'}' it would "
                f"be {other:.3g} m/s^2: is --kind right?") if 4.0 < other < 25.0 else \
            " (accelerometers in g, or the wrong layout?)"
        raise ConfigurationError(f"{source}: the median specific force is {f:.3g} m/s^2, far "
                                 f"from gravity (~{G0:.1f} m/s^2) for kind '{kind}'{hint}")
    N = t.size
    label = np.full(N, DWELL, dtype=np.int8)
    stop = np.zeros(N, dtype=np.int16)
    enc = np.full((N, 3), np.nan)
    if "stop" in extra_cols:
        s = extra_cols["stop"]
        if not (np.all(np.isfinite(s)) and np.all(s == np.round(s)) and s.min() >= 1
                and s.max() <= 32767):
            raise ConfigurationError(f"{source}: column stop must hold stop numbers 1, 2, ... "
                                     "(integers)")
        stop = (s - 1).astype(np.int16)
    if "label" in extra_cols:
        lab = extra_cols["label"]
        if not np.all(np.isin(lab, list(LABEL_NAMES))):
            raise ConfigurationError(f"{source}: column label must hold "
                                     + ", ".join(f"{k} ({v})" for k, v in LABEL_NAMES.items()))
        label = lab.astype(np.int8)
    if "encoder" in extra_cols:
        enc = np.asarray(extra_cols["encoder"], float)
        if not np.all(np.isfinite(enc)):
            raise ConfigurationError(f"{source}: the encoder angles must be finite numbers "
                                     "(rad)")
    K = int(stop.max()) + 1
    meta: dict[str, Any] = {"package": "rrins-mj", "version": package_version(),
                            "source": str(source),
            "kind": kind, "imu_rate_hz": 1.0 / med, "axes": layout.H.tolist(),
            "layout": layout.name,
            "units": {"t": "s", "gyro": "rad/s", "accel": "m/s^2", "dtheta": "rad",
                      "dvel": "m/s", "encoder": "rad"}}
    more = _stated_meta(source, stated, layout.n, K, med)
    slew, settle = more.pop("slew_time_s", np.zeros(K)), more.pop("settle_time_s", np.zeros(K))
    meta.update(more)
    if sites is not None:
        meta["sites_m"] = np.asarray(sites, float).tolist()
    return ImuLog(t=t, gyro=gyro, accel=accel, dtheta=dtheta, dvel=dvel, encoder=enc,
                  C_bn=np.full((N, 3, 3), np.nan), label=label, stop_index=stop,
                  slew_time_s=slew, settle_time_s=settle, meta=meta)


# ------------------------------------------------------------------------------ CSV
def read_imu_csv(path: PathArg, *, layout: LayoutSpec | None = None,
                 kind: LogKind | None = None, sites_b: ArrayLike | None = None) -> ImuLog:
    """Read a recorded IMU log from CSV (module docstring).

    Parameters
    ----------
    path : path-like
    layout : str, path-like, SensorLayout or (n, 3) array, optional
        A layout name or a layout CSV (whose sites, if it has them, are used); default: the
        axes the file states (an error when it states none).
    kind : {"increments", "rates"}, optional
        What the sensor columns hold; default: the file's ``kind``.
    sites_b : ndarray, shape (n, 3), optional
        Accelerometer sites from the IMU's reference point, body frame, m (overrides the
        layout file's and the file's own).

    Returns
    -------
    ImuLog
        Rates and increments both filled; ``C_bn`` NaN (no truth); ``meta`` with
        ``imu_rate_hz`` (stated, else from the median interval), ``axes``, ``layout``,
        ``kind``, ``source``, and what the file states or the caller gives: ``sites_m``,
        ``earth``, the stated noise (``errors.accel_noise``, ``errors.gyro_noise``).

    Raises
    ------
    ConfigurationError
        A missing or unreadable file; no layout or kind given or stated, or one that
        disagrees with the file's; a metadata value that is not JSON or not of its shape; a
        header that is not ``t_s, gyro_1..n, accel_1..n`` for the layout; a row with the
        wrong number of columns or a value that is not a number; NaN or inf; times not
        strictly increasing or with a gap; a median specific force far from gravity (wrong
        ``kind`` or units).
    """
    if kind is not None:
        _check_kind(kind)
    path = Path(path)
    text = _read_text(path, "CSV log")
    lines = text.splitlines()
    header_at = next((i for i, ln in enumerate(lines) if ln.strip() and
                      not ln.lstrip().startswith("#")), None)
    if header_at is None:
        raise ConfigurationError(f"{path}: the file is empty (a header row t_s, gyro_1, ... "
                                 "is needed)")
    stated = _parse_csv_block(path, [(i + 1, ln.strip()) for i, ln in
                                     enumerate(lines[:header_at]) if ln.strip()])
    lay, sites, kind = _layout_and_kind(path, layout, kind, stated)
    if sites_b is not None:
        sites = np.asarray(sites_b, float)
    names = [c.strip() for c in lines[header_at].split(",")]
    if names and _numeric(names[0]):
        raise ConfigurationError(f"{path}: line {header_at + 1} is data, not a header; the "
                                 "first row must name the columns (t_s, gyro_1, ..., accel_n)")
    extra = _header_columns(path, names, lay.n, lay.name)
    body = [(i, ln) for i, ln in enumerate(lines[header_at + 1:], start=header_at + 2)
            if ln.strip() and not ln.lstrip().startswith("#")]
    if not body:
        raise ConfigurationError(f"{path}: the file has a header but no samples")
    line_no = np.array([i for i, _ in body])
    data = _parse_rows(path, [ln for _, ln in body], int(line_no[0]), len(names))
    n = lay.n
    cols = {name: data[:, 1 + 2 * n + k] for k, name in enumerate(extra)}
    extra_cols = {k: v for k, v in cols.items() if k in ("stop", "label")}
    if "encoder_outer" in cols:
        extra_cols["encoder"] = np.stack([cols[c] for c in _ENCODER], axis=1)
    return _build_log(path, data[:, 0], data[:, 1:1 + n], data[:, 1 + n:1 + 2 * n], kind, lay,
                      sites, extra_cols, stated, line_of=lambda i: int(line_no[i]))


def _log_columns(log: ImuLog, kind: LogKind) -> tuple[np.ndarray, np.ndarray]:
    _check_kind(kind)
    if kind == "increments":
        return log.dtheta, log.dvel
    return log.gyro, log.accel


def _extras_of(log: ImuLog) -> tuple[bool, bool]:
    multi = log.n_stops > 1 or bool(np.any(log.label != DWELL))
    enc = bool(np.all(np.isfinite(log.encoder)))
    return multi, enc


def write_imu_csv(log: ImuLog, path: PathArg, *, kind: LogKind = "increments") -> Path:
    """Write a log as CSV (module docstring): what a recorder would give, without the truth.

    Numbers are written with 17 significant digits, so :func:`read_imu_csv` reads the same
    values back. The metadata block states what the log has of :data:`STATED_KEYS` (the
    sensing axes, the accelerometer sites, the rate, the site, the stated noise, the slew and
    settle times), so the file alone gives every estimator the answer of the log. The stop and
    label columns are written when the log has several stops (or other labels than dwell),
    the encoder columns when its encoder angles are finite.

    Returns
    -------
    Path
    """
    target = output_file(path, option="csv")
    _check_kind(kind)
    multi, enc = _extras_of(log)
    cols = log.columns(kind, stops=multi, encoder=enc)
    names = list(cols)
    data = np.stack([np.asarray(c, float) for c in cols.values()], axis=1)
    with atomic_path(target) as tmp:
        np.savetxt(tmp, data, delimiter=",", fmt="%.17g",
                   header=_csv_block(stated_metadata(log, kind)) + "\n" + ",".join(names),
                   comments="")
    return target


# ------------------------------------------------------------------------------ HDF5
def _h5py() -> ModuleType:
    try:
        import h5py
    except ImportError:
        raise ConfigurationError("reading or writing HDF5 logs needs h5py: pip install "
                                 "'rrins-mj[hdf5]' (or use CSV)") from None
    return h5py


def read_imu_hdf5(path: PathArg, *, layout: LayoutSpec | None = None,
                  kind: LogKind | None = None, sites_b: ArrayLike | None = None) -> ImuLog:
    """Read a recorded IMU log from HDF5 (module docstring; needs ``h5py``).

    As :func:`read_imu_csv`, with the metadata in the root attributes: ``layout`` and
    ``kind`` default to the file's; given, they must agree with it.
    """
    h5py = _h5py()
    if kind is not None:
        _check_kind(kind)
    path = Path(path)
    if not path.is_file():
        raise ConfigurationError(f"{path}: no such file")
    try:
        fh = h5py.File(path, "r")
    except OSError as exc:
        raise ConfigurationError(f"{path} is not a readable HDF5 file ({exc})") from None
    with fh:
        missing = [k for k in ("t_s", "gyro", "accel") if k not in fh]
        if missing:
            raise ConfigurationError(f"{path}: missing dataset(s) {missing}; an HDF5 log holds "
                                     "t_s (N,), gyro (N, n), accel (N, n)")
        stated = _hdf5_stated(path, fh.attrs)
        t = np.asarray(fh["t_s"], float).reshape(-1)
        g = np.asarray(fh["gyro"], float)
        a = np.asarray(fh["accel"], float)
        extra: dict[str, np.ndarray] = {}
        for k in ("stop", "label", "encoder"):
            if k in fh:
                extra[k] = np.asarray(fh[k], float)
    lay, sites, kind = _layout_and_kind(path, layout, kind, stated)
    if sites_b is not None:
        sites = np.asarray(sites_b, float)
    n = lay.n
    if g.shape != (t.size, n) or a.shape != (t.size, n):
        raise ConfigurationError(f"{path}: gyro {g.shape} and accel {a.shape} must be "
                                 f"({t.size}, {n}) for the {lay.name} layout")
    if "encoder" in extra and extra["encoder"].shape != (t.size, 3):
        raise ConfigurationError(f"{path}: encoder must be ({t.size}, 3) rad")
    return _build_log(path, t, g, a, kind, lay, sites, extra, stated)


def _hdf5_stated(path: Path, attrs: Any) -> dict[str, Any]:
    """The metadata keys among an HDF5 file's root attributes (``earth`` a JSON string)."""
    out: dict[str, Any] = {}
    for key in STATED_KEYS:
        if key not in attrs:
            continue
        v = attrs[key]
        if isinstance(v, bytes):
            v = v.decode()
        if key == "earth":
            try:
                v = json.loads(str(v))
            except ValueError:
                raise ConfigurationError(f"{path}: the earth attribute is not JSON") from None
        elif isinstance(v, np.ndarray):
            v = v.tolist()
        elif isinstance(v, np.generic):
            v = v.item()
        out[key] = v
    return out


def write_imu_hdf5(log: ImuLog, path: PathArg, *, kind: LogKind = "increments") -> Path:
    """Write a log as HDF5 (module docstring; needs ``h5py``), without the truth; the root
    attributes carry what :func:`write_imu_csv`'s metadata block does."""
    h5py = _h5py()
    target = output_file(path, option="hdf5")
    g, a = _log_columns(log, kind)
    multi, enc = _extras_of(log)
    stated = stated_metadata(log, kind)
    with atomic_path(target) as tmp:
        with h5py.File(tmp, "w") as fh:
            for key, value in stated.items():
                fh.attrs[key] = json.dumps(value) if key == "earth" else value
            fh["t_s"] = log.t
            fh["gyro"] = g
            fh["accel"] = a
            if multi:
                fh["stop"] = log.stop_index + 1
                fh["label"] = log.label
            if enc:
                fh["encoder"] = log.encoder
    return target


# ------------------------------------------------------------------------------ any
def load_log(path: PathArg, *, layout: LayoutSpec | None = None, kind: LogKind | None = None,
             sites_b: ArrayLike | None = None) -> ImuLog:
    """A log from ``.npz`` (``rrins-mj simulate``), ``.csv`` or ``.h5``/``.hdf5``.

    A recorded log (CSV, HDF5) needs ``layout`` and ``kind`` unless the file states them
    (as :func:`write_imu_csv` and :func:`write_imu_hdf5` do); an ``.npz`` log carries its own.
    Given with a log that states its own, a ``layout`` or ``kind`` must agree.
    """
    p = Path(path)
    fmt = LOG_SUFFIXES.get(p.suffix.lower())
    if fmt is None:
        raise ConfigurationError(f"{p}: unknown log format {p.suffix!r}; give a .npz log "
                                 "(rrins-mj simulate), a .csv or an .h5/.hdf5 file")
    if fmt == "npz":
        log = ImuLog.load(p)
        if layout is not None:
            lay, sites = resolve_layout(layout)
            if log.axes is not None and (log.axes.shape != lay.H.shape
                                         or not np.allclose(log.axes, lay.H, atol=1e-9)):
                raise ConfigurationError(f"{p} was made with other sensor axes than the "
                                         f"{lay.name} layout; leave --layout out for .npz logs")
            if sites is not None and sites_b is None:
                sites_b = sites
        if sites_b is not None:
            log.meta["sites_m"] = np.asarray(sites_b, float).tolist()
        return log
    if fmt == "csv":
        return read_imu_csv(p, layout=layout, kind=kind, sites_b=sites_b)
    return read_imu_hdf5(p, layout=layout, kind=kind, sites_b=sites_b)
