"""A plain pymavlink client flies the drone over real UDP on loopback, real time (issue 3).

Arms, streams setpoints, gets OFFBOARD, commands 0.2 rad of FRD pitch and sees ATTITUDE follow
within 0.5 s with the right sign; OFFBOARD without a prior stream is refused.
"""

import math
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from tetherkite.autopilot.params import AutopilotParams

pytestmark = pytest.mark.timeout(120)


def q_from_zyx(roll, pitch, yaw):
    """MAVLink quaternion (w, x, y, z) of aerospace Euler angles, written out independently."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return [
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ]


@pytest.fixture
def running_sim(sim_rig):
    from tetherkite.sim.params import WorldParams

    sim, probes = sim_rig.with_probes(WorldParams(seed=3), AutopilotParams(), control_hz=50)
    return sim_rig.start(sim), probes


def stream(probe, q, thrust, seconds, rate=50.0, keep=None, **kw):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        probe.attitude_target(q, thrust, **kw)
        for m in probe.recv(1.0 / rate):
            if keep is not None:
                keep.append(m)


def test_offboard_pitch_step_is_followed_with_the_right_sign(running_sim):
    sim, (drone, gcs, _, _) = running_sim
    hb = drone.wait("HEARTBEAT", 3.0)
    assert hb is not None and hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
    assert hb.type == mavlink2.MAV_TYPE_QUADROTOR and hb.autopilot == mavlink2.MAV_AUTOPILOT_PX4
    # the ground-station port hears the same vehicle
    assert gcs.wait("HEARTBEAT", 3.0) is not None

    ack = drone.command(1, mavlink2.MAV_CMD_DO_SET_MODE, 1, 6, 0)
    assert ack is not None and ack.result in (
        mavlink2.MAV_RESULT_TEMPORARILY_REJECTED,
        mavlink2.MAV_RESULT_DENIED,
    )
    nan = float("nan")  # SDKs fill unused params with NaN
    ack = drone.command(1, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1, nan, nan, nan, nan, nan, nan)
    assert ack is not None and ack.result == mavlink2.MAV_RESULT_ACCEPTED

    hover = sim.drone.physics
    f_eq = math.hypot(4 * math.cos(1.22), 4 * math.sin(1.22) + hover.mass * hover.gravity)
    thrust = f_eq / hover.max_thrust
    q_eq = q_from_zyx(0.0, -0.1005, math.pi / 2)  # paper theta_eq, body x along X_W (east)
    stream(drone, q_eq, thrust, 1.3)
    ack = drone.command(1, mavlink2.MAV_CMD_DO_SET_MODE, 1, 6, 0)
    assert ack is not None and ack.result == mavlink2.MAV_RESULT_ACCEPTED
    hb = drone.wait("HEARTBEAT", 2.0, cond=lambda m: m.custom_mode == 0x00060000)
    assert hb is not None and hb.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
    stream(drone, q_eq, thrust, 0.5)

    seen: list = []
    stream(drone, q_eq, thrust, 0.05, keep=seen)
    t0 = max(m.time_boot_ms for m in seen if m.get_type() == "ATTITUDE")
    q_cmd = q_from_zyx(0.0, 0.2, math.pi / 2)
    after: list = []
    stream(drone, q_cmd, thrust, 0.8, keep=after)
    att = [((m.time_boot_ms - t0) * 1e-3, m.pitch) for m in after if m.get_type() == "ATTITUDE"]
    assert len(att) > 20
    late = [p for t, p in att if 0.45 <= t <= 0.55]
    assert late, att
    # followed: within 20 % of the 0.3 rad step (from -0.1 to +0.2) at 0.5 s, nose up (FRD +)
    assert all(abs(p - 0.2) < 0.06 for p in late), late
    early = [p for t, p in att if 0.05 <= t <= 0.2]
    assert all(p > -0.1005 for p in early), early  # moving the right way from the start
    assert sim.drone_mavlink.invalid_setpoints == 0
