"""The IMU log: what a simulation run produced, sample by sample, and its per-stop means.

File format (``ImuLog.save``): one NumPy ``.npz`` archive (no pickles) holding every array
below under its attribute name, plus ``meta_json``: a 0-d string with the JSON metadata
(scenario in the TOML schema, Earth, layout axes, package version, units). ``ImuLog.load``
reads it back bit for bit. Arrays, with N samples, n sensors and K stops::

    t               (N,)      s        sample end time since the start of the run
    gyro            (N, n)    rad/s    gyro outputs (mean rate over the sample interval)
    accel           (N, n)    m/s^2    accelerometer outputs
    dtheta          (N, n)    rad      angle increments (quantised when so configured)
    dvel            (N, n)    m/s      velocity increments
    encoder         (N, 3)    rad      gimbal joint angles (outer, middle, inner)
    C_bn            (N, 3, 3)          true IMU attitude, body to ENU
    label           (N,)      int8     0 slew, 1 settle, 2 dwell
    stop_index      (N,)      int16    index of the stop being approached or held
    slew_time_s     (K,)      s        time from the slew command until the motion entered the band
    settle_time_s   (K,)      s        time from then until settling was detected
    accel_bias_true (N, n)    m/s^2    total true bias (optional: time-varying errors only)
    gyro_bias_true  (N, n)    rad/s
    base_dcm_nm     (N, 3, 3)          true base attitude, base frame to ENU (optional: a
                                       moving base only, as the four base_* arrays)
    base_omega_n    (N, 3)    rad/s    true base angular rate relative to ENU, in ENU
    base_position_n (N, 3)    m        displacement of the base's rotation centre, ENU
    base_velocity_n (N, 3)    m/s      its velocity
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Final, Literal, TypedDict

import numpy as np

from rrins_mj.core.earth import Earth
from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.frames import dcm_to_attitude, orthonormalize
from rrins_mj.core.tables import html_table, require_pandas
from rrins_mj.io.files import PathArg, atomic_path, output_file
from rrins_mj.io.stopmeans import StopMeans, dwell_statistics

__all__ = [
    "SLEW", "SETTLE", "DWELL", "SegmentName", "LABEL_NAMES", "FORMAT_VERSION",
    "ENCODER_COLUMNS", "COLUMN_UNITS", "LogSegment", "ImuLog",
]

#: The sample labels (``ImuLog.label``, int8): a slew, its settling, a dwell.
SLEW: Final = 0
#: Label of a settling sample.
SETTLE: Final = 1
#: Label of a dwell sample.
DWELL: Final = 2
#: What a run of samples of one label is, by name.
SegmentName = Literal["slew", "settle", "dwell"]
#: Each label's name.
LABEL_NAMES: Final[dict[int, SegmentName]] = {SLEW: "slew", SETTLE: "settle", DWELL: "dwell"}
#: Version of the ``.npz`` log format that :meth:`ImuLog.save` writes.
FORMAT_VERSION: Final = 1
#: The gimbal joint angles' columns of a tabular log (CSV, DataFrame), rad.
ENCODER_COLUMNS: Final = ("encoder_outer", "encoder_middle", "encoder_inner")
#: The units of a tabular log's gyro and accel columns, by what they hold.
COLUMN_UNITS: Final = {"increments": ("rad", "m/s"), "rates": ("rad/s", "m/s^2")}

_ARRAYS = ("t", "gyro", "accel", "dtheta", "dvel", "encoder", "C_bn", "label", "stop_index",
           "slew_time_s", "settle_time_s")
_BASE = ("base_dcm_nm", "base_omega_n", "base_position_n", "base_velocity_n")
_OPTIONAL = ("accel_bias_true", "gyro_bias_true") + _BASE
_FLOAT = ("t", "gyro", "accel", "dtheta", "dvel", "encoder", "C_bn", "slew_time_s",
          "settle_time_s") + _OPTIONAL
_INT = ("label", "stop_index")


def _short(exc: BaseException, limit: int = 160) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= limit else text[:limit - 3] + "..."


class LogSegment(TypedDict):
    """A run of samples of one stop and one label (:meth:`ImuLog.segments`)."""

    stop: int           #: the stop's index (0-based)
    label: int          #: :data:`SLEW`, :data:`SETTLE` or :data:`DWELL`
    name: SegmentName   #: the label's name
    start: int          #: first sample
    end: int            #: one past the last sample
    t0: float           #: start of the first sample's interval, s
    t1: float           #: end of the last sample, s


def _check_arrays(path: PathArg, kw: dict[str, Any], meta: dict[str, Any]) -> None:
    """What a log needs to be used: types, shapes, ranges (one error naming the first fault)."""
    for k in _FLOAT:
        a = kw.get(k)
        if a is not None and a.dtype.kind != "f":
            raise ConfigurationError(
                f"{path}: array {k} has dtype {a.dtype}; rrins-mj logs hold floating-point "
                "SI values (convert scaled integer outputs to rad/s and m/s^2 first)")
        if a is not None and a.dtype.itemsize < 4:
            raise ConfigurationError(
                f"{path}: array {k} has dtype {a.dtype}, too coarse for inertial data (half "
                "precision rounds the Earth rate to about 1e-7 rad/s, above the biases); "
                "store float64 (or at least float32)")
        if a is not None and a.dtype != np.float64:
            kw[k] = a.astype(np.float64)
    for k in _INT:
        if kw[k].dtype.kind not in "iu":
            raise ConfigurationError(f"{path}: array {k} has dtype {kw[k].dtype}; it must hold "
                                     "integers")
    t = kw["t"]
    if t.ndim != 1 or t.size == 0:
        raise ConfigurationError(f"{path}: the log has no samples (t has shape {t.shape})")
    if not np.all(np.isfinite(t)) or (t.size > 1 and not np.all(np.diff(t) > 0)):
        raise ConfigurationError(f"{path}: sample times t must be finite and strictly "
                                 "increasing")
    rate = meta.get("imu_rate_hz")
    if rate is not None and (isinstance(rate, bool) or not isinstance(rate, (int, float))
                             or not np.isfinite(rate) or rate <= 0):
        raise ConfigurationError(f"{path}: metadata imu_rate_hz = {rate!r}; the sample rate "
                                 "must be a positive number of Hz")
    bad = np.setdiff1d(np.unique(kw["label"]), list(LABEL_NAMES))
    if bad.size:
        raise ConfigurationError(f"{path}: unknown sample label(s) {bad.tolist()}; labels are "
                                 + ", ".join(f"{k} {v}" for k, v in LABEL_NAMES.items()))
    K = kw["slew_time_s"].shape[0] if kw["slew_time_s"].ndim == 1 else -1
    if K < 1 or kw["settle_time_s"].shape != (K,):
        raise ConfigurationError(f"{path}: slew_time_s {kw['slew_time_s'].shape} and "
                                 f"settle_time_s {kw['settle_time_s'].shape} must both be (K,) "
                                 "with K >= 1 stops")
    si = kw["stop_index"]
    if si.size and (si.min() < 0 or si.max() >= K):
        raise ConfigurationError(f"{path}: stop_index (0-based) runs from {int(si.min())} to "
                                 f"{int(si.max())} but the log has K = {K} stops "
                                 "(slew_time_s); the arrays do not belong together")
    for key in ("errors", "scenario", "earth", "units"):
        if key in meta and not isinstance(meta[key], dict):
            raise ConfigurationError(f"{path}: metadata {key!r} must be a JSON object, got "
                                     f"{type(meta[key]).__name__}")
    errs = meta.get("errors") or {}
    for key in ("accel_bias", "gyro_bias", "accel_noise", "gyro_noise"):
        if key in errs:
            try:
                v = np.asarray(errs[key], dtype=float)
                ok = bool(np.all(np.isfinite(v)))
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise ConfigurationError(f"{path}: metadata errors.{key} must hold finite "
                                         "numbers (SI)")
    axes = meta.get("axes")
    n = kw["gyro"].shape[1] if kw["gyro"].ndim == 2 else None
    if axes is not None:
        try:
            A = np.asarray(axes, dtype=float)
        except (TypeError, ValueError):
            A = None
        if A is None or A.shape != (n, 3) or not np.all(np.isfinite(A)):
            raise ConfigurationError(f"{path}: metadata axes must be ({n}, 3) finite numbers "
                                     "(one sensing axis per sensor)")
    if "earth" in meta:

        try:
            Earth.from_dict(meta["earth"])
        except ConfigurationError as exc:
            raise ConfigurationError(f"{path}: metadata earth: {exc}") from None


def _plain(a: np.ndarray) -> list[float | None]:
    """A vector as JSON numbers, a sensor without data (NaN) as null."""
    return [float(v) if np.isfinite(v) else None for v in np.asarray(a, float)]


def _median_over_stops(std: np.ndarray) -> np.ndarray:
    """Each sensor's median sample std over the stops where it has data; a sensor with data
    at no stop gets the median of the others (it is excluded before anything uses it)."""
    ok = np.isfinite(std)
    med = np.array([np.median(std[ok[:, j], j]) if ok[:, j].any() else np.nan
                    for j in range(std.shape[1])])
    fill = np.isnan(med)
    if fill.any() and not fill.all():
        med[fill] = np.median(med[~fill])
    return med


@dataclass(frozen=True, eq=False)
class ImuLog:
    """A simulated (or recorded) RRINS log; see the module docstring for every array."""
    t: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray
    dtheta: np.ndarray
    dvel: np.ndarray
    encoder: np.ndarray
    C_bn: np.ndarray
    label: np.ndarray
    stop_index: np.ndarray
    slew_time_s: np.ndarray
    settle_time_s: np.ndarray
    accel_bias_true: np.ndarray | None = None
    gyro_bias_true: np.ndarray | None = None
    meta: dict[str, Any] = field(default_factory=dict)
    base_dcm_nm: np.ndarray | None = None
    base_omega_n: np.ndarray | None = None
    base_position_n: np.ndarray | None = None
    base_velocity_n: np.ndarray | None = None

    def __post_init__(self) -> None:
        N = len(self.t)
        n = self.gyro.shape[1] if self.gyro.ndim == 2 else -1
        for name, shape in (("gyro", (N, n)), ("accel", (N, n)), ("dtheta", (N, n)),
                            ("dvel", (N, n)), ("encoder", (N, 3)), ("C_bn", (N, 3, 3)),
                            ("label", (N,)), ("stop_index", (N,))):
            if np.shape(getattr(self, name)) != shape:
                raise ConfigurationError(f"ImuLog.{name} must have shape {shape}, "
                                         f"got {np.shape(getattr(self, name))}")
        for name, shape in (("accel_bias_true", (N, n)), ("gyro_bias_true", (N, n)),
                            ("base_dcm_nm", (N, 3, 3)), ("base_omega_n", (N, 3)),
                            ("base_position_n", (N, 3)), ("base_velocity_n", (N, 3))):
            a = getattr(self, name)
            if a is not None and np.shape(a) != shape:
                raise ConfigurationError(f"ImuLog.{name} must have shape {shape}, "
                                         f"got {np.shape(a)}")

    @property
    def moving_base(self) -> bool:
        """True when the log carries a moving base's true motion."""
        return self.base_dcm_nm is not None

    # ------------------------------------------------------------------ views
    @property
    def n_samples(self) -> int:
        return len(self.t)

    @property
    def n_sensors(self) -> int:
        return self.gyro.shape[1]

    @property
    def n_stops(self) -> int:
        return len(self.slew_time_s)

    @property
    def rate_hz(self) -> float:
        rate = self.meta.get("imu_rate_hz")
        if rate is None:
            if self.n_samples < 2:
                raise ConfigurationError("the log states no imu_rate_hz and has one sample: "
                                         "its rate is unknown")
            return float(1.0 / np.median(np.diff(self.t)))
        return float(rate)

    @property
    def axes(self) -> np.ndarray | None:
        a = self.meta.get("axes")
        return None if a is None else np.asarray(a, dtype=float)

    def white_noise(self) -> tuple[tuple[np.ndarray, np.ndarray], str]:
        """Per-sample white-noise std of every sensor and where it came from.

        Returns
        -------
        noise : (sigma_f (n,), sigma_w (n,))
            m/s^2 and rad/s: the simulated white noise in the metadata, else the median
            over the stops of the dwell samples' standard deviation.
        source : str
            "log metadata (simulated white noise)" or "measured (median dwell sample std)".

        Raises
        ------
        ConfigurationError
            When the log states no noise and its dwells have no spread to measure it from.
        """
        n = self.n_sensors
        err = self.meta.get("errors") or {}
        try:
            sf = np.broadcast_to(np.asarray(err["accel_noise"], float), (n,))
            sw = np.broadcast_to(np.asarray(err["gyro_noise"], float), (n,))
            if np.all(sf > 0) and np.all(sw > 0):
                return (sf, sw), "log metadata (simulated white noise)"
        except (KeyError, TypeError, ValueError):
            pass
        sm = self.stop_means()
        if sm.accel_std is None or sm.gyro_std is None or sm.n_stops == 0:
            raise ConfigurationError("the log states no sensor noise and has no dwell data to "
                                     "measure it from")
        sf, sw = (_median_over_stops(x) for x in (sm.accel_std, sm.gyro_std))
        if not (np.all(sf > 0) and np.all(sw > 0)):
            raise ConfigurationError("the log's dwell samples have zero spread (a noise-free "
                                     "simulation?): a noise model is needed; pass noise=")
        return (sf, sw), "measured (median dwell sample std)"

    def no_data_sensors(self) -> dict[str, list[int]]:
        """The sensors that deliver no finite sample in the dwell of some stop (a dropout that
        lasts), per kind, 0-based: ``{"accel": [...], "gyro": [...]}``."""
        out: dict[str, list[int]] = {"accel": [], "gyro": []}
        dwell = self.label == DWELL
        for kind in out:
            fin = np.isfinite(getattr(self, kind))
            for k in np.unique(self.stop_index[dwell]):
                here = fin[dwell & (self.stop_index == k)]
                out[kind] += [int(j) for j in np.flatnonzero(~here.any(axis=0))
                              if int(j) not in out[kind]]
            out[kind].sort()
        return out

    def segments(self) -> list[LogSegment]:
        """Runs of equal (stop, label), in order (:class:`LogSegment`: stop, label, name,
        start, end, t0, t1)."""
        if self.n_samples == 0:
            return []
        key = self.stop_index.astype(np.int64) * 8 + self.label
        edges = np.flatnonzero(np.diff(key)) + 1
        starts = np.r_[0, edges]
        ends = np.r_[edges, self.n_samples]
        dt = 1.0 / self.rate_hz
        return [{"stop": int(self.stop_index[a]), "label": int(self.label[a]),
                 "name": LABEL_NAMES[int(self.label[a])], "start": int(a), "end": int(b),
                 "t0": float(self.t[a] - dt), "t1": float(self.t[b - 1])}
                for a, b in zip(starts, ends, strict=True)]

    def stop_means(self) -> StopMeans:
        """Means over each stop's dwell samples.

        Returns
        -------
        StopMeans
            accel, gyro (K, n), their sample std, their block-means standard error and the
            gyros' sample covariance (:func:`~rrins_mj.io.stopmeans.dwell_statistics`),
            count, the true C_bn and the encoder angles of each stop (mean over the dwell),
            the dwell length, the axes, and in ``meta`` the true bias per stop (mean over the
            dwell) when the log has it. A sensor without a finite sample in a stop's dwell (a
            dropout that lasts) has NaN means there (:meth:`StopMeans.no_data`), and the
            other sensors' samples count.

        Raises
        ------
        ConfigurationError
            A stop without a dwell, with two, or without a sample where any sensor reads.
        """
        K = self.n_stops
        slices: dict[int, slice] = {}
        for seg in self.segments():
            if seg["label"] == DWELL:
                if seg["stop"] in slices:
                    raise ConfigurationError(f"stop {seg['stop'] + 1} has two separate "
                                             "dwells")
                slices[seg["stop"]] = slice(seg["start"], seg["end"])
        missing = [k for k in range(K) if k not in slices]
        if missing:
            raise ConfigurationError(f"stop(s) {[k + 1 for k in missing]} have no dwell "
                                     "samples in this log")
        count = np.array([slices[k].stop - slices[k].start for k in range(K)])
        rows: dict[int, slice | np.ndarray] = dict(slices)   # the samples of each stop's mean
        # a sensor with no finite sample in a stop's dwell (a dropout that lasts) has no mean
        # there (NaN) and does not make the others' samples count as dropped; elsewhere the
        # samples with a non-finite output (transient dropouts) do not count
        fin_a, fin_g = np.isfinite(self.accel), np.isfinite(self.gyro)
        no_a = np.stack([~fin_a[slices[k]].any(axis=0) for k in range(K)])        # (K, n)
        no_g = np.stack([~fin_g[slices[k]].any(axis=0) for k in range(K)])
        bad = np.zeros(self.n_samples, bool)
        for k in range(K):
            sl = slices[k]
            bad[sl] = ~(np.all(fin_a[sl] | no_a[k], axis=1) & np.all(fin_g[sl] | no_g[k], axis=1))
        dropped = np.array([int(np.count_nonzero(bad[slices[k]])) for k in range(K)])
        empty = [k + 1 for k in range(K) if no_a[k].all() and no_g[k].all()]
        if np.any(dropped) or empty:
            keep = {k: np.flatnonzero(~bad[slices[k]]) + slices[k].start for k in range(K)}
            count = count - dropped
            empty += [k + 1 for k in range(K) if count[k] == 0 and k + 1 not in empty]
            if empty:
                raise ConfigurationError(f"stop(s) {sorted(empty)} have no finite dwell sample "
                                         "(every sample is NaN or inf): the log cannot be used "
                                         "there")
            rows = dict(keep)

        def mean_std(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            m = np.stack([x[rows[k]].mean(axis=0) for k in range(K)])
            std = np.stack([x[rows[k]].std(axis=0, ddof=1) if count[k] > 1
                            else np.zeros(x.shape[1:]) for k in range(K)])
            return m, std

        stats = {kind: [dwell_statistics(getattr(self, kind)[rows[k]]) for k in range(K)]
                 for kind in ("accel", "gyro")}

        def stat(kind: str, key: str) -> np.ndarray:
            return np.stack([d[key] for d in stats[kind]])

        accel, accel_std = stat("accel", "mean"), stat("accel", "std")
        gyro, gyro_std = stat("gyro", "mean"), stat("gyro", "std")
        enc, _ = mean_std(self.encoder)
        C, _ = mean_std(self.C_bn)
        meta: dict[str, Any] = {"rate_hz": self.rate_hz, "dropped_samples": dropped}
        # the true bias per kind: its series when it varies (one kind may, the other not),
        # else the constant of the errors in the metadata
        e = self.meta.get("errors")
        for kind, m in (("accel", accel), ("gyro", gyro)):
            series = getattr(self, f"{kind}_bias_true")
            if series is not None:
                meta[f"{kind}_bias_true"] = mean_std(series)[0]
            elif e is not None and f"{kind}_bias" in e:
                meta[f"{kind}_bias_true"] = np.broadcast_to(np.asarray(e[f"{kind}_bias"]),
                                                            m.shape).copy()
        if ("accel_bias_true" in meta) != ("gyro_bias_true" in meta):
            meta.pop("accel_bias_true", None)
            meta.pop("gyro_bias_true", None)
        if np.all(np.isfinite(C)):
            C = orthonormalize(C)
        else:  # a recorded log: the true attitude is unknown
            C = np.full(C.shape, np.nan)
        return StopMeans(accel=accel, gyro=gyro, count=count, accel_std=accel_std,
                         gyro_std=gyro_std, dcm_true=C, encoder=enc,
                         duration=count / self.rate_hz, axes=self.axes, meta=meta,
                         accel_block_sem=stat("accel", "block_sem"),
                         gyro_block_sem=stat("gyro", "block_sem"),
                         gyro_cov=stat("gyro", "cov"))

    # ------------------------------------------------------------------ tables
    def columns(self, kind: str = "increments", *, stops: bool = True,
                encoder: bool = True) -> dict[str, np.ndarray]:
        """The log as named columns, those of a CSV log (:mod:`rrins_mj.io.imu_files`).

        Parameters
        ----------
        kind : {"increments", "rates"}
            What the sensor columns hold: ``dtheta`` (rad) and ``dvel`` (m/s) per interval,
            or ``gyro`` (rad/s) and ``accel`` (m/s^2).
        stops, encoder : bool
            Include ``stop`` (1-based), ``label`` and the :data:`ENCODER_COLUMNS` (rad).

        Returns
        -------
        dict of str -> ndarray, each shape (N,)
            ``t_s``, ``gyro_1`` .. ``gyro_n``, ``accel_1`` .. ``accel_n`` [, ``stop``,
            ``label``] [, ``encoder_outer``, ``encoder_middle``, ``encoder_inner``].
        """
        if kind not in COLUMN_UNITS:
            raise ConfigurationError(f"kind = {kind!r} is not allowed: the sensor columns hold "
                                     f"{' or '.join(COLUMN_UNITS)}")
        g, a = (self.dtheta, self.dvel) if kind == "increments" else (self.gyro, self.accel)
        out = {"t_s": self.t}
        out.update({f"gyro_{i + 1}": g[:, i] for i in range(self.n_sensors)})
        out.update({f"accel_{i + 1}": a[:, i] for i in range(self.n_sensors)})
        if stops:
            out["stop"] = self.stop_index.astype(np.int64) + 1
            out["label"] = self.label
        if encoder:
            out.update({name: self.encoder[:, j] for j, name in enumerate(ENCODER_COLUMNS)})
        return out

    def to_dataframe(self, kind: str = "increments") -> Any:
        """The log as a pandas DataFrame, one row per sample (needs ``rrins-mj[pandas]``).

        The columns are those of :meth:`columns` (a CSV log's, every optional one included),
        so ``pandas.read_csv(path, comment="#")`` of :func:`~rrins_mj.io.imu_files.write_imu_csv`
        gives the same frame; ``attrs["units"]`` names each column's unit and
        ``attrs["kind"]`` what the sensor columns hold.

        Parameters
        ----------
        kind : {"increments", "rates"}

        Returns
        -------
        pandas.DataFrame, shape (N, 1 + 2 n + 5)
        """
        pd = require_pandas()
        cols = self.columns(kind)
        df = pd.DataFrame(cols)
        g_unit, a_unit = COLUMN_UNITS[kind]
        units = {"t_s": "s", "stop": "", "label": "0 slew, 1 settle, 2 dwell"}
        units.update({c: g_unit if c.startswith("gyro") else a_unit if c.startswith("accel")
                      else "rad" for c in cols if c not in units})
        df.attrs.update({"kind": kind, "units": units})
        return df

    # ------------------------------------------------------------------ files
    def save(self, path: PathArg) -> Path:
        """Write the log as ``.npz`` (arrays + ``meta_json``); see the module docstring."""
        target = Path(path)
        if target.suffix != ".npz":
            target = target.with_suffix(target.suffix + ".npz") if target.suffix else \
                target.with_suffix(".npz")
        output_file(target, option="log")
        # Any: numpy's stub reads **arrays as its keyword allow_pickle
        arrays: dict[str, Any] = {k: np.asarray(getattr(self, k)) for k in _ARRAYS}
        for k in _OPTIONAL:
            if getattr(self, k) is not None:
                arrays[k] = np.asarray(getattr(self, k))
        meta = dict(self.meta, format_version=FORMAT_VERSION)
        arrays["meta_json"] = np.array(json.dumps(meta, sort_keys=True))
        # a unique temporary name, renamed when complete: a crash, a full disk or a second
        # writer of the same path never leaves a truncated or mixed log
        with atomic_path(target, suffix=".npz") as tmp:
            np.savez_compressed(tmp, **arrays)
        return target

    @classmethod
    def load(cls, path: PathArg) -> ImuLog:
        """Read a log written by :meth:`save`.

        Every way a file can fail to be a usable log gives one
        :class:`~rrins_mj.core.exceptions.ConfigurationError` that names the file and the problem:
        missing, a directory, not an ``.npz`` archive (a ``.npy``, a text or pickled file),
        truncated or corrupted, metadata that is not JSON or lacks what the log needs,
        arrays of the wrong type or shape, labels or stop indices out of range, a sample rate
        that is not positive.
        """
        path = Path(path)
        if not path.exists():
            raise ConfigurationError(f"{path}: no such file")
        if path.is_dir():
            hint = f"; did you mean {path / 'log.npz'}?" if (path / "log.npz").is_file() else ""
            raise ConfigurationError(f"{path} is a directory, not an IMU log{hint}")
        try:
            z = np.load(path, allow_pickle=False)
        except ValueError:
            raise ConfigurationError(
                f"{path} is not an rrins-mj log: not a NumPy .npz archive (a text or pickled "
                "file); logs are written by `rrins-mj simulate` (log.npz)") from None
        except Exception as exc:  # noqa: BLE001 - zip and npy parsers raise many kinds
            raise ConfigurationError(f"{path} is not a readable .npz log (truncated or "
                                     f"corrupted: {_short(exc)})") from None
        if not isinstance(z, np.lib.npyio.NpzFile):
            raise ConfigurationError(f"{path} holds a single NumPy array (.npy), not an "
                                     "rrins-mj log (.npz archive of named arrays)")
        with z:
            missing = [k for k in _ARRAYS + ("meta_json",) if k not in z.files]
            if missing:
                raise ConfigurationError(f"{path} is not an rrins-mj log (missing "
                                         f"{', '.join(missing)})")
            try:
                kw: dict[str, Any] = {k: z[k] for k in _ARRAYS}
                for k in _OPTIONAL:
                    kw[k] = z[k] if k in z.files else None
                meta_text = z["meta_json"]
            except Exception as exc:  # noqa: BLE001 - numpy's header parser can raise anything
                raise ConfigurationError(f"{path} is corrupted (an array cannot be read: "
                                         f"{type(exc).__name__}: {_short(exc)})") from None
        try:
            meta = json.loads(str(meta_text))
        except RecursionError:
            raise ConfigurationError(f"{path}: its metadata (meta_json) is nested too deeply "
                                     "to be rrins-mj metadata") from None
        except ValueError as exc:
            raise ConfigurationError(f"{path}: its metadata (meta_json) is not valid JSON "
                                     f"({_short(exc)})") from None
        if not isinstance(meta, dict):
            raise ConfigurationError(f"{path}: its metadata (meta_json) must be a JSON object")
        version = meta.pop("format_version", None)
        if not isinstance(version, int) or isinstance(version, bool) or version < 1:
            raise ConfigurationError(f"{path}: metadata has no valid format_version "
                                     f"({version!r}); it was not written by rrins-mj")
        if version > FORMAT_VERSION:
            raise ConfigurationError(f"{path} has log format version {version}; this rrins-mj "
                                     f"reads versions <= {FORMAT_VERSION}: upgrade rrins-mj")
        _check_arrays(path, kw, meta)
        try:
            return cls(meta=meta, **kw)
        except ConfigurationError as exc:
            raise ConfigurationError(f"{path}: {exc}") from None

    @property
    def earth(self) -> Earth | None:
        """The :class:`~rrins_mj.core.earth.Earth` the log was made with, or None if it says
        none."""
        d = self.meta.get("earth")
        return None if d is None else Earth.from_dict(d)

    def equals(self, other: ImuLog) -> bool:
        """Bit-for-bit equality of every array and the metadata."""
        for f in fields(self):
            a, b = getattr(self, f.name), getattr(other, f.name)
            if f.name == "meta":
                if json.dumps(a, sort_keys=True) != json.dumps(b, sort_keys=True):
                    return False
            elif (a is None) != (b is None):
                return False
            elif a is not None and not (np.asarray(a).shape == np.asarray(b).shape
                                        and np.array_equal(a, b)):
                return False
        return True

    def _repr_html_(self) -> str:
        rate = self.rate_hz
        layout = self.meta.get("layout") or ("axes stated" if self.axes is not None
                                              else "axes not stated")
        missing = self.no_data_sensors()
        gaps = "; ".join(f"{kind} {', '.join(str(j + 1) for j in js)}"
                         for kind, js in missing.items() if js) or "none"
        head = html_table(("quantity", "value"), [
            ("sensors", f"{self.n_sensors} gyros and {self.n_sensors} accelerometers ({layout})"),
            ("rate", f"{rate:g} Hz"), ("samples", self.n_samples),
            ("duration", f"{float(self.t[-1]) if self.n_samples else 0.0:g} s"),
            ("stops", self.n_stops), ("base", "moving" if self.moving_base else "still"),
            ("sensors without data at some stop", gaps)], caption="IMU log")
        dwell = np.bincount(self.stop_index[self.label == DWELL], minlength=self.n_stops)
        stops = html_table(("stop", "slew, s", "settle, s", "dwell, s"), [
            (k + 1, f"{self.slew_time_s[k]:.3f}", f"{self.settle_time_s[k]:.3f}",
             f"{dwell[k] / rate:.3f}") for k in range(self.n_stops)], caption="Stops")
        return head + "\n" + stops

    def summary(self) -> dict[str, Any]:
        """Per-stop summary (attitude, slew, settle, dwell, means) as plain numbers; a sensor
        without data at some stop (a dropout that lasts) has null means there, and
        ``no_data`` says which (``{"gyro": {"3": [3, 4]}}``, 1-based)."""
        sm = self.stop_means()
        # stop_means() always gives these
        assert sm.dcm_true is not None and sm.duration is not None
        assert sm.accel_std is not None and sm.gyro_std is not None
        r, p, h = dcm_to_attitude(sm.dcm_true)
        heading_deg = np.degrees(h)
        heading_deg = np.where(heading_deg >= 360.0 - 5e-7, heading_deg - 360.0, heading_deg)
        stops = []
        for k in range(self.n_stops):
            stops.append({
                "stop": k + 1,
                "roll_deg": float(np.degrees(r[k])), "pitch_deg": float(np.degrees(p[k])),
                "heading_deg": float(heading_deg[k]),
                "slew_time_s": float(self.slew_time_s[k]),
                "settle_time_s": float(self.settle_time_s[k]),
                "dwell_s": float(sm.duration[k]), "samples": int(sm.count[k]),
                "accel_mean_mps2": _plain(sm.accel[k]), "gyro_mean_radps": _plain(sm.gyro[k]),
                "accel_std_mps2": _plain(sm.accel_std[k]),
                "gyro_std_radps": _plain(sm.gyro_std[k]),
            })
        out: dict[str, Any] = {"samples": self.n_samples,
                               "duration_s": float(self.t[-1]) if len(self.t) else 0,
                               "rate_hz": self.rate_hz, "sensors": self.n_sensors,
                               "stops": stops}
        missing = sm.no_data()
        if any(missing.values()):     # sensors without data at some stop, 1-based
            out["no_data"] = {kind: {str(j + 1): [k + 1 for k in ks] for j, ks in d.items()}
                              for kind, d in missing.items()}
        return out
