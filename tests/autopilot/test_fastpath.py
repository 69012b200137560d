"""The firmware's per-physics-step fast path computes what the plain numpy forms compute.

The 240 Hz path runs on plain floats (rotation rows, Eq. 30-32 PD, Eq. 10 mixer), caches what
depends only on the 50 Hz setpoint, and skips the stream table when nothing is due. Each of
those is checked here against the straightforward version it replaced; the rotation rows of
common/frames.py are checked against scipy in tests/test_frames.py.
"""

import math

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from tests.helpers.sim import naive_due
from tetherkite.autopilot.attitude import AttitudeTarget, pd_axes
from tetherkite.autopilot.drone import DroneControl, DronePhysics
from tetherkite.autopilot.mixer import mix_rotors
from tetherkite.autopilot.params import AutopilotParams
from tetherkite.autopilot.setpoints import parse_attitude_target
from tetherkite.autopilot.streams import StreamScheduler
from tetherkite.common import frames
from tetherkite.common.px4_modes import OFFBOARD
from tetherkite.sim.state import WorldState

# Eq. 10's mixer as the matrix autopilot/mixer.py's docstring writes it: rotors 1..4 by the
# (roll, pitch, yaw) deviation
MIXER = np.array([[0.0, -1.0, 1.0], [1.0, 0.0, -1.0], [0.0, 1.0, 1.0], [-1.0, 0.0, -1.0]])


def test_float_pd_and_mixer_are_eq30_32_and_eq10():
    rng = np.random.default_rng(9)
    for _ in range(200):
        tgt = AttitudeTarget(*rng.normal(size=6))
        eta, rate = rng.normal(size=3), rng.normal(size=3)
        k_p, k_d = rng.uniform(1, 200, 3), rng.uniform(0, 40, 3)
        d = pd_axes(tgt, tuple(eta), tuple(rate), tuple(k_p), tuple(k_d))
        err = np.array([tgt.phi, tgt.theta, 0.0]) - np.array([eta[0], eta[1], 0.0])
        err[2] = frames.wrap_pi(tgt.psi - eta[2])
        err_rate = np.array([tgt.phi_rate, tgt.theta_rate, tgt.psi_rate]) - rate
        assert np.array_equal(np.array(d), k_p * err + k_d * err_rate)
        w_h, top = rng.uniform(0, 150), 150.0
        assert np.array_equal(
            np.array(mix_rotors(w_h, *d, top)), np.clip(w_h + MIXER @ np.array(d), 0.0, top)
        )


def test_stream_early_out_sends_the_same_messages_at_the_same_steps():
    hz = {"HEARTBEAT": 1.0, "ATTITUDE": 50.0, "ATTITUDE_TARGET": 10.0, "BATTERY_STATUS": 0.0}
    s = StreamScheduler(hz)
    ref_iv = {n: (1.0 / v if v > 0 else None) for n, v in hz.items()}
    ref_next = dict.fromkeys(hz, 0.0)
    changes = {
        300: ("ATTITUDE", -1),  # disabled
        500: ("BATTERY_STATUS", 250_000),  # enabled at 4 Hz
        700: ("ATTITUDE", 0),  # back to its default
        900: ("HEARTBEAT", 3_000),  # faster than the physics rate
    }
    sent = 0
    for step in range(1, 1400):
        now = step / 240.0
        if step in changes:
            name, us = changes[step]
            s.set_interval_us(name, us, now)
            if us == 0:
                ref_iv[name] = 1.0 / hz[name]
            else:
                ref_iv[name] = None if us < 0 else us * 1e-6
            ref_next[name] = now
        got = s.due(now)
        assert got == naive_due(ref_iv, ref_next, now), f"step {step}"
        sent += len(got)
    assert sent > 0


def _state(quat_xyzw, omega=(0.0, 0.0, 0.0)) -> WorldState:
    z3 = np.zeros(3)
    return WorldState(
        t=0.0, rover_pos=z3, rover_quat=np.array([0.0, 0.0, 0.0, 1.0]), rover_vel=z3,
        rover_omega=z3, drone_pos=np.array([0.0, 0.0, 5.0]), drone_quat=np.asarray(quat_xyzw),
        drone_vel=z3, drone_omega=np.asarray(omega, float), rotor_speeds=np.zeros(4),
        tension_rover=z3, tension_drone=z3, tether_points=np.zeros((2, 3)),
        tether_segment_tension=np.zeros(1), wind_force=z3, loadcell=None,
        drone_contact_ground=False,
    )  # fmt: skip


def _setpoint(q_wxyz, yaw_rate=None, time_boot_ms=20):
    mask = 1 | 2 | (4 if yaw_rate is None else 0)
    msg = mavlink2.MAVLink_set_attitude_target_message(
        time_boot_ms, 1, 1, mask, list(q_wxyz), 0.0, 0.0, yaw_rate or 0.0, 0.4
    )
    return parse_attitude_target(msg)


def test_cached_setpoint_target_follows_the_tilt_limit_and_each_new_setpoint():
    drone = DroneControl(DronePhysics(1.0, 2.2e-4, 300.0), AutopilotParams())
    drone.observe(_state([0.0, 0.0, 0.0, 1.0], omega=(0.0, 0.0, 0.3)))
    drone.commander.armed, drone.commander.mode = True, OFFBOARD
    # paper pitch 0.5 rad about Y: within the default tilt limit (0.6 rad)
    drone.setpoint = _setpoint(frames.attitude_target_quaternion(0.0, 0.5, 0.2))
    drone.control(1 / 240)
    assert math.isclose(drone.target.theta, 0.5, abs_tol=1e-12)
    assert math.isclose(drone.target.psi, 0.2, abs_tol=1e-12)
    # the body rate feeds the D term from the shared per-state attitude (FLU r = 0.3)
    assert drone.rate_flu == (0.0, 0.0, 0.3)
    drone.params = drone.params.model_copy(update={"max_tilt": 0.3})  # MPC_TILTMAX_AIR changed
    drone.control(1 / 240)
    assert drone.target.theta == 0.3
    q = frames.attitude_target_quaternion(0.1, -0.2, 0.0)
    drone.setpoint = _setpoint(q, yaw_rate=-0.5, time_boot_ms=40)
    psi0 = drone.eta[2]
    for _ in range(3):
        drone.control(1 / 240)
    assert math.isclose(drone.target.phi, 0.1, abs_tol=1e-12)
    assert math.isclose(drone.target.theta, -0.2, abs_tol=1e-12)
    # yaw-rate mode: psi^d integrates psi_dot^d = -r_frd = 0.5 rad/s from the yaw held
    assert math.isclose(drone.target.psi, psi0 + 3 * 0.5 / 240, abs_tol=1e-12)
    assert drone.target.psi_rate == 0.5
