"""A PX4-like multicopter position controller: position P -> velocity PID -> acceleration ->
thrust vector -> attitude and collective thrust. Plain code: no sockets, no physics.

The reference is PX4's code (where its user guide differs, the code wins):

- ``src/modules/mc_pos_control/PositionControl/PositionControl.cpp`` (the cascade, its limits
  and both anti-windups: :class:`PositionControl` and the stage functions below);
- ``src/modules/mc_pos_control/PositionControl/ControlMath.cpp`` (``constrainXY``,
  ``limitTilt``, ``bodyzToAttitude``, ``addIfNotNan``);
- ``src/modules/mc_pos_control/MulticopterPositionControl.cpp`` (how the module feeds the
  controller: the ``_ACC`` gains, the limits, ``generateFailsafeSetpoint``);
- the parameter files ``src/modules/mc_pos_control/multicopter_position_control_*.yaml`` and
  ``multicopter_autonomous_params.yaml`` / ``multicopter_altitude_mode_params.yaml`` (defaults).

Frames and signs are PX4's: positions and velocities in MAVLink's LOCAL_NED (x north, y east,
z down), body FRD, yaw about NED down from north. Thrust is normalised: a thrust vector of length
``MPC_THR_HOVER`` pointing up holds the vehicle at rest (PX4's assumption that hover thrust
produces one standard gravity), so ``acc [m/s^2] = thr * CONSTANTS_ONE_G / MPC_THR_HOVER``.

NaN means "not controlled", as in PX4's ``trajectory_setpoint``: an axis with a NaN position
setpoint is velocity controlled, with NaN position and velocity it is acceleration controlled;
a finite position or velocity setpoint together with a higher-order one makes the latter a
feed-forward. Every axis needs one finite setpoint, x and y come in pairs, and a controlled
state needs a finite estimate (``PositionControl::_inputValid``); otherwise :meth:`update`
returns ``None`` and the caller flies :func:`failsafe_setpoint`, as ``mc_pos_control`` does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tetherkite.common.frames import rows_to_quat_wxyz, zyx_euler_from_rows

#: Standard gravity [m/s^2], PX4's ``CONSTANTS_ONE_G`` (src/lib/geo/geo.h).
CONSTANTS_ONE_G = 9.80665
_FLT_EPSILON = 1.1920929e-07  # float's epsilon, which ControlMath compares against
_DOWN = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class MpcParams:
    """PX4's ``MPC_*`` parameters used here, with PX4's names, units and defaults.

    Gains (``multicopter_position_control_gain_params.yaml``): ``MPC_XY_P``, ``MPC_Z_P`` [1/s];
    velocity gains in acceleration units, PX4's ``_ACC`` set: P [m/s^2 per m/s], I [m/s^2 per m],
    D [m/s^2 per m/s^2]. Limits (``multicopter_position_control_limits_params.yaml``):
    ``MPC_XY_VEL_MAX``, ``MPC_Z_VEL_MAX_UP``, ``MPC_Z_VEL_MAX_DN`` [m/s], ``MPC_TILTMAX_AIR``
    [deg], ``MPC_THR_MIN``/``MAX`` [0..1]; ``MPC_THR_HOVER``, ``MPC_THR_XY_MARG``
    (``multicopter_position_control_params.yaml``). ``MPC_ACC_DECOUPLE`` is PX4's boolean
    (int32 1/0): the tilt is computed as if there were no vertical acceleration.
    ``MPC_ACC_HOR``, ``MPC_ACC_UP_MAX``, ``MPC_ACC_DOWN_MAX`` [m/s^2] are the acceleration limits
    of PX4's autonomous-mode setpoint generation (:func:`slew_velocity`), ``MPC_LAND_SPEED``
    [m/s] its landing and blind-descent speed (:func:`failsafe_setpoint`).
    """

    MPC_XY_P: float = 0.95
    MPC_Z_P: float = 1.0
    MPC_XY_VEL_P_ACC: float = 1.8
    MPC_XY_VEL_I_ACC: float = 0.4
    MPC_XY_VEL_D_ACC: float = 0.2
    MPC_Z_VEL_P_ACC: float = 4.0
    MPC_Z_VEL_I_ACC: float = 2.0
    MPC_Z_VEL_D_ACC: float = 0.0
    MPC_XY_VEL_MAX: float = 12.0
    MPC_Z_VEL_MAX_UP: float = 3.0
    MPC_Z_VEL_MAX_DN: float = 1.5
    MPC_TILTMAX_AIR: float = 45.0
    MPC_THR_HOVER: float = 0.5
    MPC_THR_MIN: float = 0.12
    MPC_THR_MAX: float = 1.0
    MPC_THR_XY_MARG: float = 0.3
    MPC_ACC_DECOUPLE: int = 1
    MPC_ACC_HOR: float = 3.0
    MPC_ACC_UP_MAX: float = 4.0
    MPC_ACC_DOWN_MAX: float = 3.0
    MPC_LAND_SPEED: float = 0.7

    def __post_init__(self) -> None:
        # MulticopterPositionControl::parameters_update clamps MPC_THR_HOVER into
        # [MPC_THR_MIN, MPC_THR_MAX] and warns; a setting outside is an error here instead.
        if not 0.0 <= self.MPC_THR_MIN <= self.MPC_THR_HOVER <= self.MPC_THR_MAX <= 1.0:
            raise ValueError("need 0 <= MPC_THR_MIN <= MPC_THR_HOVER <= MPC_THR_MAX <= 1")
        if not 0.0 < self.MPC_TILTMAX_AIR < 90.0:
            raise ValueError("MPC_TILTMAX_AIR must be in (0, 90) degrees")
        if self.MPC_XY_VEL_P_ACC <= 0.0:
            raise ValueError("MPC_XY_VEL_P_ACC must be positive (the anti-windup divides by it)")

    @property
    def pos_p(self) -> np.ndarray:
        return np.array([self.MPC_XY_P, self.MPC_XY_P, self.MPC_Z_P])

    @property
    def vel_p(self) -> np.ndarray:
        return np.array([self.MPC_XY_VEL_P_ACC, self.MPC_XY_VEL_P_ACC, self.MPC_Z_VEL_P_ACC])

    @property
    def vel_i(self) -> np.ndarray:
        return np.array([self.MPC_XY_VEL_I_ACC, self.MPC_XY_VEL_I_ACC, self.MPC_Z_VEL_I_ACC])

    @property
    def vel_d(self) -> np.ndarray:
        return np.array([self.MPC_XY_VEL_D_ACC, self.MPC_XY_VEL_D_ACC, self.MPC_Z_VEL_D_ACC])


def _nan3() -> np.ndarray:
    return np.full(3, np.nan)


@dataclass(frozen=True)
class TrajectorySetpoint:
    """PX4's ``trajectory_setpoint``: NED position [m], velocity [m/s], acceleration [m/s^2],
    yaw [rad] and yaw rate [rad/s]; NaN = not set (see the module docstring)."""

    position: np.ndarray = field(default_factory=_nan3)
    velocity: np.ndarray = field(default_factory=_nan3)
    acceleration: np.ndarray = field(default_factory=_nan3)
    yaw: float = math.nan
    yawspeed: float = math.nan


@dataclass(frozen=True)
class VehicleState:
    """PX4's ``PositionControlStates``: NED position and velocity, the velocity's derivative
    (PX4 feeds the low-passed d/dt of the velocity estimate to the D term, not an accelerometer)
    and the heading [rad]. NaN marks an invalid estimate."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray = field(default_factory=lambda: np.zeros(3))
    yaw: float = 0.0


@dataclass(frozen=True)
class Limits:
    """Per-update limits, as ``MulticopterPositionControl::Run`` sets them every cycle (a
    takeoff ramp lowers ``vel_up``, ``MPC_TILTMAX_LND`` replaces the tilt before takeoff, the
    minimum thrust is 0 until flying). ``None`` takes the parameter."""

    vel_xy: float | None = None
    vel_up: float | None = None
    vel_down: float | None = None
    tilt: float | None = None  # rad
    thr_min: float | None = None


@dataclass(frozen=True)
class AttitudeSetpoint:
    """PX4's ``vehicle_attitude_setpoint`` as PositionControl fills it.

    ``q_d`` (w, x, y, z) is the rotation whose matrix has the body FRD axes, written in NED, as
    its columns (v_NED = R(q_d) v_FRD): the quaternion SET_ATTITUDE_TARGET carries and
    ATTITUDE_QUATERNION reports. ``roll``, ``pitch``, ``yaw`` are its Z-Y-X Euler angles (PX4
    logs them, it does not control with them). ``thrust`` is the collective thrust, normalised
    0..1; ``thrust_body`` the same as PX4's FRD vector (0, 0, -thrust). ``yaw_sp_move_rate``
    [rad/s] is the yaw-rate feed-forward for the attitude controller.
    """

    q_d: np.ndarray
    roll: float
    pitch: float
    yaw: float
    thrust: float
    yaw_sp_move_rate: float

    @property
    def thrust_body(self) -> np.ndarray:
        return np.array([0.0, 0.0, -self.thrust])


@dataclass(frozen=True)
class PositionControlOutput:
    """What one :meth:`PositionControl.update` produced: the setpoints as executed (PX4's
    ``vehicle_local_position_setpoint``, used e.g. by its land detector) and the attitude."""

    vel_sp: np.ndarray  # NED velocity setpoint after the P loop and the limits [m/s]
    acc_sp: np.ndarray  # NED acceleration setpoint after the PID [m/s^2]
    thr_sp: np.ndarray  # NED thrust vector, normalised (length = collective thrust)
    yaw_sp: float
    yawspeed_sp: float
    attitude: AttitudeSetpoint


def add_if_not_nan(setpoint: np.ndarray, addition: np.ndarray) -> np.ndarray:
    """ControlMath::addIfNotNanVector3f, per component: both finite -> sum; setpoint NaN ->
    the addition (which may be NaN); addition NaN -> the setpoint unchanged."""
    sp_ok = np.isfinite(setpoint)
    add_ok = np.isfinite(addition)
    return np.where(sp_ok & add_ok, setpoint + addition, np.where(sp_ok, setpoint, addition))


def _unit(v: np.ndarray) -> np.ndarray:
    """v / |v| with matrix::Vector::normalized's outcome for NaN (NaN) and zero (NaN) input."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / np.linalg.norm(v)


def constrain_xy(v0: np.ndarray, v1: np.ndarray, max_norm: float) -> np.ndarray:
    """ControlMath::constrainXY: v0 + v1 limited to ``max_norm``, v0 having priority.

    Used to cap the horizontal velocity setpoint: v0 is the position-error term, v1 the
    feed-forward. If v0 alone reaches the limit the result is v0 scaled to it; otherwise v1 is
    shortened to s u1 with |v0 + s u1| = max, s = -m + sqrt(m^2 - c), m = u1.v0,
    c = |v0|^2 - max^2. NaN in v1 (no feed-forward to add) propagates, as in PX4.
    """
    v0 = np.asarray(v0, dtype=float)
    v1 = np.asarray(v1, dtype=float)
    n01 = np.linalg.norm(v0 + v1)
    n0 = np.linalg.norm(v0)
    if n01 <= max_norm:
        return v0 + v1
    if n0 >= max_norm:
        return _unit(v0) * max_norm
    if np.linalg.norm(v1 - v0) < 0.001:
        return _unit(v0) * max_norm
    if n0 < 0.001:
        return _unit(v1) * max_norm
    u1 = _unit(v1)
    m = float(u1 @ v0)
    c = float(v0 @ v0) - max_norm * max_norm
    return v0 + u1 * (-m + math.sqrt(m * m - c))


def limit_tilt(body_unit: np.ndarray, world_unit: np.ndarray, max_angle: float) -> np.ndarray:
    """ControlMath::limitTilt: rotate ``body_unit`` towards ``world_unit`` until the angle
    between them is at most ``max_angle`` [rad]; exactly parallel input tilts about x."""
    dot = float(body_unit @ world_unit)
    angle = min(math.acos(max(-1.0, min(1.0, dot))), max_angle)
    rejection = body_unit - dot * world_unit
    if float(rejection @ rejection) < _FLT_EPSILON:
        rejection = np.array([1.0, 0.0, 0.0])
    return math.cos(angle) * world_unit + math.sin(angle) * _unit(rejection)


def position_stage(
    pos_sp: np.ndarray,
    vel_sp_ff: np.ndarray,
    pos: np.ndarray,
    params: MpcParams,
    vel_xy_max: float,
    vel_up_max: float,
    vel_down_max: float,
) -> np.ndarray:
    """PositionControl::_positionControl: the velocity setpoint.

    v_sp = K_pos (p_sp - p) + v_ff, each term dropped where NaN; horizontally |v_sp| <=
    ``vel_xy_max`` with the position term first (:func:`constrain_xy`); vertically
    -``vel_up_max`` <= v_sp_z <= ``vel_down_max`` (NED: negative is up).
    """
    vel_sp_position = (pos_sp - pos) * params.pos_p
    vel_sp = add_if_not_nan(vel_sp_ff, vel_sp_position)
    vel_sp_position = np.where(np.isfinite(vel_sp_position), vel_sp_position, 0.0)
    vel_sp[:2] = constrain_xy(vel_sp_position[:2], (vel_sp - vel_sp_position)[:2], vel_xy_max)
    vel_sp[2] = np.clip(vel_sp[2], -vel_up_max, vel_down_max)
    return vel_sp


def acceleration_to_thrust(
    acc_sp: np.ndarray, params: MpcParams, tilt_max: float, thr_min: float
) -> np.ndarray:
    """PositionControl::_accelerationControl: the NED thrust vector of an acceleration setpoint.

    The body z axis (FRD, pointing down) is b_z = unit(-a_x, -a_y, g) (g - a_z instead of g
    with ``MPC_ACC_DECOUPLE`` = 0), tilted at most ``tilt_max`` from the vertical
    (:func:`limit_tilt`). The vertical thrust is T_z = a_z T_h / g - T_h with T_h =
    ``MPC_THR_HOVER``; the collective thrust T = min(T_z / b_z,z, -thr_min) keeps that vertical
    component on the tilted axis; thr = T b_z (T < 0: the thrust points up).
    """
    hover = params.MPC_THR_HOVER
    z_specific_force = -CONSTANTS_ONE_G
    if not params.MPC_ACC_DECOUPLE:
        z_specific_force += acc_sp[2]
    body_z = _unit(np.array([-acc_sp[0], -acc_sp[1], -z_specific_force]))
    body_z = limit_tilt(body_z, _DOWN, tilt_max)
    thrust_ned_z = acc_sp[2] * (hover / CONSTANTS_ONE_G) - hover
    collective = min(thrust_ned_z / body_z[2], -thr_min)
    return body_z * collective


def thrust_to_attitude(thr_sp: np.ndarray, yaw_sp: float, yaw_rate: float) -> AttitudeSetpoint:
    """ControlMath::thrustToAttitude / bodyzToAttitude: the attitude that points the body z
    axis along -thr and the nose along ``yaw_sp``.

    b_z = unit(-thr) (level if |thr| ~ 0); y_C = (-sin psi, cos psi, 0); b_x = unit(y_C x b_z)
    (negated when upside down, straight down when b_z is horizontal); b_y = b_z x b_x;
    R = [b_x b_y b_z]. A forward (north) thrust at yaw 0 gives a negative pitch: nose down.
    """
    body_z = -np.asarray(thr_sp, dtype=float)
    if float(body_z @ body_z) < _FLT_EPSILON:
        body_z = _DOWN.copy()
    body_z = _unit(body_z)
    y_c = np.array([-math.sin(yaw_sp), math.cos(yaw_sp), 0.0])
    body_x = np.cross(y_c, body_z)
    if body_z[2] < 0.0:
        body_x = -body_x
    if abs(body_z[2]) < 1e-6:
        body_x = _DOWN.copy()
    body_x = _unit(body_x)
    body_y = np.cross(body_z, body_x)
    r_sp = np.column_stack((body_x, body_y, body_z)).ravel().tolist()
    roll, pitch, yaw = zyx_euler_from_rows(r_sp)
    return AttitudeSetpoint(
        q_d=np.array(rows_to_quat_wxyz(r_sp)),
        roll=roll,
        pitch=pitch,
        yaw=yaw,
        thrust=float(np.linalg.norm(thr_sp)),
        yaw_sp_move_rate=yaw_rate,
    )


def input_valid(setpoint: TrajectorySetpoint, state: VehicleState) -> bool:
    """PositionControl::_inputValid: every axis has a finite position, velocity or acceleration
    setpoint; x and y are set or unset together at each order; a controlled position needs a
    finite position estimate, a controlled velocity a finite velocity and its derivative."""
    p, v, a = setpoint.position, setpoint.velocity, setpoint.acceleration
    fp, fv, fa = np.isfinite(p), np.isfinite(v), np.isfinite(a)
    if not np.all(fp | fv | fa):
        return False
    if fp[0] != fp[1] or fv[0] != fv[1] or fa[0] != fa[1]:
        return False
    if np.any(fp & ~np.isfinite(state.position)):
        return False
    vel_est_ok = np.isfinite(state.velocity) & np.isfinite(state.acceleration)
    return not np.any(fv & ~vel_est_ok)


class PositionControl:
    """PX4's PositionControl: the cascade of :func:`position_stage`, the velocity PID with its
    anti-windups, :func:`acceleration_to_thrust` and :func:`thrust_to_attitude`.

    The only state is the velocity integrator ``vel_int`` [m/s^2]. One :meth:`update` is one
    PX4 cycle (``PositionControl::update``); ``dt`` is the time since the last one (PX4
    constrains it to 2..40 ms).
    """

    def __init__(self, params: MpcParams | None = None) -> None:
        self.params = params or MpcParams()
        self.vel_int = np.zeros(3)

    def reset_integral(self) -> None:
        """PositionControl::resetIntegral (mc_pos_control does it while landed)."""
        self.vel_int = np.zeros(3)

    def update(
        self,
        state: VehicleState,
        setpoint: TrajectorySetpoint,
        dt: float,
        limits: Limits | None = None,
    ) -> PositionControlOutput | None:
        """One cycle; ``None`` (and the integrator untouched) when the input is not valid
        (:func:`input_valid`) or the result is not finite, as PX4 returns false."""
        if not input_valid(setpoint, state):
            return None
        p = self.params
        lim = limits or Limits()
        vel_sp = position_stage(
            np.asarray(setpoint.position, dtype=float),
            np.array(setpoint.velocity, dtype=float),
            np.asarray(state.position, dtype=float),
            p,
            p.MPC_XY_VEL_MAX if lim.vel_xy is None else lim.vel_xy,
            p.MPC_Z_VEL_MAX_UP if lim.vel_up is None else lim.vel_up,
            p.MPC_Z_VEL_MAX_DN if lim.vel_down is None else lim.vel_down,
        )
        tilt = math.radians(p.MPC_TILTMAX_AIR) if lim.tilt is None else lim.tilt
        # PositionControl::setThrustLimits keeps a tiny minimum to infer the thrust direction
        thr_min = max(p.MPC_THR_MIN if lim.thr_min is None else lim.thr_min, 10e-4)
        acc_sp, thr_sp, vel_int = self._velocity_stage(
            vel_sp, np.asarray(setpoint.acceleration, dtype=float), state, dt, tilt, thr_min
        )
        if not (np.all(np.isfinite(acc_sp)) and np.all(np.isfinite(thr_sp))):
            return None
        self.vel_int = vel_int
        yawspeed_sp = setpoint.yawspeed if math.isfinite(setpoint.yawspeed) else 0.0
        yaw_sp = setpoint.yaw if math.isfinite(setpoint.yaw) else state.yaw
        return PositionControlOutput(
            vel_sp=vel_sp,
            acc_sp=acc_sp,
            thr_sp=thr_sp,
            yaw_sp=yaw_sp,
            yawspeed_sp=yawspeed_sp,
            attitude=thrust_to_attitude(thr_sp, yaw_sp, yawspeed_sp),
        )

    def _velocity_stage(
        self,
        vel_sp: np.ndarray,
        acc_ff: np.ndarray,
        state: VehicleState,
        dt: float,
        tilt: float,
        thr_min: float,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """PositionControl::_velocityControl: (acceleration setpoint, thrust, new integrator).

        a_sp = K_P e + i - K_D dv/dt (e = v_sp - v) plus the feed-forward, NaN terms dropped.
        Thrust limits: vertical first, keeping ``MPC_THR_XY_MARG`` for the horizontal
        (|T_z| <= sqrt(T_max^2 - min(|T_xy|, margin)^2)), then |T_xy| <= sqrt(T_max^2 - T_z^2).
        Anti-windup: vertically the error is not integrated while the thrust is at a limit
        and the error pushes further into it; horizontally a tracking anti-windup (Rundqwist
        1990) integrates e - (2 / K_P)(a_sp,xy - a_produced,xy) when the produced acceleration
        is smaller than the one asked. The vertical integrator stays within +-g.
        """
        p = self.params
        hover = p.MPC_THR_HOVER
        thr_max = p.MPC_THR_MAX
        vel_int = self.vel_int.copy()
        vel_int[2] = np.clip(vel_int[2], -CONSTANTS_ONE_G, CONSTANTS_ONE_G)

        vel_error = vel_sp - np.asarray(state.velocity, dtype=float)
        acc_sp_velocity = (
            vel_error * p.vel_p + vel_int - np.asarray(state.acceleration, dtype=float) * p.vel_d
        )
        acc_sp = add_if_not_nan(acc_ff, acc_sp_velocity)
        thr_sp = acceleration_to_thrust(acc_sp, p, tilt, thr_min)

        if (thr_sp[2] >= -thr_min and vel_error[2] >= 0.0) or (
            thr_sp[2] <= -thr_max and vel_error[2] <= 0.0
        ):
            vel_error[2] = 0.0

        thrust_sp_xy = thr_sp[:2].copy()
        thrust_sp_xy_norm = float(np.linalg.norm(thrust_sp_xy))
        thrust_max_squared = thr_max * thr_max
        allocated_xy = min(thrust_sp_xy_norm, p.MPC_THR_XY_MARG)
        thr_sp[2] = max(thr_sp[2], -math.sqrt(thrust_max_squared - allocated_xy * allocated_xy))
        thrust_max_xy_squared = thrust_max_squared - thr_sp[2] * thr_sp[2]
        thrust_max_xy = math.sqrt(thrust_max_xy_squared) if thrust_max_xy_squared > 0.0 else 0.0
        if thrust_sp_xy_norm > thrust_max_xy:
            thr_sp[:2] = thrust_sp_xy / thrust_sp_xy_norm * thrust_max_xy

        acc_sp_xy_produced = thr_sp[:2] * (CONSTANTS_ONE_G / hover)
        arw_gain = 2.0 / p.MPC_XY_VEL_P_ACC
        acc_sp_xy = acc_sp[:2]
        saturated = float(acc_sp_xy @ acc_sp_xy) > float(acc_sp_xy_produced @ acc_sp_xy_produced)
        acc_limited_xy = acc_sp_xy_produced if saturated else acc_sp_xy
        vel_error[:2] = vel_error[:2] - arw_gain * (acc_sp_xy - acc_limited_xy)

        vel_error = np.where(np.isfinite(vel_error), vel_error, 0.0)
        return acc_sp, thr_sp, vel_int + vel_error * p.vel_i * dt


def failsafe_setpoint(state: VehicleState, params: MpcParams) -> TrajectorySetpoint:
    """MulticopterPositionControl::generateFailsafeSetpoint, flown when :meth:`update` refuses.

    With a horizontal velocity estimate: stop (v_xy = 0), else level (a_xy = 0) and sink at
    ``MPC_LAND_SPEED``. With a vertical velocity estimate: v_z = 0 unless already sinking, else
    v_z unset and a_z = +0.3 m/s^2 (a little less thrust than hover: a blind descent).
    """
    vel = np.asarray(state.velocity, dtype=float)
    velocity = _nan3()
    acceleration = _nan3()
    if np.all(np.isfinite(vel[:2])):
        velocity[:2] = 0.0
    else:
        acceleration[:2] = 0.0
        velocity[2] = params.MPC_LAND_SPEED
    if math.isfinite(vel[2]):
        if not math.isfinite(velocity[2]):
            velocity[2] = 0.0
    else:
        velocity[2] = math.nan
        acceleration[2] = 0.3
    return TrajectorySetpoint(velocity=velocity, acceleration=acceleration)


def slew_velocity(
    v_prev: np.ndarray, v_target: np.ndarray, dt: float, params: MpcParams
) -> np.ndarray:
    """Move a velocity setpoint towards ``v_target`` with at most ``MPC_ACC_HOR`` horizontally
    (on the norm) and ``MPC_ACC_UP_MAX`` up / ``MPC_ACC_DOWN_MAX`` down [m/s^2].

    Where PX4 uses these limits: its autonomous modes (takeoff, hold, return, land, goto) shape
    their setpoints with a jerk-limited trajectory whose acceleration limits they are
    (FlightTaskAuto with src/lib/motion_planning; ``multicopter_autonomous_params.yaml``).
    This is the acceleration limit alone, without PX4's jerk limit (``MPC_JERK_AUTO``).
    Offboard setpoints are not shaped in PX4: mavlink_receiver publishes them to
    ``trajectory_setpoint`` as they come, so an offboard path must not call this.
    """
    v_prev = np.asarray(v_prev, dtype=float)
    dv = np.asarray(v_target, dtype=float) - v_prev
    dv_xy_max = params.MPC_ACC_HOR * dt
    n = float(np.linalg.norm(dv[:2]))
    if n > dv_xy_max:
        dv[:2] *= dv_xy_max / n
    dv[2] = np.clip(dv[2], -params.MPC_ACC_UP_MAX * dt, params.MPC_ACC_DOWN_MAX * dt)
    return v_prev + dv
