"""Redundant sensor configurations: axis matrix H, parity matrix V, 3-sensor combinations.

A layout of ``n`` single-axis sensors is the (n, 3) matrix ``H`` whose row ``i`` is the unit
sensing axis ``h_i`` in the body frame b (x right, y forward, z up). Gyro ``i`` and
accelerometer ``i`` share axis ``h_i`` (inertial device group IDG i+1 in the paper).
A stationary measurement is ``m = H C_nb v_n + bias + noise``.

Combinations are the 3-sensor subsets with a non-singular 3x3 axis matrix, in lexicographic
order; for the tetrahedron they are C1 = (0, 1, 2), C2 = (0, 1, 3), C3 = (0, 2, 3),
C4 = (1, 2, 3), i.e. C_k leaves out IDG 5 - k. (The paper's Tab. 1 is unreadable in the OCR;
this numbering is ours.)
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from rrins_mj.core.exceptions import ConfigurationError

__all__ = [
    "SITE_RADIUS_M", "SensorLayout", "tetrahedron", "cone", "dodecahedron", "triad", "LAYOUTS",
    "site_positions", "centre_weights", "get_layout",
]

#: Distance of each sensor's site (where its accelerometer sits) from the IMU's reference
#: point, along its sensing axis, m: the simulated gimbal's IMU and the analytic logs.
SITE_RADIUS_M = 0.05


@dataclass(frozen=True, eq=False)
class SensorLayout:
    """A redundant layout of single-axis sensors.

    Parameters
    ----------
    axes : array_like, shape (n, 3)
        Unit sensing axes in the body frame, n >= 3 (rows are normalised).
    name : str
        Label ("tetrahedron", "cone", "dodecahedron", ...).

    Attributes
    ----------
    H : ndarray, shape (n, 3)
        Axis matrix.
    V : ndarray, shape (n - 3, n)
        Parity matrix: orthonormal rows spanning the left null space, ``V @ H = 0``.
    combinations : tuple of tuple of int
        3-sensor subsets with condition number below 1e6, lexicographic.
    """

    axes: np.ndarray
    name: str = "custom"
    H: np.ndarray = field(init=False, repr=False)
    V: np.ndarray = field(init=False, repr=False)
    combinations: tuple[tuple[int, int, int], ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        H = np.array(self.axes, dtype=float)
        if H.ndim != 2 or H.shape[1] != 3 or H.shape[0] < 3:
            raise ConfigurationError(
                f"SensorLayout.axes must have shape (n, 3) with n >= 3, got {H.shape}")
        norms = np.linalg.norm(H, axis=1)
        if np.any(norms < 1e-9) or not np.all(np.isfinite(H)):
            raise ConfigurationError("SensorLayout.axes has a zero or non-finite axis")
        H = H / norms[:, None]
        if np.linalg.matrix_rank(H, tol=1e-9) < 3:
            raise ConfigurationError("SensorLayout.axes do not span 3-D space (rank < 3)")
        H.setflags(write=False)
        V = _parity(H)
        V.setflags(write=False)
        combos = tuple(c for c in itertools.combinations(range(H.shape[0]), 3)
                       if np.linalg.cond(H[list(c)]) < 1e6)
        object.__setattr__(self, "axes", H)
        object.__setattr__(self, "H", H)
        object.__setattr__(self, "V", V)
        object.__setattr__(self, "combinations", combos)

    @property
    def n(self) -> int:
        """Number of sensors of each kind."""
        return self.H.shape[0]

    @property
    def pinv(self) -> np.ndarray:
        """Least-squares reconstruction ``H^+ = (H^T H)^-1 H^T``, shape (3, n)."""
        return np.linalg.pinv(self.H)

    def combination_matrix(self, combo: Sequence[int]) -> np.ndarray:
        """Axis matrix of a combination, shape (3, 3)."""
        return self.H[list(combo)]

    def combination_condition(self) -> np.ndarray:
        """2-norm condition number of each combination's axis matrix, shape (n_comb,)."""
        return np.array([np.linalg.cond(self.H[list(c)]) for c in self.combinations])

    def combinations_containing(self, sensor: int) -> list[int]:
        """Indices (into :attr:`combinations`) of the combinations that contain ``sensor``."""
        return [k for k, c in enumerate(self.combinations) if sensor in c]

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, SensorLayout) and self.H.shape == other.H.shape
                and np.array_equal(self.H, other.H))

    def __hash__(self) -> int:
        return hash((self.name, self.H.tobytes()))

    def to_dict(self) -> dict:
        return {"name": self.name, "axes": self.H.tolist()}


def _parity(H: np.ndarray) -> np.ndarray:
    n = H.shape[0]
    if n == 3:
        return np.zeros((0, 3))
    import scipy.linalg  # a SciPy submodule: loaded when a layout is first built

    V = scipy.linalg.null_space(H.T).T  # (n-3, n), orthonormal rows
    # deterministic sign: make the largest-magnitude entry of each row positive
    for r in range(V.shape[0]):
        k = np.argmax(np.abs(V[r]))
        if V[r, k] < 0:
            V[r] = -V[r]
    return V


def tetrahedron() -> SensorLayout:
    """The paper's regular tetrahedron (paper eq. 13).

    ``h1 = [0, 0, -1]``, ``h_i = [sin a cos b_i, sin a sin b_i, cos a]`` for i = 2..4 with
    ``cos a = 1/3`` and ``b = 0, 120, 240 deg``. ``H^T H = 4/3 I``, ``V = 1/2 [1, 1, 1, 1]``.
    """
    ca = 1.0 / 3.0
    sa = math.sqrt(1.0 - ca * ca)
    rows = [[0.0, 0.0, -1.0]]
    for beta in (0.0, 120.0, 240.0):
        b = math.radians(beta)
        rows.append([sa * math.cos(b), sa * math.sin(b), ca])
    layout = SensorLayout(np.array(rows), name="tetrahedron")
    # exact parity for the tetrahedron: 1/2 [1, 1, 1, 1]
    V = np.full((1, 4), 0.5)
    V.setflags(write=False)
    object.__setattr__(layout, "V", V)
    return layout


def cone(n: int = 4, half_angle_deg: float = 54.7356103172) -> SensorLayout:
    """``n`` sensors equally spaced in azimuth on a cone about body z.

    The default half-angle (the magic angle, acos(1/sqrt(3))) makes ``H^T H = n/3 I``.
    """
    if n < 4:
        raise ConfigurationError(f"cone layout needs n >= 4 sensors for redundancy, got {n}")
    a = math.radians(half_angle_deg)
    if not 0 < a < math.pi / 2:
        raise ConfigurationError(f"cone half_angle_deg={half_angle_deg} must be in (0, 90)")
    az = 2.0 * np.pi * np.arange(n) / n
    H = np.stack([np.sin(a) * np.cos(az), np.sin(a) * np.sin(az), np.full(n, np.cos(a))], axis=1)
    return SensorLayout(H, name=f"cone{n}")


def dodecahedron() -> SensorLayout:
    """Six sensors normal to the faces of a regular dodecahedron (``H^T H = 2 I``).

    Every pair of axes meets at 63.43 deg (acos(1/sqrt(5))).
    """
    p = (1.0 + math.sqrt(5.0)) / 2.0
    rows = np.array([[0, 1, p], [0, -1, p], [1, p, 0], [-1, p, 0], [p, 0, 1], [-p, 0, 1]],
                     dtype=float)
    return SensorLayout(rows / np.linalg.norm(rows, axis=1, keepdims=True), name="dodecahedron")


def triad() -> SensorLayout:
    """An orthogonal triad: sensors 1, 2, 3 along body x, y, z (``H = I``, no redundancy)."""
    return SensorLayout(np.eye(3), name="triad")


#: The built-in layouts by name: each a function returning its :class:`SensorLayout`.
LAYOUTS = {"tetrahedron": tetrahedron, "cone": cone, "dodecahedron": dodecahedron,
           "triad": triad}


def site_positions(layout: SensorLayout, radius_m: float = SITE_RADIUS_M) -> np.ndarray:
    """Sensor sites at ``radius_m`` along each sensing axis from the reference point.

    Parameters
    ----------
    layout : SensorLayout
    radius_m : float
        Distance of every site from the IMU's reference point, m (>= 0).

    Returns
    -------
    sites_b : ndarray, shape (n, 3)
        ``radius_m * h_i``, body frame, m (the lever arm of accelerometer i).
    """
    r = float(radius_m)
    if not (math.isfinite(r) and 0.0 <= r <= 100.0):
        raise ConfigurationError(f"site radius {radius_m!r} m is not allowed: give a distance "
                                 "in [0, 100] m")
    return r * layout.H


def centre_weights(sites_b: ArrayLike) -> np.ndarray:
    """Weights that turn the specific forces at the sites into the one at the reference point.

    On a rigid body the specific force at site ``r_i`` is ``f_c + A r_i`` (``A = [w_dot]x +
    [w]x^2``), so weights ``c`` with ``sum c_i = 1`` and ``sum c_i r_i = 0`` give ``f_c =
    sum c_i f_i`` exactly, whatever the motion. They exist when the reference point lies in
    the affine hull of the sites (four sites not in one plane, the tetrahedron's at any
    radius, co-located sites); otherwise (a triad's three sites) the weights still sum to 1
    and make ``sum c_i r_i`` as small as they can (least squares, then minimum norm), and the
    result keeps the lever-arm terms of what remains.

    Parameters
    ----------
    sites_b : array_like, shape (n, 3)
        Sites in the body frame, m.

    Returns
    -------
    c : ndarray, shape (n,)
        The weights (``1/n`` each for co-located sites).
    """
    r = np.asarray(sites_b, dtype=float)
    n = r.shape[0]
    c0 = np.full(n, 1.0 / n)
    scale = float(np.abs(r).max()) if r.size else 0.0
    if n == 1 or scale == 0.0:
        return c0
    # c = c0 + B z, B an orthonormal basis of the weights summing to 0
    q, _ = np.linalg.qr(np.hstack([np.ones((n, 1)), np.eye(n)[:, : n - 1]]))
    B = q[:, 1:]
    Rt = r.T / scale
    z = np.linalg.lstsq(Rt @ B, -(Rt @ c0), rcond=1e-10)[0]
    return c0 + B @ z


def get_layout(spec: SensorLayout | str | ArrayLike | None) -> SensorLayout:
    """A layout from a name (``"tetrahedron"``, ``"cone"``, ``"dodecahedron"``, ``"triad"``),
    an axis array (n, 3), a SensorLayout, or None (tetrahedron)."""
    if spec is None:
        return tetrahedron()
    if isinstance(spec, SensorLayout):
        return spec
    if isinstance(spec, str):
        try:
            return LAYOUTS[spec]()
        except KeyError:
            raise ConfigurationError(
                f"unknown sensor layout {spec!r}; choose one of {sorted(LAYOUTS)} "
                "or give an (n, 3) axis array") from None
    return SensorLayout(np.asarray(spec, dtype=float))
