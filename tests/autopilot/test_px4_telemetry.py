"""Geodetic telemetry and health as PX4 sends them and MAVSDK reads them (issue 11, items 4, 6).

Over real UDP against the real Simulator: GLOBAL_POSITION_INT is the truth position through PX4's
projection about ``[world] origin`` (within 1 cm), GPS_RAW_INT / HOME_POSITION / ALTITUDE /
VFR_HUD carry PX4 SITL's values, home moves to where the vehicle arms (PX4's Commander::arm) and
is answered to REQUEST_MESSAGE; MAVSDK 4.1's health_all_ok() turns True on an airborne sim and
False, with the right flag, without a GPS fix or before the vehicle has a state.
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from tests.helpers.probe import Probe
from tests.helpers.wait import wait_until
from tetherkite.autopilot.drone import DroneControl, DronePhysics
from tetherkite.autopilot.mavlink_drone import DroneMavlink
from tetherkite.autopilot.params import AutopilotParams
from tetherkite.common.geodesy import PX4_SITL_HOME, GeodeticOrigin
from tetherkite.sim.state import WorldState

pytestmark = pytest.mark.timeout(120)
SYDNEY = GeodeticOrigin(-33.8568, 151.2153, 12.0)  # far from PX4's default, other hemispheres


def _sim(sim_rig, origin=None):
    """The simulator with probes on its four ports, the drone airborne, stepped by hand."""
    from tetherkite.sim.params import WorldParams

    return sim_rig.with_probes(
        WorldParams(seed=3),
        AutopilotParams(start_airborne=True),
        record_truth=False,
        origin=origin,
    )


def _step_recording(sim, probes, seconds: float):
    """Step physics for ``seconds``; the truth of each step by time_boot_ms, and everything the
    probes received meanwhile."""
    truth, got = {}, [[] for _ in probes]
    for _ in range(int(round(seconds * 240))):
        sim.physics_step()
        s = sim.state
        truth[int(round(s.t * 1000))] = (s.drone_pos, s.drone_vel, s.rover_pos)
        for i, p in enumerate(probes):
            got[i] += p.recv(0.0)
    for i, p in enumerate(probes):
        got[i] += p.recv(0.1)
    return truth, got


def _of(msgs, kind):
    return [m for m in msgs if m.get_type() == kind]


@pytest.mark.parametrize("origin", [None, SYDNEY], ids=["px4-sitl-home", "sydney"])
def test_global_position_int_is_the_truth_through_px4s_projection(sim_rig, origin):
    """Every GLOBAL_POSITION_INT of both vehicles, projected back about the origin, is the true
    position of its physics step within 1 cm (lat/lon are 1e-7 deg: 1.1 cm of latitude),
    altitude and relative altitude in mm, velocity in cm/s. (Far from the origin the scalar
    projection is checked against the array one in test_geodesy.py.)"""
    o = origin or GeodeticOrigin()
    sim, probes = _sim(sim_rig, origin)
    assert (sim.origin.lat, sim.origin.lon, sim.origin.alt) == (o.lat, o.lon, o.alt)
    truth, got = _step_recording(sim, probes, 1.5)
    home_d = float(sim.drone.home_ned[2])
    drone_msgs = _of(got[0], "GLOBAL_POSITION_INT")
    assert len(drone_msgs) >= 70  # 50 Hz on the offboard (onboard-mode) link
    for m in drone_msgs:
        pos, vel, _ = truth[m.time_boot_ms]
        n, e, d = o.to_local(m.lat / 1e7, m.lon / 1e7, m.alt / 1000.0)
        err = np.array([float(n), float(e), float(d)]) - np.array([pos[1], pos[0], -pos[2]])
        assert np.all(np.abs(err) < 0.01), (m.time_boot_ms, err)
        assert abs(m.relative_alt / 1000.0 - (home_d + pos[2])) <= 0.001
        cm_s = [vel[1] * 100, vel[0] * 100, -vel[2] * 100]
        assert np.allclose([m.vx, m.vy, m.vz], cm_s, atol=0.5)
    # the drone moved on its tether meanwhile: the messages are not one position repeated
    assert len({m.alt for m in drone_msgs}) > 10
    rover_msgs = _of(got[2], "GLOBAL_POSITION_INT")
    assert len(rover_msgs) >= 40
    for m in rover_msgs:
        rpos = truth[m.time_boot_ms][2]
        n, e, d = o.to_local(m.lat / 1e7, m.lon / 1e7, m.alt / 1000.0)
        assert math.hypot(float(n) - rpos[1], float(e) - rpos[0]) < 0.01


def test_gps_home_altitude_and_hud_carry_px4_sitls_values(sim_rig):
    sim, probes = _sim(sim_rig)
    _, got = _step_recording(sim, probes, 2.1)
    msgs = got[0]
    s = sim.state
    gps = _of(msgs, "GPS_RAW_INT")
    # PX4's sim GPS samples at 8 Hz and the onboard link streams every sample
    assert 15 <= len(gps) <= 18
    g = gps[-1]
    assert (g.fix_type, g.satellites_visible, g.eph, g.epv) == (3, 10, 70, 110)
    assert (g.h_acc, g.v_acc, g.vel_acc) == (900, 1780, 400)
    home = _of(msgs, "HOME_POSITION")[-1]
    h = sim.drone.home_ned
    lat, lon, alt = GeodeticOrigin().to_global(*h)
    assert (home.latitude, home.longitude) == (round(float(lat) * 1e7), round(float(lon) * 1e7))
    assert home.altitude == round(float(alt) * 1000)
    assert np.allclose([home.x, home.y, home.z], h, atol=1e-6)
    assert all(math.isnan(q) for q in home.q)  # no attitude captured: it never armed on ground
    a = _of(msgs, "ALTITUDE")[-1]
    assert a.altitude_amsl == pytest.approx(PX4_SITL_HOME[2] + s.drone_pos[2], abs=0.05)
    assert a.altitude_relative == pytest.approx(s.drone_pos[2] + h[2], abs=0.05)
    assert math.isnan(a.altitude_terrain)
    hud = _of(msgs, "VFR_HUD")[-1]
    assert hud.alt == pytest.approx(a.altitude_amsl, abs=0.05) and math.isnan(hud.airspeed)
    thrust = sim.drone.collective / sim.drone.physics.max_thrust
    assert abs(hud.throttle - 100 * thrust) <= 5
    yaw_deg = math.degrees(_of(msgs, "ATTITUDE")[-1].yaw) % 360
    assert min(abs(hud.heading - yaw_deg), 360 - abs(hud.heading - yaw_deg)) <= 1.5


def _state(pos, t=0.0) -> WorldState:
    z3 = np.zeros(3)
    yaw30 = np.array([0.0, 0.0, math.sin(math.radians(15)), math.cos(math.radians(15))])
    return WorldState(
        t=t, rover_pos=z3, rover_quat=np.array([0.0, 0.0, 0.0, 1.0]), rover_vel=z3,
        rover_omega=z3, drone_pos=np.array(pos, float), drone_quat=yaw30, drone_vel=z3,
        drone_omega=z3, rotor_speeds=np.zeros(4), tension_rover=z3, tension_drone=z3,
        tether_points=np.zeros((2, 3)), tether_segment_tension=np.zeros(1), wind_force=z3,
        loadcell=None, drone_contact_ground=True,
    )  # fmt: skip


def _pump(edge, probe, kind, t, timeout=2.0, cond=None):
    """Let the edge read and publish until ``probe`` has a ``kind`` message (or None)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        edge.poll(t)
        edge.publish_due(t)
        m = probe.wait(kind, 0.01, cond=cond)
        if m is not None:
            return m
    return None


def test_home_is_where_the_vehicle_arms_and_request_message_answers_on_its_link():
    """PX4's Commander::arm sets home (position and heading) on arming; MAVSDK asks for
    HOME_POSITION with MAV_CMD_REQUEST_MESSAGE, answered on the link the request came on."""
    offb, gcs = Probe(), Probe()
    drone = DroneControl(DronePhysics(1.0, 2.2e-4, 300.0), AutopilotParams())
    edge = DroneMavlink(drone, ports=(offb.port, gcs.port), unix_time_base=0.0)
    try:
        drone.observe(_state((0.0, 0.0, 0.05)))
        assert _pump(edge, offb, "HEARTBEAT", 0.0) and _pump(edge, gcs, "HEARTBEAT", 0.0)
        drone.observe(_state((2.0, 1.0, 0.05), t=1.0))  # moved (carried) before arming
        req = (mavlink2.MAV_CMD_REQUEST_MESSAGE, mavlink2.MAVLINK_MSG_ID_HOME_POSITION)
        gcs.command(1, *req, timeout=0.0)
        before = _pump(edge, gcs, "HOME_POSITION", 1.0)
        assert before is not None and (before.x, before.y) == (0.0, 0.0)
        offb.recv(0.05)
        arm = gcs.command(1, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196, timeout=0.0)
        ack = _pump(edge, gcs, "COMMAND_ACK", 1.0, cond=lambda m: m.command == 400)
        assert arm is None and ack.result == 0 and drone.commander.armed
        gcs.command(1, *req, timeout=0.0)
        home = _pump(edge, gcs, "HOME_POSITION", 1.0)
        assert (home.x, home.y) == pytest.approx((1.0, 2.0))  # NED of ENU (2, 1)
        lat, lon, _ = GeodeticOrigin().to_global(1.0, 2.0, -0.05)
        assert home.latitude == round(float(lat) * 1e7) and home.longitude == round(
            float(lon) * 1e7
        )
        # heading 30 deg left of east in ENU = 60 deg from north in NED: q = (cos 30, 0, 0, sin 30)
        assert home.q == pytest.approx(
            [math.cos(math.radians(30)), 0, 0, math.sin(math.radians(30))]
        )
        # the answer went back on the GCS link only: the offboard link saw no extra HOME_POSITION
        assert not _of(offb.recv(0.05), "HOME_POSITION")
    finally:
        edge.close()
        offb.close()
        gcs.close()


# ------------------------------------------------------------------------------- MAVSDK health


def _mavsdk(port: int):
    from mavsdk import ComponentType, Configuration, ConnectionResult, Mavsdk

    m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    assert m.add_any_connection(f"udpin://0.0.0.0:{port}") == ConnectionResult.SUCCESS
    return m


def test_mavsdk_health_all_ok_on_an_airborne_sim_and_the_gps_flag_without_a_fix(sim_rig, udp_ports):
    """MAVSDK's health_all_ok() within 20 s of connecting to the offboard port of a real-time
    sim with the drone airborne; SIM_GPS_USED 2 (no fix, PX4 SITL's parameter) makes exactly
    the global (and with it the local) position flag false, 10 again makes it all OK."""
    from mavsdk.plugins.param import Param
    from mavsdk.plugins.telemetry import Telemetry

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
    m = _mavsdk(port)
    try:
        system = m.first_autopilot(10.0)
        assert system is not None
        tel, param = Telemetry(system), Param(system)
        t0 = time.monotonic()
        wait_until(tel.health_all_ok, 20.0, "health_all_ok()")
        print(f"\nhealth_all_ok after {time.monotonic() - t0:.2f} s: {tel.health()}")
        h = tel.health()
        assert h.is_armable  # PREARM_CHECK: the airborne drone can (re-)arm
        pos = tel.position()
        assert pos.latitude_deg == pytest.approx(PX4_SITL_HOME[0], abs=1e-3)
        assert pos.absolute_altitude_m == pytest.approx(
            PX4_SITL_HOME[2] + sim.state.drone_pos[2], abs=0.5
        )
        assert tel.home().latitude_deg == pytest.approx(PX4_SITL_HOME[0], abs=1e-3)
        param.set_param_int("SIM_GPS_USED", 2)
        wait_until(lambda: not tel.health().is_global_position_ok, 5.0, "GPS flag false")
        h = tel.health()
        assert not tel.health_all_ok() and not h.is_local_position_ok
        assert h.is_gyrometer_calibration_ok and h.is_accelerometer_calibration_ok
        assert h.is_magnetometer_calibration_ok and h.is_home_position_ok
        param.set_param_int("SIM_GPS_USED", 10)
        wait_until(tel.health_all_ok, 5.0, "health_all_ok() again with a fix")
    finally:
        m.destroy()


def test_mavsdk_health_is_not_ok_before_the_vehicle_has_a_state(udp_ports):
    """An edge whose control side has seen no state yet: MAVSDK sees the autopilot and SYS_STATUS
    but no sensor, no position and nothing armable; after the first state it is all OK."""
    from mavsdk.plugins.telemetry import Telemetry

    (port,), gcs = udp_ports(1), Probe()
    drone = DroneControl(DronePhysics(1.0, 2.2e-4, 300.0), AutopilotParams())
    edge = DroneMavlink(drone, ports=(port, gcs.port), unix_time_base=0.0)
    m = _mavsdk(port)
    t0 = time.monotonic()
    stop = threading.Event()

    def firmware():
        while not stop.is_set():
            now = time.monotonic() - t0
            edge.poll(now)
            edge.publish_due(now)
            time.sleep(0.004)

    th = threading.Thread(target=firmware, daemon=True)
    th.start()
    try:
        system = m.first_autopilot(10.0)
        assert system is not None
        tel = Telemetry(system)
        # SYS_STATUS leaves on both links at the same steps (5 Hz offboard, 1 Hz here): three
        # on the ground-station link mean MAVSDK has had about ten, after it saw the autopilot
        seen = []
        wait_until(lambda: seen.extend(_of(gcs.recv(0.05), "SYS_STATUS")) or len(seen) >= 3, 6.0,
              "SYS_STATUS on both links")  # fmt: skip
        assert all(s.onboard_control_sensors_health & 1 == 0 for s in seen)  # no gyro yet
        h = tel.health()
        assert not tel.health_all_ok()
        assert not (h.is_gyrometer_calibration_ok or h.is_global_position_ok or h.is_armable)
        drone.observe(_state((0.0, 0.0, 0.05)))  # positive control: the same edge, a state
        wait_until(tel.health_all_ok, 10.0, "health_all_ok() after the first state")
    finally:
        m.destroy()
        stop.set()
        th.join(2)
        edge.close()
        gcs.close()
