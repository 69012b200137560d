"""Offboard loss over real UDP, real time: the failsafe engages within COM_OF_LOSS_T + 0.2 s,
HEARTBEAT shows AUTO.LAND, and the drone meets the ground, if at all, slower than 1 m/s."""

import math
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from tests.autopilot.test_offboard import q_from_zyx, running_sim, stream  # noqa: F401
from tetherkite.common.px4_modes import LAND

pytestmark = [pytest.mark.slow, pytest.mark.timeout(120)]


def test_setpoint_loss_levels_and_descends_gently(running_sim):  # noqa: F811
    sim, (drone, _, _, _) = running_sim
    assert drone.wait("HEARTBEAT", 3.0) is not None
    ack = drone.command(
        1, mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink2.MAVLINK_MSG_ID_HEARTBEAT, 20000
    )
    assert ack.result == mavlink2.MAV_RESULT_ACCEPTED
    assert drone.command(1, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    phys = sim.drone.physics
    thrust = math.hypot(4 * math.cos(1.22), 4 * math.sin(1.22) + phys.mass * 9.81) / phys.max_thrust
    q_eq = q_from_zyx(0.0, -0.1005, math.pi / 2)
    stream(drone, q_eq, thrust, 1.3)
    assert drone.command(1, mavlink2.MAV_CMD_DO_SET_MODE, 1, 6, 0).result == 0
    seen: list = []
    stream(drone, q_eq, thrust, 0.6, keep=seen)
    t_stop = max(m.time_boot_ms for m in seen if m.get_type() == "ATTITUDE") * 1e-3
    # the client falls silent
    t_engaged = None
    t_last = t_stop
    while t_engaged is None:
        m = drone.wait("HEARTBEAT", 3.0, keep=seen)
        assert m is not None
        t_last = max(x.time_boot_ms for x in seen if x.get_type() == "ATTITUDE") * 1e-3
        if m.custom_mode == LAND.custom_mode:
            t_engaged = t_last
        assert t_last - t_stop < 3.0, "no failsafe"
    delay = t_engaged - t_stop
    assert sim.params.COM_OF_LOSS_T - 0.05 <= delay <= sim.params.COM_OF_LOSS_T + 0.2, delay
    texts = [x.text for x in seen if x.get_type() == "STATUSTEXT"]
    assert any("Failsafe" in t for t in texts), texts

    # wait for touchdown (or 25 s), watching the truth the sim records at each control tick
    att = drone.wait("ATTITUDE", 1.0)
    tilt = []
    deadline = time.monotonic() + 25.0
    while time.monotonic() < deadline:
        if bool(sim.state.drone_contact_ground) or not sim.drone.commander.armed:
            break
        att = drone.wait("ATTITUDE", 0.1) or att
        tilt.append((att.time_boot_ms * 1e-3, max(abs(att.roll), abs(att.pitch))))
    settled = [a for t, a in tilt if t > t_engaged + 1.0]
    assert settled and max(settled) < 0.05, max(settled)  # levelled within 1 s
    drone.recv(0.5)
    rows = sim.truth.rows
    contact = np.asarray(rows["drone_contact_ground"])
    vz = np.asarray(rows["drone_vel"])[:, 2]
    z = np.asarray(rows["drone_pos"])[:, 2]
    assert contact.any(), f"no touchdown; lowest z {z.min():.2f} m"
    first = int(np.argmax(contact))
    impact = np.abs(vz[max(0, first - 3) : first + 1]).max()
    print(f"failsafe delay {delay:.3f} s, touchdown speed {impact:.3f} m/s")
    assert impact < 1.0, impact
