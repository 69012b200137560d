"""Parameters with PX4's types and integer encoding (issue 11, item 6; docs/px4-parity-notes.md §7).

PX4 (mavlink_parameters.cpp) sends an int32 parameter's four bytes in PARAM_VALUE's float field
with MAV_PARAM_TYPE_INT32, a float as REAL32, applies a PARAM_SET only if its type matches and
answers it with PARAM_VALUE; AUTOPILOT_VERSION says so (PARAM_ENCODE_BYTEWISE). Shown on the wire
with a pymavlink probe, and with MAVSDK 4.1's Param plugin, both against the real Simulator.
"""

from __future__ import annotations

import math
import struct
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from tetherkite.autopilot.param_encoding import INT32, REAL32, from_wire, to_wire
from tetherkite.autopilot.params import AutopilotParams

pytestmark = pytest.mark.timeout(120)


def test_int32_travels_bytewise_and_floats_as_themselves():
    for v in (0, 1, 4, 7, 10, -1, 2**31 - 1, -(2**31), 123456):
        wire = to_wire(v, INT32)
        assert struct.pack("<f", wire) == struct.pack("<i", v)  # the int's bytes, unchanged
        assert from_wire(wire, INT32) == v
    assert to_wire(0.95, REAL32) == 0.95 and from_wire(0.95, REAL32) == 0.95
    assert to_wire(4, INT32) != 4.0  # not a C cast: 4 is 5.6e-45 on the wire


@pytest.fixture
def stepped_sim(sim_rig):
    """The Simulator with probes on the drone's and rover's offboard ports, stepped by hand."""
    from tetherkite.sim.params import WorldParams

    drone, rover = sim_rig.probe(), sim_rig.probe()
    sim = sim_rig.simulator(
        WorldParams(),
        AutopilotParams(start_airborne=True),
        drone_ports=(drone.port, 0),
        rover_ports=(rover.port, 0),
        record_truth=False,
    )
    sim.physics_step()
    for p in (drone, rover):
        assert p.wait("HEARTBEAT", 2.0) is not None  # the vehicle spoke first: answer it
    return sim, drone, rover


def _exchange(sim, probe, msg, kind, cond=None, timeout=1.0):
    """Send ``msg``, step until ``kind`` (matching ``cond``) comes back or ``timeout`` passes."""
    probe.send(msg)
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        sim.poll()
        sim.physics_step()
        m = probe.wait(kind, 0.005, cond=cond)
        if m is not None:
            return m
    return None


def _read(sim, probe, name: str, sysid: int = 1):
    req = mavlink2.MAVLink_param_request_read_message(sysid, 1, name.encode(), -1)
    return _exchange(sim, probe, req, "PARAM_VALUE", cond=lambda m: m.param_id == name)


def _set(sim, probe, name, wire_value, param_type, sysid=1, timeout=1.0):
    msg = mavlink2.MAVLink_param_set_message(sysid, 1, name.encode(), wire_value, param_type)
    return _exchange(
        sim, probe, msg, "PARAM_VALUE", cond=lambda m: m.param_id == name, timeout=timeout
    )


def test_param_value_carries_px4s_type_and_bytes(stepped_sim):
    sim, drone, rover = stepped_sim
    act = _read(sim, drone, "COM_OBL_RC_ACT")  # PX4: int32, 4 = Land ("descend")
    assert act.param_type == mavlink2.MAV_PARAM_TYPE_INT32
    assert from_wire(act.param_value, INT32) == 4
    sats = _read(sim, drone, "SIM_GPS_USED")
    assert (sats.param_type, from_wire(sats.param_value, INT32)) == (INT32, 10)
    xy_p = _read(sim, drone, "MPC_XY_P")  # PX4: float
    assert xy_p.param_type == mavlink2.MAV_PARAM_TYPE_REAL32
    assert xy_p.param_value == pytest.approx(0.95)
    law = _read(sim, rover, "GND_LAW", sysid=2)
    assert (law.param_type, from_wire(law.param_value, INT32)) == (INT32, 0)
    loss = _read(sim, rover, "COM_OF_LOSS_T", sysid=2)
    assert (loss.param_type, loss.param_value) == (REAL32, 1.0)


def test_tilt_limit_travels_in_px4s_degrees(stepped_sim):
    """MPC_TILTMAX_AIR is degrees in PX4 (default 45); the firmware keeps radians inside."""
    sim, drone, _ = stepped_sim
    tilt = _read(sim, drone, "MPC_TILTMAX_AIR")
    assert tilt.param_value == pytest.approx(math.degrees(AutopilotParams().max_tilt), rel=1e-6)
    back = _set(sim, drone, "MPC_TILTMAX_AIR", 30.0, REAL32)
    assert back.param_value == pytest.approx(30.0, rel=1e-6)
    assert sim.drone.params.max_tilt == pytest.approx(math.radians(30.0), rel=1e-6)


def test_a_param_set_of_the_wrong_type_is_refused_as_px4_does(stepped_sim):
    """PARAM_SET COM_OBL_RC_ACT = 5 as REAL32 (a C-cast client): PX4 says "param types
    mismatch", sets nothing, answers no PARAM_VALUE. The same value as INT32 bytes is applied
    and answered; a float parameter sent as INT32 is refused likewise."""
    sim, drone, _ = stepped_sim
    assert _set(sim, drone, "COM_OBL_RC_ACT", 5.0, REAL32, timeout=0.5) is None
    assert sim.drone.params.failsafe == "descend"
    ok = _set(sim, drone, "COM_OBL_RC_ACT", to_wire(5, INT32), INT32)  # positive control
    assert ok.param_type == INT32 and from_wire(ok.param_value, INT32) == 5
    assert sim.drone.params.failsafe == "hold"
    assert _set(sim, drone, "MPC_XY_P", to_wire(1, INT32), INT32, timeout=0.5) is None
    assert sim.drone.params.MPC_XY_P == 0.95
    ok = _set(sim, drone, "MPC_XY_P", 1.25, REAL32)
    assert (ok.param_type, ok.param_value) == (REAL32, 1.25) and sim.drone.params.MPC_XY_P == 1.25
    # an INT32 value its enum does not know leaves the value in force, which the answer carries
    bad = _set(sim, drone, "COM_OBL_RC_ACT", to_wire(3, INT32), INT32)
    assert from_wire(bad.param_value, INT32) == 5


def test_autopilot_version_advertises_bytewise_parameters(stepped_sim):
    sim, drone, _ = stepped_sim
    req = mavlink2.MAVLink_command_long_message(
        1, 1, mavlink2.MAV_CMD_REQUEST_MESSAGE, 0, mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
        0, 0, 0, 0, 0, 0,
    )  # fmt: skip
    v = _exchange(sim, drone, req, "AUTOPILOT_VERSION")
    caps = v.capabilities
    for bit in (
        mavlink2.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE,
        mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_INT,
        mavlink2.MAV_PROTOCOL_CAPABILITY_COMMAND_INT,
        mavlink2.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET,
        mavlink2.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED,
        mavlink2.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT,
        mavlink2.MAV_PROTOCOL_CAPABILITY_MAVLINK2,
    ):
        assert caps & bit, bit
    # not the C-cast encodings, which would contradict byte-wise integers
    assert not caps & mavlink2.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
    assert not caps & mavlink2.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    # MISSION_INT is honest: the (empty) mission is answered
    lst = mavlink2.MAVLink_mission_request_list_message(1, 1, 0)
    assert _exchange(sim, drone, lst, "MISSION_COUNT").count == 0


def test_mavsdk_param_round_trips_on_px4_names(sim_rig, udp_ports):
    """MAVSDK 4.1 (as its examples connect) reads and writes floats and ints by PX4's names,
    and refuses the wrong getter with WrongType, as it does on PX4 SITL."""
    from mavsdk import ComponentType, Configuration, ConnectionResult, Mavsdk
    from mavsdk.plugins.param import Param, ParamError, ParamResult

    from tetherkite.sim.params import WorldParams

    (port,) = udp_ports(1)
    sim = sim_rig.simulator(
        WorldParams(),
        AutopilotParams(start_airborne=True),
        drone_ports=(port, 0),
        rover_ports=(sim_rig.probe().port, 0),
        record_truth=False,
    )
    sim_rig.start(sim)
    m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        assert m.add_any_connection(f"udpin://0.0.0.0:{port}") == ConnectionResult.SUCCESS
        system = m.first_autopilot(10.0)
        assert system is not None
        param = Param(system)
        assert param.get_param_float("MPC_XY_VEL_MAX") == pytest.approx(12.0)
        param.set_param_float("MPC_XY_VEL_MAX", 4.5)
        assert param.get_param_float("MPC_XY_VEL_MAX") == pytest.approx(4.5)
        assert sim.drone.params.MPC_XY_VEL_MAX == pytest.approx(4.5)
        assert param.get_param_int("COM_OBL_RC_ACT") == 4
        param.set_param_int("COM_OBL_RC_ACT", 5)
        assert param.get_param_int("COM_OBL_RC_ACT") == 5 and sim.drone.params.failsafe == "hold"
        param.set_param_int("SIM_GPS_USED", 7)
        assert param.get_param_int("SIM_GPS_USED") == 7 and sim.drone.params.SIM_GPS_USED == 7
        with pytest.raises(ParamError) as err:
            param.get_param_int("MPC_XY_VEL_MAX")
        assert err.value.result == ParamResult.WRONG_TYPE
        with pytest.raises(ParamError) as err:
            param.get_param_float("COM_OBL_RC_ACT")
        assert err.value.result == ParamResult.WRONG_TYPE
    finally:
        m.destroy()
