"""The PX4-like position controller (autopilot/position_control.py) against PX4's behaviour:
closed-loop step responses of a point mass, limits, NaN-masked axes and anti-windup."""

import math

import numpy as np
import pytest

from tetherkite.autopilot.position_control import (
    CONSTANTS_ONE_G,
    Limits,
    MpcParams,
    PositionControl,
    TrajectorySetpoint,
    VehicleState,
    acceleration_to_thrust,
    add_if_not_nan,
    constrain_xy,
    failsafe_setpoint,
    limit_tilt,
    slew_velocity,
    thrust_to_attitude,
)
from tetherkite.common.frames import quat_xyzw_rows

NAN = math.nan
CTRL_DT = 0.02  # 50 Hz, inside PX4's 2..40 ms
SUBSTEPS = 5  # the plant integrates at 250 Hz


def quat_wxyz_to_matrix(q):
    w, x, y, z = q
    return np.array(quat_xyzw_rows((x, y, z, w))).reshape(3, 3)


def _sp(pos=(NAN,) * 3, vel=(NAN,) * 3, acc=(NAN,) * 3, yaw=NAN, yawspeed=NAN):
    return TrajectorySetpoint(
        position=np.array(pos, dtype=float),
        velocity=np.array(vel, dtype=float),
        acceleration=np.array(acc, dtype=float),
        yaw=yaw,
        yawspeed=yawspeed,
    )


def _at(pos, vel=(0.0, 0.0, 0.0), yaw=0.0):
    return VehicleState(np.array(pos, float), np.array(vel, float), np.zeros(3), yaw)


class PointMass:
    """A point mass whose thrust follows the commanded attitude and collective thrust with a
    first-order lag (tau, standing in for the attitude loop): specific force
    f = -R(q_d) e_z * T * g / T_hover, plus gravity and an optional constant disturbance."""

    def __init__(self, hover=0.5, tau=0.08, pos=(0.0, 0.0, -2.0), disturbance=(0.0, 0.0, 0.0)):
        self.hover = hover
        self.tau = tau
        self.pos = np.array(pos, float)
        self.vel = np.zeros(3)
        self.force = np.array([0.0, 0.0, -CONSTANTS_ONE_G])  # starts in hover
        self.disturbance = np.array(disturbance, float)
        self._v_prev = self.vel.copy()
        self.acc_est = np.zeros(3)

    def state(self, yaw=0.0):
        return VehicleState(self.pos.copy(), self.vel.copy(), self.acc_est.copy(), yaw)

    def step(self, att, dt):
        r = quat_wxyz_to_matrix(att.q_d)
        target = -r[:, 2] * att.thrust * CONSTANTS_ONE_G / self.hover
        h = dt / SUBSTEPS
        for _ in range(SUBSTEPS):
            self.force += (target - self.force) * (h / self.tau)
            acc = self.force + np.array([0.0, 0.0, CONSTANTS_ONE_G]) + self.disturbance
            self.vel = self.vel + acc * h
            self.pos = self.pos + self.vel * h
        self.acc_est = (self.vel - self._v_prev) / dt
        self._v_prev = self.vel.copy()


def _fly(ctrl, plant, setpoint, seconds, limits=None):
    """Closed loop; returns per-cycle (t, position, velocity, output)."""
    log = []
    for k in range(int(round(seconds / CTRL_DT))):
        out = ctrl.update(plant.state(), setpoint, CTRL_DT, limits)
        assert out is not None
        plant.step(out.attitude, CTRL_DT)
        log.append(((k + 1) * CTRL_DT, plant.pos.copy(), plant.vel.copy(), out))
    return log


def _tilt(att) -> float:
    r = quat_wxyz_to_matrix(att.q_d)
    return math.acos(max(-1.0, min(1.0, r[2, 2])))


# --- hover and conventions ---------------------------------------------------------------


def test_hover_thrust_at_rest_equals_mpc_thr_hover():
    p = MpcParams()
    out = PositionControl(p).update(_at((1.0, 2.0, -3.0)), _sp(pos=(1.0, 2.0, -3.0)), CTRL_DT)
    assert out.attitude.thrust == pytest.approx(p.MPC_THR_HOVER, abs=1e-12)
    np.testing.assert_allclose(out.thr_sp, [0.0, 0.0, -p.MPC_THR_HOVER], atol=1e-12)
    np.testing.assert_allclose(out.attitude.q_d, [1.0, 0.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(out.attitude.thrust_body, [0.0, 0.0, -p.MPC_THR_HOVER])


def test_closed_loop_hover_settles_on_mpc_thr_hover():
    plant = PointMass(hover=0.5, pos=(0.4, -0.3, -2.5))
    log = _fly(PositionControl(), plant, _sp(pos=(0.0, 0.0, -2.0)), 15.0)
    assert log[-1][3].attitude.thrust == pytest.approx(0.5, abs=1e-4)
    assert _tilt(log[-1][3].attitude) < 1e-3
    assert np.linalg.norm(plant.pos - [0, 0, -2]) < 1e-3


def test_forward_acceleration_pitches_nose_down_in_frd():
    """A north acceleration at yaw 0 tilts the thrust north: negative pitch (nose down), as
    DESIGN.md's frame rule says; the thrust vector is -R e_z scaled by the collective."""
    p = MpcParams()
    thr = acceleration_to_thrust(np.array([1.0, 0.0, 0.0]), p, math.radians(45), 0.12)
    att = thrust_to_attitude(thr, 0.0, 0.0)
    assert att.pitch == pytest.approx(-math.atan(1.0 / CONSTANTS_ONE_G), abs=1e-9)
    assert att.roll == pytest.approx(0.0, abs=1e-12) and att.yaw == pytest.approx(0.0, abs=1e-12)
    r = quat_wxyz_to_matrix(att.q_d)
    np.testing.assert_allclose(-r[:, 2] * att.thrust, thr, atol=1e-12)
    # vertical component held at hover: T cos(tilt) = T_hover
    assert -thr[2] == pytest.approx(p.MPC_THR_HOVER, abs=1e-12)
    east = thrust_to_attitude(
        acceleration_to_thrust(np.array([0.0, 1.0, 0.0]), p, 1.0, 0.12), 0.0, 0.0
    )
    assert east.roll > 0.0  # east acceleration: right wing down, positive roll


def test_yaw_setpoint_sets_the_nose():
    att = thrust_to_attitude(np.array([0.0, 0.0, -0.5]), math.radians(90), 0.3)
    assert att.yaw == pytest.approx(math.pi / 2)
    r = quat_wxyz_to_matrix(att.q_d)
    np.testing.assert_allclose(r[:, 0], [0.0, 1.0, 0.0], atol=1e-12)  # body x points east
    assert att.yaw_sp_move_rate == 0.3


# --- step responses ------------------------------------------------------------------------


@pytest.mark.parametrize(
    "offset", [(1.5, 0.0, 0.0), (0.0, -1.5, 0.0), (0.0, 0.0, -1.5), (1.06, 1.06, 0.0)]
)
def test_reaches_a_1p5_m_offset_within_0p3_m_in_under_8_s(offset):
    plant = PointMass()
    start = plant.pos.copy()
    target = start + np.array(offset)
    log = _fly(PositionControl(), plant, _sp(pos=target, yaw=0.0), 10.0)
    t_reach = next(t for t, pos, *_ in log if np.linalg.norm(pos - target) < 0.3)
    assert t_reach < 8.0
    # and it stays there (no overshoot beyond the band afterwards)
    assert all(np.linalg.norm(pos - target) < 0.3 for t, pos, *_ in log if t >= t_reach)
    assert np.linalg.norm(log[-1][1] - target) < 0.02


def test_tracks_a_0p5_m_s_velocity_setpoint():
    """MAVSDK's set_velocity_ned flow: 0.5 m/s north, altitude held; the issue asks that 2 s of
    it move the vehicle 0.5-1.5 m. The PID (no setpoint weighting, as PX4) overshoots a few
    cm/s and the I term bleeds it off slowly (K_I / K_P = 0.22 /s)."""
    plant = PointMass()
    x0 = plant.pos[0]
    log = _fly(PositionControl(), plant, _sp(pos=(NAN, NAN, -2.0), vel=(0.5, 0.0, NAN)), 8.0)
    x_2s = next(pos[0] for t, pos, *_ in log if t >= 2.0 - 1e-9)
    assert 0.5 <= x_2s - x0 <= 1.5
    late = [v for t, _, v, _ in log if t >= 2.0]
    assert all(abs(v[0] - 0.5) < 0.06 and abs(v[1]) < 1e-9 for v in late)
    assert abs(log[-1][2][0] - 0.5) < 0.02
    assert abs(log[-1][1][2] + 2.0) < 0.01  # altitude held by its position setpoint


def test_velocity_setpoint_is_limited_like_px4():
    p = MpcParams(MPC_XY_VEL_MAX=2.0, MPC_Z_VEL_MAX_UP=1.0, MPC_Z_VEL_MAX_DN=0.5)
    out = PositionControl(p).update(_at((0, 0, 0)), _sp(pos=(100.0, 0.0, -50.0)), CTRL_DT)
    np.testing.assert_allclose(out.vel_sp, [2.0, 0.0, -1.0])
    out = PositionControl(p).update(_at((0, 0, 0)), _sp(pos=(0.0, 0.0, 50.0)), CTRL_DT)
    assert out.vel_sp[2] == pytest.approx(0.5)
    lim = Limits(vel_xy=0.5)
    out = PositionControl(p).update(_at((0, 0, 0)), _sp(pos=(0.0, 9.0, 0.0)), CTRL_DT, lim)
    np.testing.assert_allclose(out.vel_sp, [0.0, 0.5, 0.0])


@pytest.mark.parametrize("tilt_deg", [45.0, 20.0])
def test_tilt_never_exceeds_mpc_tiltmax_air(tilt_deg):
    p = MpcParams(MPC_TILTMAX_AIR=tilt_deg)
    plant = PointMass()
    log = _fly(PositionControl(p), plant, _sp(pos=(60.0, -40.0, -10.0)), 6.0)
    tilts = [_tilt(out.attitude) for *_, out in log]
    assert max(tilts) <= math.radians(tilt_deg) + 1e-9
    assert max(tilts) > math.radians(tilt_deg) - 1e-3  # the limit was actually reached
    assert max(np.linalg.norm(out.thr_sp) for *_, out in log) <= p.MPC_THR_MAX + 1e-12


def test_thrust_stays_within_mpc_thr_min_max():
    p = MpcParams(MPC_THR_MAX=0.8)
    ctrl = PositionControl(p)
    up = ctrl.update(_at((0, 0, 0)), _sp(pos=(0.0, 0.0, -30.0)), CTRL_DT)
    assert up.attitude.thrust == pytest.approx(0.8)
    climbing = _at((0, 0, 0), vel=(0.0, 0.0, -1.0))  # still climbing, asked to go down
    down = PositionControl(p).update(climbing, _sp(pos=(0.0, 0.0, 30.0)), CTRL_DT)
    assert down.attitude.thrust == pytest.approx(p.MPC_THR_MIN)


def test_horizontal_margin_is_kept_when_vertical_thrust_saturates():
    """MPC_THR_XY_MARG: with full vertical demand, min(|T_xy|, margin) is still available."""
    p = MpcParams(MPC_THR_HOVER=0.7, MPC_TILTMAX_AIR=60.0)
    out = PositionControl(p).update(
        _at((0, 0, 0)), _sp(pos=(NAN, NAN, -30.0), acc=(9.0, 0.0, NAN)), CTRL_DT
    )
    t = out.thr_sp
    assert np.linalg.norm(t) == pytest.approx(p.MPC_THR_MAX)
    assert np.linalg.norm(t[:2]) == pytest.approx(p.MPC_THR_XY_MARG, abs=1e-9)
    assert -t[2] == pytest.approx(math.sqrt(1.0 - p.MPC_THR_XY_MARG**2))


def test_integrator_removes_a_constant_disturbance():
    """A steady push (a taut tether, wind) of 1 m/s^2 east: the I term takes it over."""
    plant = PointMass(disturbance=(0.0, 1.0, 0.0))
    ctrl = PositionControl()
    log = _fly(ctrl, plant, _sp(pos=(0.0, 0.0, -2.0)), 25.0)
    assert np.linalg.norm(log[-1][1] - [0.0, 0.0, -2.0]) < 0.02
    assert ctrl.vel_int[1] == pytest.approx(-1.0, abs=0.02)


# --- NaN-masked axes, as PX4's trajectory_setpoint ---------------------------------------------


def test_every_axis_needs_a_setpoint_and_xy_come_in_pairs():
    ctrl = PositionControl()
    state = _at((0, 0, -2))
    assert ctrl.update(state, _sp(pos=(1.0, 2.0, NAN)), CTRL_DT) is None  # z unset
    assert ctrl.update(state, _sp(pos=(1.0, NAN, -2.0)), CTRL_DT) is None  # x without y
    assert ctrl.update(state, _sp(vel=(NAN, 0.0, 0.0)), CTRL_DT) is None
    assert ctrl.update(state, _sp(), CTRL_DT) is None
    no_pos = VehicleState(np.full(3, NAN), np.zeros(3), np.zeros(3), 0.0)
    assert ctrl.update(no_pos, _sp(pos=(0.0, 0.0, -2.0)), CTRL_DT) is None
    assert ctrl.update(no_pos, _sp(vel=(0.0, 0.0, 0.0)), CTRL_DT) is not None
    np.testing.assert_array_equal(ctrl.vel_int, 0.0)


def test_position_and_velocity_setpoint_is_p_plus_feed_forward():
    p = MpcParams()
    out = PositionControl(p).update(
        _at((0, 0, -2)), _sp(pos=(1.0, 0.0, -2.0), vel=(0.3, 0.2, 0.1)), CTRL_DT
    )
    np.testing.assert_allclose(out.vel_sp, [p.MPC_XY_P * 1.0 + 0.3, 0.2, 0.1])


def test_feed_forward_gives_way_to_the_position_term_at_the_limit():
    v = constrain_xy(np.array([3.0, 0.0]), np.array([0.0, 10.0]), 5.0)
    assert np.linalg.norm(v) == pytest.approx(5.0)
    assert v[0] == pytest.approx(3.0) and v[1] == pytest.approx(4.0)
    np.testing.assert_allclose(
        constrain_xy(np.array([8.0, 0.0]), np.array([0.0, 1.0]), 5.0), [5, 0]
    )
    np.testing.assert_allclose(
        constrain_xy(np.array([1.0, 1.0]), np.array([1.0, 0.0]), 5.0), [2, 1]
    )


def test_altitude_free_axis_is_rate_controlled_only():
    """z position NaN with a vz setpoint: the vertical velocity setpoint is vz as given,
    whatever the altitude, and in closed loop the vehicle climbs at it (x, y held)."""
    p = MpcParams()
    for z in (-2.0, -40.0, 3.0):
        out = PositionControl(p).update(
            _at((0, 0, z)), _sp(pos=(0.0, 0.0, NAN), vel=(NAN, NAN, -0.5)), CTRL_DT
        )
        assert out.vel_sp[2] == -0.5
    plant = PointMass(pos=(0.0, 0.0, -2.0))
    log = _fly(PositionControl(p), plant, _sp(pos=(0.0, 0.0, NAN), vel=(NAN, NAN, -0.5)), 5.0)
    assert all(abs(v[2] + 0.5) < 0.05 for t, _, v, _ in log if t >= 2.0)
    assert -2.0 - 2.8 < log[-1][1][2] < -2.0 - 2.0  # about 2.5 m up in 5 s
    assert np.linalg.norm(log[-1][1][:2]) < 1e-9


def test_acceleration_setpoint_only():
    """Position and velocity NaN: the acceleration is flown as given (PX4 ocm.acceleration)."""
    p = MpcParams()
    out = PositionControl(p).update(
        _at((5, 5, -2), vel=(1.0, 0.0, 0.0)), _sp(acc=(1.0, -0.5, 0.0)), CTRL_DT
    )
    np.testing.assert_allclose(out.acc_sp, [1.0, -0.5, 0.0])
    np.testing.assert_allclose(out.thr_sp[:2] * CONSTANTS_ONE_G / p.MPC_THR_HOVER, [1.0, -0.5])
    assert np.all(np.isnan(out.vel_sp[:2]))


def test_acceleration_feed_forward_adds_to_the_pid():
    p = MpcParams()
    out = PositionControl(p).update(
        _at((0, 0, -2)), _sp(vel=(0.5, 0.0, NAN), acc=(0.2, 0.0, NAN)), CTRL_DT
    )
    assert out is None  # z has no setpoint at all
    out = PositionControl(p).update(
        _at((0, 0, -2)), _sp(vel=(0.5, 0.0, 0.0), acc=(0.2, 0.0, 0.0)), CTRL_DT
    )
    assert out.acc_sp[0] == pytest.approx(0.2 + p.MPC_XY_VEL_P_ACC * 0.5)


def test_yaw_and_yaw_rate_defaults_as_px4():
    ctrl = PositionControl()
    out = ctrl.update(_at((0, 0, -2), yaw=1.2), _sp(pos=(0.0, 0.0, -2.0)), CTRL_DT)
    assert out.yaw_sp == 1.2 and out.yawspeed_sp == 0.0  # NaN yaw holds the heading
    out = ctrl.update(_at((0, 0, -2), yaw=1.2), _sp(pos=(0.0, 0.0, -2.0), yawspeed=0.4), CTRL_DT)
    assert out.yaw_sp == 1.2 and out.attitude.yaw_sp_move_rate == 0.4
    out = ctrl.update(_at((0, 0, -2)), _sp(pos=(0.0, 0.0, -2.0), yaw=-2.0), CTRL_DT)
    assert out.attitude.yaw == pytest.approx(-2.0)


def test_add_if_not_nan():
    a = add_if_not_nan(np.array([1.0, NAN, 2.0, NAN]), np.array([1.0, 3.0, NAN, NAN]))
    np.testing.assert_array_equal(a[:3], [2.0, 3.0, 2.0])
    assert math.isnan(a[3])


def test_failsafe_setpoint_as_generate_failsafe_setpoint():
    p = MpcParams()
    fs = failsafe_setpoint(_at((0, 0, -5), vel=(1.0, 2.0, 0.3)), p)
    np.testing.assert_array_equal(fs.velocity, [0.0, 0.0, 0.0])
    assert np.all(np.isnan(fs.position)) and np.all(np.isnan(fs.acceleration))
    blind_xy = VehicleState(np.zeros(3), np.array([NAN, NAN, 0.0]), np.zeros(3), 0.0)
    fs = failsafe_setpoint(blind_xy, p)
    assert fs.velocity[2] == p.MPC_LAND_SPEED
    np.testing.assert_array_equal(fs.acceleration[:2], [0.0, 0.0])
    blind = VehicleState(np.zeros(3), np.full(3, NAN), np.zeros(3), 0.0)
    fs = failsafe_setpoint(blind, p)
    assert math.isnan(fs.velocity[2]) and fs.acceleration[2] == 0.3
    # and the controller accepts it: a blind descent with a bit less than hover thrust
    out = PositionControl(p).update(blind, fs, CTRL_DT)
    assert out.attitude.thrust < p.MPC_THR_HOVER


# --- anti-windup --------------------------------------------------------------------------


def test_vertical_integrator_frozen_while_thrust_saturated():
    """The climb asks for more than MPC_THR_MAX: the vertical error is not integrated."""
    p = MpcParams(MPC_THR_MAX=0.55)
    ctrl = PositionControl(p)
    for _ in range(200):
        out = ctrl.update(_at((0, 0, 0)), _sp(pos=(0.0, 0.0, NAN), vel=(0.0, 0.0, -3.0)), CTRL_DT)
        assert out.thr_sp[2] == pytest.approx(-0.55)
    assert ctrl.vel_int[2] == 0.0
    # and at minimum thrust while asking to go down (still climbing at 1 m/s)
    ctrl = PositionControl(p)
    climbing = _at((0, 0, 0), vel=(0.0, 0.0, -1.0))
    for _ in range(200):
        out = ctrl.update(climbing, _sp(pos=(0.0, 0.0, NAN), vel=(0.0, 0.0, 1.5)), CTRL_DT)
        assert out.attitude.thrust == pytest.approx(p.MPC_THR_MIN)
    assert ctrl.vel_int[2] == 0.0


def test_vertical_integrator_bounded_by_one_g():
    ctrl = PositionControl()
    ctrl.vel_int = np.array([0.0, 0.0, -50.0])
    out = ctrl.update(_at((0, 0, 0)), _sp(pos=(0.0, 0.0, 0.0)), CTRL_DT)
    assert out is not None
    assert ctrl.vel_int[2] >= -CONSTANTS_ONE_G - 1e-9


def test_horizontal_tracking_anti_windup_unwinds_while_tilt_saturated():
    """A 5 m/s error against a 20 deg tilt limit: the I term gets e - (2/K_P)(a_sp - a_prod),
    which is negative here, so it does not wind up (without saturation it would grow)."""
    p = MpcParams(MPC_TILTMAX_AIR=20.0)
    saturated, free = PositionControl(p), PositionControl(MpcParams(MPC_TILTMAX_AIR=89.0))
    sp = _sp(pos=(NAN, NAN, 0.0), vel=(5.0, 0.0, NAN))
    for _ in range(50):
        saturated.update(_at((0, 0, 0)), sp, CTRL_DT)
        free.update(_at((0, 0, 0)), sp, CTRL_DT)
    assert saturated.vel_int[0] <= 0.0
    assert free.vel_int[0] == pytest.approx(5.0 * p.MPC_XY_VEL_I_ACC * 50 * CTRL_DT, rel=1e-9)


def test_tracking_anti_windup_settles_where_px4s_formula_says():
    """Held at a 5 m/s error against a 20 deg tilt limit, the integrator stops where the
    tracking term cancels: e = (2 / K_P)(a_sp - a_prod), i.e. i = a_prod - K_P e / 2, with
    a_prod = g tan(20 deg). A plain PI would integrate without bound."""
    p = MpcParams(MPC_TILTMAX_AIR=20.0)
    ctrl = PositionControl(p)
    sp = _sp(pos=(NAN, NAN, 0.0), vel=(5.0, 0.0, NAN))
    for _ in range(3000):
        out = ctrl.update(_at((0, 0, 0)), sp, CTRL_DT)
    a_prod = CONSTANTS_ONE_G * math.tan(math.radians(20.0))
    assert out.thr_sp[0] * CONSTANTS_ONE_G / p.MPC_THR_HOVER == pytest.approx(a_prod)
    assert ctrl.vel_int[0] == pytest.approx(a_prod - p.MPC_XY_VEL_P_ACC * 5.0 / 2, abs=1e-6)
    assert ctrl.vel_int[1] == 0.0


# --- helpers -------------------------------------------------------------------------------


def test_limit_tilt():
    b = limit_tilt(np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]), math.radians(30))
    assert math.degrees(math.acos(b[2])) == pytest.approx(30.0)
    assert b[0] > 0 and abs(b[1]) < 1e-12
    straight = limit_tilt(np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 1.0]), 0.5)
    np.testing.assert_allclose(straight, [0.0, 0.0, 1.0], atol=1e-12)


def test_slew_velocity_uses_mpc_acc_hor_and_vertical_limits():
    p = MpcParams()
    v = slew_velocity(np.zeros(3), np.array([10.0, 10.0, -10.0]), 0.1, p)
    assert np.linalg.norm(v[:2]) == pytest.approx(p.MPC_ACC_HOR * 0.1)
    assert v[2] == pytest.approx(-p.MPC_ACC_UP_MAX * 0.1)
    v = slew_velocity(np.zeros(3), np.array([0.0, 0.0, 10.0]), 0.1, p)
    assert v[2] == pytest.approx(p.MPC_ACC_DOWN_MAX * 0.1)
    np.testing.assert_allclose(slew_velocity(np.zeros(3), [0.1, 0, 0], 0.1, p), [0.1, 0, 0])


def test_params_carry_px4_names_and_defaults():
    p = MpcParams()
    assert (p.MPC_XY_P, p.MPC_Z_P) == (0.95, 1.0)
    assert (p.MPC_XY_VEL_P_ACC, p.MPC_XY_VEL_I_ACC, p.MPC_XY_VEL_D_ACC) == (1.8, 0.4, 0.2)
    assert (p.MPC_Z_VEL_P_ACC, p.MPC_Z_VEL_I_ACC, p.MPC_Z_VEL_D_ACC) == (4.0, 2.0, 0.0)
    assert (p.MPC_XY_VEL_MAX, p.MPC_Z_VEL_MAX_UP, p.MPC_Z_VEL_MAX_DN) == (12.0, 3.0, 1.5)
    assert (p.MPC_TILTMAX_AIR, p.MPC_THR_HOVER, p.MPC_THR_MIN, p.MPC_THR_MAX) == (
        45.0,
        0.5,
        0.12,
        1.0,
    )
    assert (p.MPC_THR_XY_MARG, p.MPC_ACC_HOR) == (0.3, 3.0)
    with pytest.raises(ValueError):
        MpcParams(MPC_THR_HOVER=0.05)
    with pytest.raises(ValueError):
        MpcParams(MPC_TILTMAX_AIR=95.0)
