"""The PD law (Eq. 30-32), the mixer (Eq. 8, 10), setpoint checks, commander rules, the rover's
drive. The frames are tests/common/test_frames.py's, Eq. 20 tests/common/test_rover_law.py's."""

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from tetherkite.autopilot.attitude import AttitudeTarget, pd_axes
from tetherkite.autopilot.commander import Commander, OffboardFlags, Result
from tetherkite.autopilot.drone import DroneControl, DronePhysics
from tetherkite.autopilot.mixer import hover_speed, max_thrust, mix_rotors
from tetherkite.autopilot.params import AutopilotParams
from tetherkite.autopilot.rover_control import unicycle_command, wheel_speeds
from tetherkite.autopilot.setpoints import InvalidSetpoint, parse_attitude_target
from tetherkite.common import frames
from tetherkite.common.px4_modes import LAND, LOITER, OFFBOARD, Mode
from tetherkite.sim.state import WorldState

# Eq. 10's mixer as the matrix autopilot/mixer.py's docstring writes it: rotors 1..4 by the
# (roll, pitch, yaw) deviation
MIXER = np.array([[0.0, -1.0, 1.0], [1.0, 0.0, -1.0], [0.0, 1.0, 1.0], [-1.0, 0.0, -1.0]])


def test_pd_law_eq30_32():
    tgt = AttitudeTarget(phi=0.1, theta=0.2, psi=0.3, psi_rate=0.5)
    dev = pd_axes(tgt, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (100.0,) * 3, (20.0,) * 3)
    assert np.allclose(dev, [100 * 0.1 - 20 * 1.0, 100 * 0.2, 100 * 0.3 + 20 * 0.5])
    # the yaw error goes the short way across the seam
    d = pd_axes(AttitudeTarget(psi=3.1), (0.0, 0.0, -3.1), (0.0,) * 3, (1.0,) * 3, (0.0,) * 3)
    assert d[2] == pytest.approx(6.2 - 2 * math.pi, abs=1e-12)  # -0.083: down through -pi


def test_pd_law_and_mixer_are_eq30_32_and_the_eq10_matrix_for_random_inputs():
    rng = np.random.default_rng(9)
    for _ in range(200):
        tgt = AttitudeTarget(*rng.normal(size=6))
        eta, rate = rng.normal(size=3), rng.normal(size=3)
        k_p, k_d = rng.uniform(1, 200, 3), rng.uniform(0, 40, 3)
        d = pd_axes(tgt, tuple(eta), tuple(rate), tuple(k_p), tuple(k_d))
        err = np.array([tgt.phi - eta[0], tgt.theta - eta[1], frames.wrap_pi(tgt.psi - eta[2])])
        err_rate = np.array([tgt.phi_rate, tgt.theta_rate, tgt.psi_rate]) - rate
        assert np.allclose(d, k_p * err + k_d * err_rate, rtol=1e-12, atol=1e-12)
        w_h, top = rng.uniform(0, 150), 150.0
        expected = np.clip(w_h + MIXER @ np.array(d), 0.0, top)
        assert np.allclose(mix_rotors(w_h, *d, top), expected, rtol=1e-12, atol=1e-12)


def test_hover_speed_eq8_paper_numbers():
    f_eq = math.hypot(4 * math.cos(1.22), 4 * math.sin(1.22) + 9.81)
    assert f_eq == pytest.approx(13.64, abs=0.01)
    assert hover_speed(f_eq, 2.2e-4) == pytest.approx(124.5, abs=0.2)
    assert max_thrust(2.2e-4, 200.0) == pytest.approx(4 * 2.2e-4 * 200**2)


def _mix(w_h: float, dev, top: float) -> np.ndarray:
    return np.array(mix_rotors(w_h, *(float(d) for d in dev), top))


def test_mixer_moments_have_eq10_signs():
    k_f, arm, w_h = 2.2e-4, 0.12, 124.5
    # the mixer's matrix, column by column (exact: below the rotor limit it is linear)
    mixer = np.array([_mix(w_h, e, 1000.0) - w_h for e in np.eye(3)]).T
    # Eq. 10 moments as a map of the four rotor forces (yaw: drag ~ thrust, same signs)
    a = np.array([[0, arm, 0, -arm], [-arm, 0, arm, 0], [1, -1, 1, -1]], dtype=float)
    jac = a @ (2 * k_f * w_h * mixer)  # d moments / d deviation, linearised at w_h
    assert np.allclose(jac, np.diag(np.diag(jac)))
    assert np.all(np.diag(jac) > 0)
    assert np.allclose(mixer.sum(axis=0), 0.0)  # deviations leave the collective (1st order)
    for axis in range(3):
        dev = np.zeros(3)
        dev[axis] = 5.0
        f = k_f * _mix(w_h, dev, 1000.0) ** 2
        assert (a @ f)[axis] > 0
    w = _mix(10.0, [0, 0, 50.0], 30.0)
    assert np.all(w >= 0) and np.all(w <= 30.0)


def _att(**kw):
    base = dict(
        time_boot_ms=0,
        target_system=1,
        target_component=1,
        type_mask=7,
        q=[1.0, 0.0, 0.0, 0.0],
        body_roll_rate=0.0,
        body_pitch_rate=0.0,
        body_yaw_rate=0.0,
        thrust=0.5,
    )
    base.update(kw)
    return mavlink2.MAVLink_set_attitude_target_message(**base)


@pytest.mark.parametrize(
    "kw,field",
    [
        (dict(q=[float("nan"), 0, 0, 0]), "q"),
        (dict(q=[0.5, 0.0, 0.0, 0.0]), "q"),
        (dict(thrust=-0.1), "thrust"),
        (dict(thrust=1.2), "thrust"),
        (dict(thrust=float("nan")), "thrust"),
        (dict(type_mask=7 | 8), "type_mask"),
        (dict(type_mask=3, body_yaw_rate=float("inf")), "body_yaw_rate"),
    ],
)
def test_invalid_attitude_setpoints_name_the_field(kw, field):
    with pytest.raises(InvalidSetpoint) as e:
        parse_attitude_target(_att(**kw))
    assert e.value.field == field
    assert "expected" in str(e.value)


def test_ignored_fields_may_be_nan():
    sp = parse_attitude_target(
        _att(type_mask=7 | 64, thrust=float("nan"), body_yaw_rate=float("nan"))
    )
    assert sp.thrust is None and sp.body_rates == (None, None, None)
    sp = parse_attitude_target(_att(type_mask=3, body_yaw_rate=0.3))
    assert sp.body_rates[2] == 0.3


def test_offboard_needs_one_fresh_setpoint_then_failsafe_after_loss():
    """PX4's offboardCheck.cpp: one setpoint younger than COM_OF_LOSS_T is enough."""
    p = AutopilotParams()
    c = Commander(p)
    assert c.request_mode(0.0, OFFBOARD)[0] == Result.TEMPORARILY_REJECTED  # none yet
    c.on_setpoint(0.0)
    assert c.request_mode(0.0, OFFBOARD)[0] == Result.ACCEPTED  # one is enough, at once
    c2 = Commander(p)
    c2.on_setpoint(1.1)
    assert c2.request_mode(1.15, OFFBOARD)[0] == Result.ACCEPTED
    assert c2.mode.custom_mode == 0x00060000
    assert c2.request_arm(1.15, True)[0] == Result.ACCEPTED
    assert c2.update(1.1 + 0.99) == [] and c2.mode == OFFBOARD
    assert c2.update(1.1 + 1.01) and c2.mode == LAND and c2.failsafe
    assert LAND.custom_mode == (4 << 16) | (6 << 24)
    assert LOITER.custom_mode == (4 << 16) | (3 << 24)
    assert c2.request_mode(3.0, Mode(1))[0] == Result.UNSUPPORTED


def test_a_stale_setpoint_or_an_invalid_estimate_refuses_offboard():
    c = Commander(AutopilotParams())
    c.on_setpoint(0.0)
    assert c.request_mode(1.0, OFFBOARD)[0] == Result.ACCEPTED  # exactly COM_OF_LOSS_T old
    c.mode = LOITER
    result, text = c.request_mode(1.01, OFFBOARD)
    assert result == Result.TEMPORARILY_REJECTED and "no offboard setpoint" in text
    # the estimate a position setpoint needs is invalid: refused, with the estimator's reason
    c.estimate_ok = lambda flags: (not flags & OffboardFlags.POSITION, "no local position")
    c.on_setpoint(2.0, OffboardFlags.POSITION)
    result, text = c.request_mode(2.0, OFFBOARD)
    assert result == Result.TEMPORARILY_REJECTED and text.endswith("no local position")
    c.on_setpoint(2.1, OffboardFlags.VELOCITY)  # positive control: velocity needs no position
    assert c.request_mode(2.1, OFFBOARD)[0] == Result.ACCEPTED


def test_the_commander_boots_in_hold_as_px4():
    assert Commander(AutopilotParams()).mode == LOITER  # UserModeIntention: AUTO_LOITER


def test_rover_drive_follows_the_reference_velocity():
    fwd, rate = unicycle_command(np.array([0.0, 1.0]), 0.0, 2.0)  # goal to the left: turn CCW
    assert fwd == pytest.approx(0.0, abs=1e-12) and rate > 0
    left, right = wheel_speeds(0.5, 1.0, 0.033, 0.16, 6.0)
    assert right > left and max(abs(left), abs(right)) <= 6.0 + 1e-12


def test_a_requested_mode_is_the_module_constant_itself():
    # a mode decoded from MAVLink is an equal copy; the commander keeps the constant, so the
    # per-physics-step mode checks decide by identity
    c = Commander(AutopilotParams())
    c.on_setpoint(1.0, OffboardFlags.ATTITUDE)
    copy = Mode.from_custom_mode(OFFBOARD.custom_mode)
    assert copy == OFFBOARD and copy is not OFFBOARD
    assert c.request_mode(1.0, copy)[0] == Result.ACCEPTED
    assert c.mode is OFFBOARD
    assert c.request_mode(1.1, Mode.from_custom_mode(LAND.custom_mode))[0] == Result.ACCEPTED
    assert c.mode is LAND


def _drone_state(quat_xyzw, omega=(0.0, 0.0, 0.0)) -> WorldState:
    z3 = np.zeros(3)
    return WorldState(
        t=0.0, rover_pos=z3, rover_quat=np.array([0.0, 0.0, 0.0, 1.0]), rover_vel=z3,
        rover_omega=z3, drone_pos=np.array([0.0, 0.0, 5.0]), drone_quat=np.asarray(quat_xyzw),
        drone_vel=z3, drone_omega=np.asarray(omega, float), rotor_speeds=np.zeros(4),
        tension_rover=z3, tension_drone=z3, tether_points=np.zeros((2, 3)),
        tether_segment_tension=np.zeros(1), wind_force=z3, loadcell=None,
        drone_contact_ground=False,
    )  # fmt: skip


def _attitude_setpoint(q_wxyz, yaw_rate=None, time_boot_ms=20):
    mask = 1 | 2 | (4 if yaw_rate is None else 0)
    msg = mavlink2.MAVLink_set_attitude_target_message(
        time_boot_ms, 1, 1, mask, list(q_wxyz), 0.0, 0.0, yaw_rate or 0.0, 0.4
    )
    return parse_attitude_target(msg)


def test_offboard_attitude_target_follows_the_tilt_limit_and_each_new_setpoint():
    drone = DroneControl(DronePhysics(1.0, 2.2e-4, 300.0), AutopilotParams())
    drone.observe(_drone_state([0.0, 0.0, 0.0, 1.0], omega=(0.0, 0.0, 0.3)))
    drone.commander.armed, drone.commander.mode = True, OFFBOARD
    # paper pitch 0.5 rad about Y: within the default tilt limit (0.6 rad)
    drone.setpoint = _attitude_setpoint(frames.attitude_target_quaternion(0.0, 0.5, 0.2))
    drone.control(1 / 240)
    assert math.isclose(drone.target.theta, 0.5, abs_tol=1e-12)
    assert math.isclose(drone.target.psi, 0.2, abs_tol=1e-12)
    assert drone.rate_flu == (0.0, 0.0, 0.3)  # the D term's body rate (FLU r = 0.3)
    drone.params = drone.params.model_copy(update={"max_tilt": 0.3})  # MPC_TILTMAX_AIR changed
    drone.control(1 / 240)
    assert drone.target.theta == 0.3
    q = frames.attitude_target_quaternion(0.1, -0.2, 0.0)
    drone.setpoint = _attitude_setpoint(q, yaw_rate=-0.5, time_boot_ms=40)
    psi0 = drone.eta[2]
    for _ in range(3):
        drone.control(1 / 240)
    assert math.isclose(drone.target.phi, 0.1, abs_tol=1e-12)
    assert math.isclose(drone.target.theta, -0.2, abs_tol=1e-12)
    # yaw-rate mode: psi^d integrates psi_dot^d = -r_frd = 0.5 rad/s from the yaw held
    assert math.isclose(drone.target.psi, psi0 + 3 * 0.5 / 240, abs_tol=1e-12)
    assert drone.target.psi_rate == 0.5
    # thrust 0.4 of max_thrust = 4 k_f w_max^2, omega^h = sqrt(F / 4 k_f) (Eq. 8)
    assert drone.collective == pytest.approx(0.4 * 4 * 2.2e-4 * 300.0**2)
