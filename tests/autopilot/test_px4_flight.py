"""The drone from the ground, as a PX4 user flies it: plain pymavlink over real UDP on loopback
against the real Simulator in real time (docs/px4-parity-notes.md §1-5).

A world built here with the drone resting on its skids 1.5 m beside the rover on a slack tether
and the firmware booted as PX4 boots (disarmed, landed, AUTO.LOITER). The flight: arm; NAV_TAKEOFF
with NaN params (MIS_TAKEOFF_ALT, 2.5 m) to AUTO.TAKEOFF, then AUTO.LOITER by itself; one
SET_POSITION_TARGET_LOCAL_NED and OFFBOARD at once (PX4's rule: no stream needed); a point 1.5 m
away reached within 0.3 m; a velocity setpoint of 0.5 m/s for 2 s moves 0.5..1.5 m; AUTO.RTL
back over home and down; landed (EXTENDED_SYS_STATE ON_GROUND) and disarmed by itself after
COM_DISARM_LAND. A second test lands from a hold with NAV_LAND and checks a global-frame
setpoint and body-rate setpoints.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from tests.helpers.probe import Probe
from tetherkite.autopilot.params import AutopilotParams
from tetherkite.common.geodesy import GeodeticOrigin
from tetherkite.common.px4_modes import LAND, LOITER, OFFBOARD, AutoSubMode, MainMode, Mode

pytestmark = [pytest.mark.slow, pytest.mark.timeout(240)]

NAN = math.nan
TAKEOFF = Mode(MainMode.AUTO, AutoSubMode.TAKEOFF)
RTL = Mode(MainMode.AUTO, AutoSubMode.RTL)
# MAVSDK's masks (plugins/offboard/offboard_impl.cpp): position + yaw, velocity + yaw
MASK_POSITION = 2552
MASK_VELOCITY = 2503
ON_GROUND = mavlink2.MAV_LANDED_STATE_ON_GROUND
START = (1.5, 0.0, 0.03)  # ENU: on the skids, 1.5 m east of the rover


@pytest.fixture
def ground_sim(sim_rig):
    from tetherkite.sim.params import WorldParams

    sim, probes = sim_rig.with_probes(
        WorldParams(seed=0, drone_start=START),
        AutopilotParams(),  # start_airborne False: PX4's boot
        control_hz=50,
    )
    return sim_rig.start(sim), probes[0]


class Flight:
    """The client's view, built only from what arrives over MAVLink."""

    def __init__(self, probe: Probe):
        self.probe = probe
        self.hb = None
        self.pos = None  # LOCAL_POSITION_NED (x, y, z)
        self.vel = None
        self.landed = None
        self.texts: list[str] = []
        self.sender = None  # called every 50 ms while waiting: a setpoint stream, as SDKs do

    def _take(self, msgs) -> None:
        for m in msgs:
            kind = m.get_type()
            if kind == "HEARTBEAT" and m.get_srcSystem() == 1:
                self.hb = m
            elif kind == "LOCAL_POSITION_NED":
                self.pos = np.array([m.x, m.y, m.z])
                self.vel = np.array([m.vx, m.vy, m.vz])
            elif kind == "EXTENDED_SYS_STATE":
                self.landed = m.landed_state
            elif kind == "STATUSTEXT":
                self.texts.append(m.text)

    @property
    def mode(self) -> Mode:
        return Mode.from_custom_mode(self.hb.custom_mode)

    @property
    def armed(self) -> bool:
        return bool(self.hb.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED)

    def until(self, cond, timeout: float, what: str) -> float:
        """Wait (streaming the setpoint, if any) until ``cond()``; returns the wall seconds."""
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout:
            if self.sender is not None:
                self.sender()
            self._take(self.probe.recv(0.05))
            if self.hb is not None and self.pos is not None and cond():
                return time.monotonic() - t0
        raise AssertionError(f"{what}: not within {timeout} s; texts {self.texts[-8:]}")

    def command(self, cmd: int, *params: float):
        msgs: list = []
        p = list(params) + [NAN] * (7 - len(params))
        self.probe.send(mavlink2.MAVLink_command_long_message(1, 1, cmd, 0, *p))
        ack = self.probe.wait("COMMAND_ACK", 3.0, cond=lambda m: m.command == cmd, keep=msgs)
        self._take(msgs)
        assert ack is not None, f"no COMMAND_ACK for {cmd}"
        return ack.result

    def fast_state(self) -> None:
        """EXTENDED_SYS_STATE and HEARTBEAT at 20 Hz: the times below are then +-50 ms."""
        for msg_id in (
            mavlink2.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
            mavlink2.MAVLINK_MSG_ID_HEARTBEAT,
        ):
            interval = mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL
            assert self.command(interval, msg_id, 50_000) == mavlink2.MAV_RESULT_ACCEPTED

    def set_mode(self, mode: Mode):
        return self.command(mavlink2.MAV_CMD_DO_SET_MODE, 1, mode.main, mode.sub)

    def local_target(self, mask: int, pos=(0.0, 0.0, 0.0), vel=(0.0, 0.0, 0.0), yaw=0.0):
        self.probe.send(
            mavlink2.MAVLink_set_position_target_local_ned_message(
                0, 1, 1, mavlink2.MAV_FRAME_LOCAL_NED, mask, *pos, *vel, 0, 0, 0, yaw, 0
            )
        )


def _hover_over(f: Flight, xy, z: float, tol: float):
    return np.hypot(*(f.pos[:2] - np.asarray(xy))) < tol and abs(f.pos[2] - z) < tol


def test_arm_takeoff_hold_offboard_position_velocity_return_and_auto_disarm(ground_sim):
    sim, probe = ground_sim
    f = Flight(probe)
    f.until(lambda: f.landed is not None, 5.0, "first telemetry")
    f.fast_state()
    assert f.mode == LOITER and not f.armed and f.landed == ON_GROUND  # PX4's boot
    home = f.pos.copy()
    assert home[2] == pytest.approx(-0.03, abs=0.01)
    # disarmed on the ground it stays there, rotors stopped
    f.until(lambda: True, 1.0, "telemetry")
    assert np.allclose(f.pos, home, atol=0.005) and sim.drone.rotor_speeds == (0, 0, 0, 0)

    assert f.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink2.MAV_RESULT_ACCEPTED
    f.until(lambda: f.armed, 2.0, "armed")
    # armed in Hold on the ground: no takeoff wanted, so no thrust and no climb (PX4's takeoff
    # handling), and still landed
    f.until(lambda: True, 1.0, "telemetry")
    assert f.pos[2] > -0.1 and f.landed == ON_GROUND

    assert f.command(mavlink2.MAV_CMD_NAV_TAKEOFF) == mavlink2.MAV_RESULT_ACCEPTED  # all NaN
    f.until(lambda: f.mode == TAKEOFF, 2.0, "AUTO.TAKEOFF")
    f.until(lambda: f.landed == mavlink2.MAV_LANDED_STATE_TAKEOFF, 3.0, "landed state TAKEOFF")
    f.until(lambda: f.mode == LOITER, 10.0, "AUTO.LOITER after the takeoff")
    target_z = home[2] - 2.5
    f.until(lambda: _hover_over(f, home[:2], target_z, 0.1), 8.0, "hold at 2.5 m")
    assert f.landed == mavlink2.MAV_LANDED_STATE_IN_AIR

    # one position setpoint, then OFFBOARD at once (MAVSDK's offboard.start())
    goal = home + np.array([1.5, 0.0, 0.0])
    goal[2] = target_z

    def send_goal():
        f.local_target(MASK_POSITION, pos=goal)

    send_goal()
    assert f.set_mode(OFFBOARD) == mavlink2.MAV_RESULT_ACCEPTED
    f.sender = send_goal  # then 20 Hz, as MAVSDK resends
    took = f.until(lambda: _hover_over(f, goal[:2], goal[2], 0.3), 15.0, "the point 1.5 m away")
    print(f"position setpoint 1.5 m reached within 0.3 m in {took:.1f} s")
    assert f.mode == OFFBOARD

    start = f.pos.copy()
    f.sender = lambda: f.local_target(MASK_VELOCITY, vel=(0.0, 0.5, 0.0))
    t0 = time.monotonic()
    f.until(lambda: time.monotonic() - t0 >= 2.0, 3.0, "2 s of velocity")
    moved = float(np.linalg.norm(f.pos - start))
    print(f"0.5 m/s for 2 s moved {moved:.2f} m")
    assert 0.5 <= moved <= 1.5 and f.pos[1] > start[1]  # east, as asked

    f.sender = None  # offboard.stop(): hold, then return
    assert f.set_mode(LOITER) == mavlink2.MAV_RESULT_ACCEPTED
    assert f.set_mode(RTL) == mavlink2.MAV_RESULT_ACCEPTED  # MAVSDK's return_to_launch
    f.until(lambda: f.mode == RTL, 2.0, "AUTO.RTL")
    f.until(lambda: f.landed == mavlink2.MAV_LANDED_STATE_LANDING, 20.0, "landing")
    assert np.hypot(*(f.pos[:2] - home[:2])) < 0.6  # over home when it descends
    f.until(lambda: f.landed == ON_GROUND, 20.0, "on the ground")
    t_landed = sim.t
    f.until(lambda: not f.armed, 10.0, "auto-disarm")
    waited = sim.t - t_landed
    print(f"disarmed {waited:.2f} s after ON_GROUND (COM_DISARM_LAND 2 s)")
    assert 1.9 <= waited <= 2.3
    assert np.hypot(*(f.pos[:2] - home[:2])) < 0.4 and f.pos[2] > -0.1
    assert any("Disarmed" in t for t in f.texts), f.texts
    assert f.mode == LOITER  # PX4's mode after disarming
    rows = sim.truth.rows
    assert np.asarray(rows["drone_pos"])[:, 2].min() > 0.0  # never below the ground
    assert sim.drone_mavlink.invalid_setpoints == 0


def test_land_from_hold_global_setpoint_and_body_rates(ground_sim):
    sim, probe = ground_sim
    f = Flight(probe)
    f.until(lambda: f.landed is not None, 5.0, "first telemetry")
    home = f.pos.copy()
    # OFFBOARD with nothing sent is refused (positive control for the one-setpoint rule)
    assert f.set_mode(OFFBOARD) == mavlink2.MAV_RESULT_TEMPORARILY_REJECTED
    assert f.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink2.MAV_RESULT_ACCEPTED
    # takeoff to an AMSL altitude (param 7): the origin's altitude + 2 m over home
    origin = GeodeticOrigin()
    alt = origin.alt - home[2] + 2.0
    assert f.command(mavlink2.MAV_CMD_NAV_TAKEOFF, *([NAN] * 6), alt) == 0
    f.until(lambda: f.mode == LOITER and abs(f.pos[2] - (home[2] - 2.0)) < 0.1, 15.0, "2 m")

    # a global setpoint 1 m north of home (lat/lon about the origin), altitude relative to home
    lat, lon, _ = origin.to_global(home[0] + 1.0, home[1], 0.0)
    msg = mavlink2.MAVLink_set_position_target_global_int_message(
        0, 1, 1, mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, MASK_POSITION,
        int(round(float(lat) * 1e7)), int(round(float(lon) * 1e7)), 2.0, 0, 0, 0, 0, 0, 0, 0, 0,
    )  # fmt: skip
    f.sender = lambda: probe.send(msg)
    f.sender()
    assert f.set_mode(OFFBOARD) == mavlink2.MAV_RESULT_ACCEPTED
    goal = home + np.array([1.0, 0.0, -2.0])
    f.until(lambda: _hover_over(f, goal[:2], goal[2], 0.15), 15.0, "the global point")

    # body-rate setpoints (attitude ignored): a yaw rate turns the heading at that rate
    yaw0 = probe.wait("ATTITUDE", 2.0).yaw
    rate = 0.5  # rad/s, FRD: clockwise seen from above
    thrust = sim.drone.physics.hover_thrust
    body_rates = mavlink2.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE

    def send_rates():
        probe.attitude_target([1, 0, 0, 0], thrust, type_mask=body_rates, yaw_rate=rate)

    f.sender = send_rates
    t0 = time.monotonic()
    f.until(lambda: time.monotonic() - t0 >= 1.0, 2.0, "1 s of body rates")
    att = probe.wait("ATTITUDE", 2.0)
    turned = math.remainder(att.yaw - yaw0, 2 * math.pi)
    print(f"yaw rate {rate} rad/s for 1 s turned {turned:.2f} rad, r = {att.yawspeed:.2f}")
    assert 0.3 <= turned <= 0.7 and abs(att.yawspeed - rate) < 0.15

    # NAV_LAND from a hold: AUTO.LAND, down, disarmed by itself
    f.sender = None
    assert f.set_mode(LOITER) == 0
    assert f.command(mavlink2.MAV_CMD_NAV_LAND) == mavlink2.MAV_RESULT_ACCEPTED
    f.until(lambda: f.mode == LAND, 2.0, "AUTO.LAND")
    f.until(lambda: f.landed == mavlink2.MAV_LANDED_STATE_LANDING, 3.0, "landing")
    f.until(lambda: not f.armed, 25.0, "landed and disarmed")
    assert f.pos[2] > -0.1 and f.landed == ON_GROUND
    truth = sim.truth.rows
    contact = np.asarray(truth["drone_contact_ground"])
    vz = np.asarray(truth["drone_vel"])[:, 2]
    last_air = np.flatnonzero(~contact)[-1]
    print(f"touchdown speed {abs(vz[last_air]):.2f} m/s")
    assert abs(vz[last_air]) < 1.0
