"""The IMU log: what a simulation run produced, sample by sample, and its per-stop means.

File format (``ImuLog.save``): one NumPy ``.npz`` archive (no pickles) holding every array
below under its attribute name, plus ``meta_json``: a 0-d string with the JSON metadata
(scenario in the TOML schema, Earth, layout axes, package version, units). ``ImuLog.load``
reads it back bit for bit. Arrays, with N samples, n sensors and K stops:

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
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from .exceptions import ConfigurationError
from .frames import orthonormalize
from .stopmeans import StopMeans

SLEW, SETTLE, DWELL = 0, 1, 2
LABEL_NAMES = {SLEW: "slew", SETTLE: "settle", DWELL: "dwell"}
FORMAT_VERSION = 1

_ARRAYS = ("t", "gyro", "accel", "dtheta", "dvel", "encoder", "C_bn", "label", "stop_index",
           "slew_time_s", "settle_time_s")
_OPTIONAL = ("accel_bias_true", "gyro_bias_true")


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
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        N = len(self.t)
        n = self.gyro.shape[1] if self.gyro.ndim == 2 else -1
        for name, shape in (("gyro", (N, n)), ("accel", (N, n)), ("dtheta", (N, n)),
                            ("dvel", (N, n)), ("encoder", (N, 3)), ("C_bn", (N, 3, 3)),
                            ("label", (N,)), ("stop_index", (N,))):
            if np.shape(getattr(self, name)) != shape:
                raise ConfigurationError(f"ImuLog.{name} must have shape {shape}, "
                                         f"got {np.shape(getattr(self, name))}")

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
        return float(self.meta.get("imu_rate_hz", 1.0 / np.median(np.diff(self.t))))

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
        if sm.accel_std is None or sm.n_stops == 0:
            raise ConfigurationError("the log states no sensor noise and has no dwell data to "
                                     "measure it from")
        sf = np.median(sm.accel_std, axis=0)
        sw = np.median(sm.gyro_std, axis=0)
        if not (np.all(sf > 0) and np.all(sw > 0)):
            raise ConfigurationError("the log's dwell samples have zero spread (a noise-free "
                                     "simulation?): a noise model is needed; pass noise=")
        return (sf, sw), "measured (median dwell sample std)"

    def segments(self) -> list[dict]:
        """Runs of equal (stop, label): dicts with stop, label, name, start, stop_sample, t0, t1."""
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
            accel, gyro (K, n), their sample std, count, the true C_bn and the encoder
            angles of each stop (mean over the dwell), the dwell length, the axes, and in
            ``meta`` the true bias per stop (mean over the dwell) when the log has it.
        """
        K = self.n_stops
        slices = {}
        for seg in self.segments():
            if seg["label"] == DWELL:
                if seg["stop"] in slices:
                    raise ConfigurationError(f"stop {seg['stop']} has two separate dwells")
                slices[seg["stop"]] = slice(seg["start"], seg["end"])
        missing = [k for k in range(K) if k not in slices]
        if missing:
            raise ConfigurationError(f"stops {missing} have no dwell samples in this log")
        count = np.array([slices[k].stop - slices[k].start for k in range(K)])

        def mean_std(x):
            m = np.stack([x[slices[k]].mean(axis=0) for k in range(K)])
            std = np.stack([x[slices[k]].std(axis=0, ddof=1) if count[k] > 1
                            else np.zeros(x.shape[1:]) for k in range(K)])
            return m, std

        accel, accel_std = mean_std(self.accel)
        gyro, gyro_std = mean_std(self.gyro)
        enc, _ = mean_std(self.encoder)
        C, _ = mean_std(self.C_bn)
        meta = {"rate_hz": self.rate_hz}
        if self.accel_bias_true is not None:
            meta["accel_bias_true"] = mean_std(self.accel_bias_true)[0]
            meta["gyro_bias_true"] = mean_std(self.gyro_bias_true)[0]
        elif "errors" in self.meta:
            e = self.meta["errors"]
            meta["accel_bias_true"] = np.broadcast_to(np.asarray(e["accel_bias"]),
                                                      accel.shape).copy()
            meta["gyro_bias_true"] = np.broadcast_to(np.asarray(e["gyro_bias"]),
                                                     gyro.shape).copy()
        return StopMeans(accel=accel, gyro=gyro, count=count, accel_std=accel_std,
                         gyro_std=gyro_std, dcm_true=orthonormalize(C), encoder=enc,
                         duration=count / self.rate_hz, axes=self.axes, meta=meta)

    # ------------------------------------------------------------------ files
    def save(self, path) -> Path:
        """Write the log as ``.npz`` (arrays + ``meta_json``); see the module docstring."""
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_suffix(path.suffix + ".npz") if path.suffix else \
                path.with_suffix(".npz")
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {k: np.asarray(getattr(self, k)) for k in _ARRAYS}
        for k in _OPTIONAL:
            if getattr(self, k) is not None:
                arrays[k] = np.asarray(getattr(self, k))
        meta = dict(self.meta, format_version=FORMAT_VERSION)
        arrays["meta_json"] = np.array(json.dumps(meta, sort_keys=True))
        tmp = path.with_name(path.name + ".part.npz")
        np.savez_compressed(tmp, **arrays)
        tmp.replace(path)
        return path

    @classmethod
    def load(cls, path) -> ImuLog:
        """Read a log written by :meth:`save`."""
        path = Path(path)
        try:
            z = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise ConfigurationError(f"cannot read IMU log {path}: {exc}") from None
        with z:
            missing = [k for k in _ARRAYS + ("meta_json",) if k not in z.files]
            if missing:
                raise ConfigurationError(f"{path} is not an rrins-mj log (missing {missing})")
            kw = {k: z[k] for k in _ARRAYS}
            for k in _OPTIONAL:
                kw[k] = z[k] if k in z.files else None
            meta = json.loads(str(z["meta_json"]))
        version = meta.pop("format_version", None)
        if version is None or version > FORMAT_VERSION:
            raise ConfigurationError(f"{path} has log format version {version!r}; this rrins-mj "
                                     f"reads versions <= {FORMAT_VERSION}: upgrade rrins-mj")
        return cls(meta=meta, **kw)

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

    def summary(self) -> dict:
        """Per-stop summary (attitude, slew, settle, dwell, means) as plain numbers."""
        sm = self.stop_means()
        from .frames import dcm_to_attitude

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
                "accel_mean_mps2": sm.accel[k].tolist(), "gyro_mean_radps": sm.gyro[k].tolist(),
                "accel_std_mps2": sm.accel_std[k].tolist(),
                "gyro_std_radps": sm.gyro_std[k].tolist(),
            })
        return {"samples": self.n_samples, "duration_s": float(self.t[-1]) if len(self.t) else 0,
                "rate_hz": self.rate_hz, "sensors": self.n_sensors, "stops": stops}
