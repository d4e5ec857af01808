"""The gimbal's MuJoCo model for a sensor layout: loading, sensor sites, imperfections, base.

The model is ``models/rrins/scene.xml`` (which includes ``rrins.xml``), rebuilt through
:class:`mujoco.MjSpec` for any :class:`~rrins_mj.core.geometry.SensorLayout`: one site per row of
``layout.H`` (site z axis = sensing axis), each with a 3-axis gyro and accelerometer, then the
three joint encoders. :func:`build_spec` also applies the gimbal's imperfections
(:class:`~rrins_mj.sensors.gimbal_config.GimbalConfig`), chooses the integrator
(:class:`Integrator`) and, on a moving base, adds the base joints
(:func:`rrins_mj.sim.physics.base_drive.attach_base`) and the stop brakes.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import mujoco
import numpy as np

from rrins_mj.core import frames
from rrins_mj.core.earth import Earth
from rrins_mj.core.exceptions import ConfigurationError, ModelError
from rrins_mj.core.geometry import get_layout, site_positions
from rrins_mj.io.resources import model_dir
from rrins_mj.io.scenario import Integrator
from rrins_mj.motion.base_motion import BaseMotion, MovingBase
from rrins_mj.sensors.gimbal_config import GimbalConfig
from rrins_mj.sim.physics.base_drive import BASE_JOINTS, attach_base

__all__ = ["ACTUATOR_NAMES", "BRAKE_SOLREF", "ENCODER_NAMES", "IMBALANCE_MASS_KG", "IMU_BODY",
           "INTEGRATORS", "JOINT_NAMES", "SERVO_KI_PER_KP", "STATE_SPEC", "Integrator",
           "ModelIndex", "as_integrator", "build_model", "build_spec", "index_model",
           "route_mujoco_warnings"]

JOINT_NAMES = frames.JOINT_NAMES
#: The MJCF names of the joints' servo actuators, outer to inner.
ACTUATOR_NAMES = ("servo_outer", "servo_middle", "servo_inner")
#: The MJCF names of the joints' encoder sensors, outer to inner.
ENCODER_NAMES = ("encoder_outer", "encoder_middle", "encoder_inner")
#: The MJCF name of the IMU body.
IMU_BODY = "imu"
#: The MuJoCo state the platform saves and restores (rollouts start from it).
STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS
#: The stop brake on a moving base: a joint equality constraint, its time constant (s) and
#: damping ratio. 10 ms: under 2 deg of sway a braked joint yields ~3e-7 rad; stiffer brakes
#: chatter under semi-implicit Euler (5 ms: 2e-5 m/s^2 of spurious specific force at rest).
BRAKE_SOLREF = (0.01, 1.0)


_log = logging.getLogger(__name__)
#: The kinds of MuJoCo warning logged so far (each once: an unstable run repeats its warning at
#: every step).
_MUJOCO_WARNED: set[str] = set()


def _mujoco_warning(message: str) -> None:
    """MuJoCo's warning callback: to the package's log, once per kind."""
    kind = str(message).split(" Time =")[0]
    if kind not in _MUJOCO_WARNED:
        _MUJOCO_WARNED.add(kind)
        _log.warning("MuJoCo: %s", message)


def route_mujoco_warnings() -> None:
    """Send MuJoCo's warnings (an unstable simulation, ...) to :mod:`logging` instead of its
    default handler, which prints every one and appends it to ``MUJOCO_LOG.TXT`` in the
    working directory. Installed when this module is imported, unless the process has set
    its own ``mujoco.set_mju_user_warning`` callback (then that one is kept)."""
    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(_mujoco_warning)


route_mujoco_warnings()


def _axis_quat(h: np.ndarray) -> np.ndarray:
    """Scalar-first quaternion of the minimal rotation taking e_z to the unit vector h.

    For h = -e_z (no unique minimal rotation) it is the half turn about x.
    """
    h = np.asarray(h, float) / np.linalg.norm(h)
    if h[2] < -1.0 + 1e-12:
        return np.array([0.0, 1.0, 0.0, 0.0])
    q = np.array([1.0 + h[2], -h[1], h[0], 0.0])  # [1 + e_z.h, e_z x h]
    return q / np.linalg.norm(q)


def build_spec(layout=None, earth: Earth | None = None, *, scene: bool = True,
               timestep: float | None = None, site_radius_m: float | None = None,
               base_motion: BaseMotion | None = None,
               gimbal: GimbalConfig | None = None,
               integrator: Integrator | str | None = None) -> mujoco.MjSpec:
    """The model as an :class:`mujoco.MjSpec`, with one sensor site per row of ``layout.H``.

    Parameters
    ----------
    layout : SensorLayout, str, array_like (n, 3) or None
        Sensor layout (see :func:`rrins_mj.core.geometry.get_layout`); None = tetrahedron.
    earth : Earth or None
        Sets ``opt.gravity = [0, 0, -earth.gravity]``; None = :meth:`Earth.paper`.
    scene : bool
        Load ``scene.xml`` (floor, lights, cameras) rather than the bare ``rrins.xml``.
    timestep : float or None
        Simulation timestep, s (None keeps the model's 1 ms).
    site_radius_m : float or None
        Distance of site i from the IMU centre, along ``h_i``, m (None: the gimbal
        config's sites, :meth:`GimbalConfig.sites_m`: 5 cm along each axis nominally).
    base_motion : BaseMotion or None
        Adds the base joints of a moving base
        (:func:`~rrins_mj.sim.physics.base_drive.attach_base`);
        None or a still base: the
        model as it is.
    gimbal : GimbalConfig or None
        Its imperfections (tilted axes, IMU imbalance, torque limits, site radius); None:
        the nominal gimbal.
    integrator : Integrator, {"implicitfast", "euler"} or None
        MuJoCo's integrator; None: the model's (``implicitfast``) on a still base, ``euler``
        on a moving one (see :data:`INTEGRATORS`).

    Returns
    -------
    spec : mujoco.MjSpec
        Sites ``imu_site_i`` (z axis ``h_i``) on body ``imu``; sensors in the order
        ``gyro_0..gyro_{n-1}``, ``accel_0..accel_{n-1}``, ``encoder_outer/middle/inner``.
    """
    layout = get_layout(layout)
    earth = Earth.paper() if earth is None else earth
    gimbal = GimbalConfig() if gimbal is None else gimbal
    path = model_dir() / ("scene.xml" if scene else "rrins.xml")
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # mujoco raises ValueError with the parser message
        raise ModelError(f"cannot load MuJoCo model {path}: {exc}") from exc
    spec.option.gravity = [0.0, 0.0, -float(earth.gravity)]
    if timestep is not None:
        if not (np.isfinite(timestep) and timestep > 0):
            raise ConfigurationError(f"timestep={timestep!r} s must be a positive number")
        spec.option.timestep = float(timestep)

    imu = spec.body(IMU_BODY)
    if imu is None:
        raise ModelError(f"model {path} has no body named {IMU_BODY!r}")
    template = spec.site("imu_site_0")
    style = {}
    if template is not None:
        style = {"type": template.type, "size": np.array(template.size),
                 "material": template.material, "group": template.group}
    for site in list(spec.sites):
        if site.name.startswith("imu_site_"):
            spec.delete(site)
    for sensor in list(spec.sensors):
        spec.delete(sensor)

    H = layout.H
    positions = gimbal.sites_m(layout) if site_radius_m is None else \
        site_positions(layout, site_radius_m)
    for i, h in enumerate(H):
        site = imu.add_site(name=f"imu_site_{i}", pos=positions[i], quat=_axis_quat(h))
        for key, value in style.items():
            setattr(site, key, value)
    for kind, stype in (("gyro", mujoco.mjtSensor.mjSENS_GYRO),
                        ("accel", mujoco.mjtSensor.mjSENS_ACCELEROMETER)):
        for i in range(len(H)):
            spec.add_sensor(name=f"{kind}_{i}", type=stype, objtype=mujoco.mjtObj.mjOBJ_SITE,
                            objname=f"imu_site_{i}")
    for joint, name in zip(JOINT_NAMES, ENCODER_NAMES, strict=True):
        spec.add_sensor(name=name, type=mujoco.mjtSensor.mjSENS_JOINTPOS,
                        objtype=mujoco.mjtObj.mjOBJ_JOINT, objname=joint)
    _apply_imperfections(spec, gimbal)
    moving = base_motion is not None and not base_motion.still
    if integrator is None and moving:
        integrator = Integrator.EULER
    if integrator is not None:
        spec.option.integrator = INTEGRATORS[as_integrator(integrator)]
    if moving:
        if not isinstance(base_motion, MovingBase):
            raise ConfigurationError(f"a moving base must be a MovingBase (its setpoints drive "
                                     f"the base joints), got {type(base_motion).__name__}")
        attach_base(spec, base_motion)
        for joint in JOINT_NAMES:   # the stop brakes (engaged once a stop has settled)
            spec.add_equality(name=f"brake_{joint}", type=mujoco.mjtEq.mjEQ_JOINT,
                              name1=joint, active=False, solref=BRAKE_SOLREF,
                              data=np.zeros(12))
    return spec


#: MuJoCo integrators the platform offers. ``implicitfast`` (the model's) integrates the
#: servos' stiff damping implicitly, so the acceleration the accelerometers read differs from
#: the simulated motion while the gimbal moves: integrating them through a 90 deg two-axis slew
#: misses the sites' (zero) velocity change by ~7 mm/s. Semi-implicit ``euler`` keeps them
#: consistent (~0.1 mm/s) at the same cost. Stops and dwells are exact with either; the
#: default stays ``implicitfast`` on a still base (its results and goldens) and is ``euler``
#: on a moving base, where the accelerometers read the motion all the time.
INTEGRATORS = {Integrator.IMPLICITFAST: mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
               Integrator.EULER: mujoco.mjtIntegrator.mjINT_EULER}
#: Mass of the point that carries the IMU's uncompensated imbalance, kg.
IMBALANCE_MASS_KG = 0.1
#: Integral gain of the servos per unit of proportional gain when the IMU is unbalanced, 1/s.
SERVO_KI_PER_KP = 10.0


def as_integrator(value: Integrator | str) -> Integrator:
    """``value`` as an :class:`Integrator` (raises ConfigurationError naming the choices)."""
    try:
        return Integrator(value)
    except ValueError:
        raise ConfigurationError(f"integrator={value!r} is not one of "
                                 f"{sorted(str(i) for i in Integrator)}") from None


def _apply_imperfections(spec: mujoco.MjSpec, gimbal: GimbalConfig) -> None:
    """Tilt the joint axes, add the imbalance mass, set the torque limits (none: nothing)."""
    if gimbal.misaligned:
        axes = gimbal.joint_axes()
        for name, axis in zip(JOINT_NAMES[1:], axes[1:], strict=True):
            spec.joint(name).axis = axis.tolist()
    if any(gimbal.imbalance_kgm):
        # an unbalanced IMU needs integral action to reach its stops (the nominal, balanced
        # gimbal has none): ki = 10 kp, inside every servo's stability bound kv kp > I ki
        for name in ACTUATOR_NAMES:
            act = spec.actuator(name)
            kp, kv = -act.biasprm[1], -act.biasprm[2]
            act.set_to_pid(kp=kp, kv=kv, ki=SERVO_KI_PER_KP * kp, ctrlspec=3)
        imu = spec.body(IMU_BODY)
        pos = np.asarray(gimbal.imbalance_kgm) / IMBALANCE_MASS_KG
        extra = imu.add_body(name="imu_imbalance", pos=pos.tolist(), gravcomp=0.0)
        extra.mass = IMBALANCE_MASS_KG
        extra.ipos = [0.0, 0.0, 0.0]          # the mass at the body's origin
        extra.inertia = [1e-9] * 3
        extra.explicitinertial = True
    if gimbal.torque_limit_nm is not None:
        for name, limit in zip(ACTUATOR_NAMES, gimbal.torque_limit_nm, strict=True):
            act = spec.actuator(name)
            act.forcelimited = 1
            act.forcerange = [-limit, limit]


def build_model(layout=None, earth: Earth | None = None, *, scene: bool = True,
                timestep: float | None = None, site_radius_m: float | None = None,
                base_motion: BaseMotion | None = None, gimbal: GimbalConfig | None = None,
                integrator: Integrator | str | None = None,
                return_spec: bool = False) -> mujoco.MjModel | tuple[mujoco.MjModel, mujoco.MjSpec]:
    """Compile the gimbal model for a sensor layout.

    Parameters are those of :func:`build_spec`.

    Returns
    -------
    model : mujoco.MjModel
        Or ``(model, spec)`` when ``return_spec`` is True.

    Raises
    ------
    ModelError
        If the model files are missing or do not compile.
    """
    spec = build_spec(layout, earth, scene=scene, timestep=timestep,
                      site_radius_m=site_radius_m, base_motion=base_motion, gimbal=gimbal,
                      integrator=integrator)
    try:
        model = spec.compile()
    except Exception as exc:
        raise ModelError(f"the rrins MuJoCo model does not compile: {exc}") from exc
    return (model, spec) if return_spec else model




# ---------------------------------------------------------------------------------- index
@dataclass(frozen=True, eq=False)
class ModelIndex:
    """Addresses in a compiled model of what the platform reads and drives.

    Joint ``qpos``/``dof`` addresses (``qadr``, ``dadr``: outer, middle, inner), the servos
    (``act_ids``, their ``ctrl`` columns ``ctrl_pos``/``ctrl_vel`` and ``actadr``), the IMU
    body and its sites' rotations to body axes (``R_bs`` (n, 3, 3), ``h_b`` (n, 3)), the
    sensor columns (``gyro_idx``, ``accel_idx`` (n, 3), ``enc_idx`` (3,)), the offsets of the
    joint positions and velocities in a saved state (``st_q``, ``st_v``, ``st_act``) and its
    size ``nstate``, the joint limits; on a moving base also the base joints' (``st_base_q``,
    ``st_base_v``, ``base_qadr``, ``base_dadr``), the brakes' equality ids and the joints'
    bearing friction (``frictionloss``, restored when the brakes release).
    """

    qadr: np.ndarray
    dadr: np.ndarray
    act_ids: np.ndarray
    ctrl_pos: np.ndarray
    ctrl_vel: np.ndarray
    actadr: np.ndarray
    imu_body: int
    R_bs: np.ndarray
    h_b: np.ndarray
    gyro_idx: np.ndarray
    accel_idx: np.ndarray
    enc_idx: np.ndarray
    nstate: int
    st_q: np.ndarray
    st_v: np.ndarray
    st_act: int
    limited: np.ndarray
    jnt_lo: np.ndarray
    jnt_hi: np.ndarray
    st_base_q: np.ndarray | None = None
    st_base_v: np.ndarray | None = None
    base_qadr: np.ndarray | None = None
    base_dadr: np.ndarray | None = None
    brakes: np.ndarray | None = None
    frictionloss: np.ndarray | None = None


def index_model(m: mujoco.MjModel, n: int, *, moving: bool) -> ModelIndex:
    """The :class:`ModelIndex` of a model built by :func:`build_model` for ``n`` sensors.

    Raises
    ------
    ModelError
        If a joint, servo, site or sensor is missing or not as :func:`build_spec` makes it.
    """
    def obj(kind, name):
        i = mujoco.mj_name2id(m, kind, name)
        if i < 0:
            raise ModelError(f"the model has no {kind.name[6:].lower()} named {name!r}")
        return i

    joints = [obj(mujoco.mjtObj.mjOBJ_JOINT, j) for j in JOINT_NAMES]
    qadr = m.jnt_qposadr[joints].copy()
    dadr = m.jnt_dofadr[joints].copy()
    acts = [obj(mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in ACTUATOR_NAMES]
    ctrl_pos = m.actuator_ctrladr[acts].copy()
    if np.any(m.actuator_ctrlnum[acts] != 2):
        raise ModelError("each servo must be a pid actuator with input='pos vel'")
    imu_body = obj(mujoco.mjtObj.mjOBJ_BODY, IMU_BODY)
    sites = [obj(mujoco.mjtObj.mjOBJ_SITE, f"imu_site_{i}") for i in range(n)]
    if np.any(m.site_bodyid[sites] != imu_body):
        raise ModelError(f"every imu_site_i must be on body {IMU_BODY!r}")
    R9 = np.empty((n, 9))
    for k, s in enumerate(sites):
        mujoco.mju_quat2Mat(R9[k], m.site_quat[s])
    R_bs = R9.reshape(n, 3, 3)

    def adr(name, dim):
        s = obj(mujoco.mjtObj.mjOBJ_SENSOR, name)
        if m.sensor_dim[s] != dim:
            raise ModelError(f"sensor {name!r} has dimension {m.sensor_dim[s]}, not {dim}")
        return m.sensor_adr[s] + np.arange(dim)

    def offset(bits):
        return mujoco.mj_stateSize(m, bits)

    T, Q, V = (mujoco.mjtState.mjSTATE_TIME, mujoco.mjtState.mjSTATE_QPOS,
               mujoco.mjtState.mjSTATE_QVEL)
    base = {}
    if moving:
        bj = [obj(mujoco.mjtObj.mjOBJ_JOINT, name) for name, _, _ in BASE_JOINTS]
        base = dict(st_base_q=offset(T) + m.jnt_qposadr[bj],
                    st_base_v=offset(T | Q) + m.jnt_dofadr[bj],
                    base_qadr=m.jnt_qposadr[bj].copy(), base_dadr=m.jnt_dofadr[bj].copy(),
                    brakes=np.array([obj(mujoco.mjtObj.mjOBJ_EQUALITY, f"brake_{j}")
                                     for j in JOINT_NAMES]),
                    frictionloss=m.dof_frictionloss[dadr].copy())
    lo, hi = m.jnt_range[joints].T
    return ModelIndex(
        qadr=qadr, dadr=dadr, act_ids=np.array(acts), ctrl_pos=ctrl_pos, ctrl_vel=ctrl_pos + 1,
        actadr=m.actuator_actadr[acts].copy(), imu_body=imu_body, R_bs=R_bs,
        h_b=R_bs[:, :, 2].copy(),
        gyro_idx=np.stack([adr(f"gyro_{i}", 3) for i in range(n)]),
        accel_idx=np.stack([adr(f"accel_{i}", 3) for i in range(n)]),
        enc_idx=np.concatenate([adr(e, 1) for e in ENCODER_NAMES]),
        nstate=mujoco.mj_stateSize(m, STATE_SPEC), st_q=offset(T) + qadr,
        st_v=offset(T | Q) + dadr, st_act=offset(T | Q | V),
        limited=m.jnt_limited[joints].astype(bool), jnt_lo=lo.copy(), jnt_hi=hi.copy(), **base)
