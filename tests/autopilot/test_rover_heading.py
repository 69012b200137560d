"""The rover's heading: GLOBAL_POSITION_INT's hdg and ATTITUDE's yaw are its NED heading."""

from __future__ import annotations

import math

import numpy as np

from tetherkite.autopilot.mavlink_rover import RoverMavlink
from tetherkite.autopilot.params import AutopilotParams
from tetherkite.autopilot.rover import RoverControl, RoverPhysics
from tetherkite.autopilot.vehicle import centidegrees
from tetherkite.common.transport import MemoryNetwork
from tetherkite.sim.state import WorldState


def _state(yaw_enu: float) -> WorldState:
    z3 = np.zeros(3)
    q = np.array([0.0, 0.0, math.sin(yaw_enu / 2), math.cos(yaw_enu / 2)])
    return WorldState(
        t=0.0, rover_pos=np.array([1.0, 2.0, 0.1]), rover_quat=q, rover_vel=z3,
        rover_omega=z3, drone_pos=z3, drone_quat=np.array([0.0, 0.0, 0.0, 1.0]), drone_vel=z3,
        drone_omega=z3, rotor_speeds=np.zeros(4), tension_rover=z3, tension_drone=z3,
        tether_points=np.zeros((2, 3)), tether_segment_tension=np.zeros(1), wind_force=z3,
        loadcell=None, drone_contact_ground=False,
    )  # fmt: skip


def test_heading_is_the_ned_yaw_of_the_rovers_enu_yaw():
    rover = RoverControl(RoverPhysics(0.1, 0.4, 20.0), AutopilotParams())
    edge = RoverMavlink(rover, ports=(14999,), unix_time_base=0.0, network=MemoryNetwork())
    try:
        # ENU yaw a (from east, counter-clockwise) is the NED heading pi/2 - a (from north, cw)
        for yaw_enu in np.linspace(-math.pi, math.pi, 37):
            rover.observe(_state(float(yaw_enu)))
            heading = math.pi / 2 - yaw_enu
            hdg = edge.build("GLOBAL_POSITION_INT").hdg
            assert abs((hdg - centidegrees(heading) + 18000) % 36000 - 18000) <= 1
            yaw = edge.build("ATTITUDE").yaw
            assert math.isclose(math.remainder(yaw - heading, 2 * math.pi), 0.0, abs_tol=1e-9)
    finally:
        edge.close()
