"""Per-stop means of the sensor outputs: what the estimators consume.

Kept free of MuJoCo so that the estimators (and a user with a real RRINS) can build one from
plain arrays.

The noise of a stop's mean (:attr:`StopMeans.accel_mean_noise`,
:attr:`StopMeans.gyro_mean_noise`) is
``sample std / sqrt(count)`` when the samples are white. Correlated samples (bias
instability, a moving base, vibration) make that too small or meaningless, so a dwell reduced
by :func:`dwell_statistics` also carries the standard error from the spread of the means of
:data:`NOISE_BLOCKS` consecutive blocks of the dwell (a block-means estimate of the long-run
variance, which holds for correlation times shorter than a block); where that exceeds the
white-noise figure by more than white noise allows (:data:`CORRELATED_VARIANCE_RATIO`) it is
the noise of that mean.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.frames import rot_x, rot_y, rot_z

__all__ = [
    "NOISE_BLOCKS", "MIN_BLOCK_SAMPLES", "CORRELATED_VARIANCE_RATIO", "dwell_statistics",
    "StopMeans",
]

#: Consecutive blocks a dwell is cut into for the block-means noise of its mean.
NOISE_BLOCKS = 20
#: Fewest samples a block needs (shorter dwells carry no block-means figure).
MIN_BLOCK_SAMPLES = 5
#: Block-means variance of a mean over the white-noise one above which the samples are taken
#: as correlated: white samples give chi2(B - 1) / (B - 1) with B = NOISE_BLOCKS, exceeded
#: with probability 1e-4 at this value (scipy.stats.chi2.isf(1e-4, 19) / 19).
CORRELATED_VARIANCE_RATIO = 2.6734


def dwell_statistics(x: ArrayLike) -> dict[str, np.ndarray]:
    """What a stop keeps of its dwell samples ``x`` (N, n): mean, sample std, block-means
    standard error of the mean, and the sample covariance.

    Returns
    -------
    dict
        ``mean`` (n,), ``std`` (n,) (ddof 1; zero for one sample), ``block_sem`` (n,): the
        std of the means of :data:`NOISE_BLOCKS` consecutive blocks over sqrt(blocks) (NaN
        when a block would have fewer than :data:`MIN_BLOCK_SAMPLES` samples), ``cov``
        (n, n) the sample covariance (zero for one sample). Units those of ``x``.
    """
    a = np.asarray(x, dtype=float)
    N, n = a.shape[0], a.shape[1]
    mean = a.mean(axis=0)
    if N < 2:
        return {"mean": mean, "std": np.zeros(n), "block_sem": np.full(n, np.nan),
                "cov": np.zeros((n, n))}
    d = a - mean
    cov = d.T @ d / (N - 1)
    L = N // NOISE_BLOCKS
    if L >= MIN_BLOCK_SAMPLES:
        blocks = a[:L * NOISE_BLOCKS].reshape(NOISE_BLOCKS, L, n).mean(axis=1)
        block_sem = blocks.std(axis=0, ddof=1) / np.sqrt(NOISE_BLOCKS)
    else:
        block_sem = np.full(n, np.nan)
    return {"mean": mean, "std": a.std(axis=0, ddof=1), "block_sem": block_sem, "cov": cov}



def _check_std(name: str, std: np.ndarray, mean: np.ndarray) -> None:
    """Refuse a sample std that is not a finite number >= 0, except NaN where the mean is NaN
    (no data there: a dropout that lasts)."""
    ok = (np.isfinite(std) & (std >= 0)) | (~np.isfinite(mean) & np.isnan(std))
    if np.all(ok):
        return
    k, j = np.argwhere(~ok)[0]
    unit = "m/s^2" if name == "accel_std" else "rad/s"
    raise ConfigurationError(
        f"StopMeans.{name} is {float(std[k, j]):g} at stop {k + 1}, sensor {j + 1}: a sample "
        f"standard deviation is a finite number >= 0 ({unit}); give None when it is not known "
        "(then the paper's noise is assumed, and said so)")

@dataclass(frozen=True, eq=False)
class StopMeans:
    """Means of the sensor outputs over the dwell of each of K stops.

    Parameters
    ----------
    accel : ndarray, shape (K, n)
        Mean accelerometer outputs, m/s^2.
    gyro : ndarray, shape (K, n)
        Mean gyro outputs, rad/s.
    count : ndarray, shape (K,)
        Number of samples averaged at each stop.
    accel_std, gyro_std : ndarray, shape (K, n), optional
        Sample standard deviation of the outputs over each dwell (m/s^2, rad/s), finite and
        >= 0 (NaN is refused: None means not known): with ``count`` this gives the standard
        error of each mean (white noise assumed).
    dcm_true : ndarray, shape (K, 3, 3), optional
        True ``C_bn`` at each stop (simulation only; NaN when unknown).
    encoder : ndarray, shape (K, 3), optional
        Gimbal encoder angles (outer, middle, inner) at each stop, rad.
    duration : ndarray, shape (K,), optional
        Dwell length, s.
    axes : ndarray, shape (n, 3), optional
        Nominal sensor axes the log was made with.
    meta : dict
        Truth and provenance (true biases, dropped samples, slew times, ...).
    accel_block_sem, gyro_block_sem : ndarray, shape (K, n), optional
        Standard error of each mean from the spread of its dwell's block means
        (:func:`dwell_statistics`; NaN where the dwell is too short).
    gyro_cov : ndarray, shape (K, n, n), optional
        Sample covariance of the gyro outputs over each dwell, (rad/s)^2: what the motion
        test of the verdict reads (the spread of the body rate against the sensor noise seen
        in the parity space).
    """
    accel: np.ndarray
    gyro: np.ndarray
    count: np.ndarray
    accel_std: np.ndarray | None = None
    gyro_std: np.ndarray | None = None
    dcm_true: np.ndarray | None = None
    encoder: np.ndarray | None = None
    duration: np.ndarray | None = None
    axes: np.ndarray | None = None
    meta: dict[str, Any] = field(default_factory=dict)
    accel_block_sem: np.ndarray | None = None
    gyro_block_sem: np.ndarray | None = None
    gyro_cov: np.ndarray | None = None

    def __post_init__(self) -> None:
        accel = np.atleast_2d(np.asarray(self.accel, dtype=float))
        gyro = np.atleast_2d(np.asarray(self.gyro, dtype=float))
        if accel.shape != gyro.shape:
            raise ConfigurationError(
                f"StopMeans.accel {accel.shape} and gyro {gyro.shape} must have the same (K, n)")
        K = accel.shape[0]
        if accel.ndim != 2 or K == 0:
            raise ConfigurationError(f"StopMeans.accel must be (K, n) with K >= 1 stops, got "
                                     f"{accel.shape}")
        raw = np.asarray(self.count)
        if raw.dtype.kind not in "iuf" or not np.all(np.isfinite(raw)) \
                or not np.all(raw == np.round(raw)):
            raise ConfigurationError(f"StopMeans.count must be whole numbers of samples, got "
                                     f"{self.count!r}")
        try:
            count = np.broadcast_to(raw.astype(np.int64), (K,)).copy()
        except ValueError:
            raise ConfigurationError(f"StopMeans.count must be one number per stop ({K},), got "
                                     f"shape {raw.shape}") from None
        if np.any(count < 1):
            raise ConfigurationError(f"StopMeans.count must be >= 1 sample at every stop, got "
                                     f"{count.tolist()}")
        object.__setattr__(self, "accel", accel)
        object.__setattr__(self, "gyro", gyro)
        object.__setattr__(self, "count", count)
        for name, shape in (("accel_std", accel.shape), ("gyro_std", accel.shape),
                            ("dcm_true", (K, 3, 3)), ("encoder", (K, 3)), ("duration", (K,)),
                            ("accel_block_sem", accel.shape), ("gyro_block_sem", accel.shape),
                            ("gyro_cov", (K, accel.shape[1], accel.shape[1]))):
            v = getattr(self, name)
            if v is not None:
                v = np.asarray(v, dtype=float)
                if v.shape != shape:
                    raise ConfigurationError(f"StopMeans.{name} must have shape {shape}, "
                                             f"got {v.shape}")
                if name.endswith("_std"):
                    _check_std(name, v, accel if name == "accel_std" else gyro)
                object.__setattr__(self, name, v)
        if self.axes is not None:
            object.__setattr__(self, "axes", np.asarray(self.axes, dtype=float))

    @property
    def n_stops(self) -> int:
        """Number of stops K."""
        return self.accel.shape[0]

    @property
    def n_sensors(self) -> int:
        """Number of sensors n of each kind."""
        return self.accel.shape[1]

    @property
    def accel_sem(self) -> np.ndarray | None:
        """Standard error of each accelerometer mean for white samples, ``std / sqrt(count)``,
        shape (K, n), m/s^2 (None if unknown): the sensor noise, what fault detection
        tests against."""
        return None if self.accel_std is None else \
            self.accel_std / np.sqrt(self.count)[:, None]

    @property
    def gyro_sem(self) -> np.ndarray | None:
        """Standard error of each gyro mean for white samples, shape (K, n), rad/s (None if
        unknown); as :attr:`accel_sem`."""
        return None if self.gyro_std is None else self.gyro_std / np.sqrt(self.count)[:, None]

    @property
    def accel_mean_noise(self) -> np.ndarray | None:
        """The noise of each accelerometer mean, shape (K, n), m/s^2 (None if unknown):
        :attr:`accel_sem`, or the block-means figure where the samples are correlated
        (:attr:`correlated`). What the bias estimators weight and judge with."""
        return self._sem(self.accel_std, self.accel_block_sem)

    @property
    def gyro_mean_noise(self) -> np.ndarray | None:
        """The noise of each gyro mean, shape (K, n), rad/s; as :attr:`accel_mean_noise`."""
        return self._sem(self.gyro_std, self.gyro_block_sem)

    @property
    def correlated(self) -> np.ndarray | None:
        """Which means have correlated samples, shape (K, 2n) bool [accel | gyro]: their
        block-means variance exceeds the white-noise one by :data:`CORRELATED_VARIANCE_RATIO`
        (None without block-means figures)."""
        if self.accel_std is None or self.gyro_std is None or self.accel_block_sem is None \
                or self.gyro_block_sem is None:
            return None
        return np.concatenate([self._correlated(self.accel_std, self.accel_block_sem),
                               self._correlated(self.gyro_std, self.gyro_block_sem)], axis=-1)

    def _correlated(self, std: np.ndarray, block: np.ndarray) -> np.ndarray:
        white = std / np.sqrt(self.count)[:, None]
        with np.errstate(invalid="ignore"):
            return np.isfinite(block) & (block**2 > CORRELATED_VARIANCE_RATIO * white**2)

    def _sem(self, std: np.ndarray | None, block: np.ndarray | None) -> np.ndarray | None:
        if std is None:
            return None
        white = std / np.sqrt(self.count)[:, None]
        if block is None:
            return white
        return np.where(self._correlated(std, block), block, white)

    def no_data(self) -> dict[str, dict[int, list[int]]]:
        """The sensors without a mean (NaN: no data, a dropout that lasts) and where.

        Returns
        -------
        dict
            ``{"accel": {sensor: [stop, ...]}, "gyro": {...}}``, 0-based; empty dicts when
            every mean is there.
        """
        out: dict[str, dict[int, list[int]]] = {}
        for kind, m in (("accel", self.accel), ("gyro", self.gyro)):
            bad = ~np.isfinite(m)
            out[kind] = {int(j): np.flatnonzero(bad[:, j]).tolist()
                         for j in np.flatnonzero(bad.any(axis=0))}
        return out

    def no_data_text(self) -> str:
        """:meth:`no_data` in words, 1-based ("gyro 3 at stops 2, 3"), or "" when none."""
        parts = [f"{kind} {j + 1} at stop{'s' if len(ks) > 1 else ''} "
                 + ", ".join(str(k + 1) for k in ks)
                 for kind, d in self.no_data().items() for j, ks in d.items()]
        return "; ".join(parts)

    @property
    def dcm_encoder(self) -> np.ndarray | None:
        """``C_bn`` from the encoder angles, shape (K, 3, 3): Rz(q0) Rx(q1) Ry(q2)."""
        if self.encoder is None:
            return None

        q = self.encoder
        return rot_z(q[:, 0]) @ rot_x(q[:, 1]) @ rot_y(q[:, 2])

    def select(self, stops: ArrayLike) -> StopMeans:
        """A StopMeans with only the given stop indices."""
        idx = np.asarray(stops, dtype=int)

        def pick(a: np.ndarray | None) -> np.ndarray | None:
            return None if a is None else a[idx]

        return StopMeans(self.accel[idx], self.gyro[idx], self.count[idx],
                         pick(self.accel_std), pick(self.gyro_std), pick(self.dcm_true),
                         pick(self.encoder), pick(self.duration), self.axes, dict(self.meta),
                         pick(self.accel_block_sem), pick(self.gyro_block_sem),
                         pick(self.gyro_cov))

    # ------------------------------------------------------------------ files
    _ARRAY_FIELDS: ClassVar[tuple[str, ...]] = (
        "accel", "gyro", "count", "accel_std", "gyro_std", "dcm_true", "encoder", "duration",
        "axes", "accel_block_sem", "gyro_block_sem", "gyro_cov")

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form (SI; arrays as nested lists, NaN as null); :meth:`from_dict` reads it."""
        def plain(v: ArrayLike | None) -> list[Any] | float | None:
            if v is None:
                return None
            a = np.asarray(v, dtype=float)
            return np.where(np.isfinite(a), a, np.nan).tolist() if a.size else a.tolist()

        d: dict[str, Any] = {k: plain(getattr(self, k)) for k in self._ARRAY_FIELDS}
        d["count"] = [int(c) for c in self.count]
        d["meta"] = {k: (np.asarray(v).tolist() if isinstance(v, np.ndarray) else v)
                     for k, v in self.meta.items()}
        d["format"] = "rrins-mj stop means"
        d["units"] = {"accel": "m/s^2", "gyro": "rad/s", "encoder": "rad", "duration": "s"}
        return _nan_to_none(d)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> StopMeans:
        """Inverse of :meth:`to_dict`.

        Raises
        ------
        ConfigurationError
            When it is not a stop-means dictionary or a field is malformed.
        """
        if not isinstance(d, dict) or d.get("format") != "rrins-mj stop means":
            raise ConfigurationError("not an rrins-mj stop-means file (format field missing)")
        kw: dict[str, np.ndarray | None] = {}
        for k in cls._ARRAY_FIELDS:
            v = d.get(k)
            if v is None:
                kw[k] = None
                continue
            try:
                kw[k] = np.array(v, dtype=float)
            except (TypeError, ValueError):
                raise ConfigurationError(f"stop-means field {k!r} is not numeric") from None
        accel, gyro, count = kw.pop("accel"), kw.pop("gyro"), kw.pop("count")
        if accel is None or gyro is None or count is None:
            raise ConfigurationError("a stop-means file needs accel, gyro and count")
        meta = d.get("meta") or {}
        if not isinstance(meta, dict):
            raise ConfigurationError("stop-means field 'meta' must be an object")
        for key in ("accel_bias_true", "gyro_bias_true", "dropped_samples", "slew_time_s",
                    "settle_time_s"):
            if key in meta and meta[key] is not None:
                meta[key] = np.asarray(meta[key], dtype=float)
        return cls(accel, gyro, count, meta=meta, **kw)


def _nan_to_none(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _nan_to_none(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_nan_to_none(v) for v in x]
    if isinstance(x, float) and x != x:
        return None
    return x
